# recipes/failure_readings.py: the occlusion rule with the perceived heading and with the robot's own heading
runs: docs/results/field_calibration/claim_test/runs   # an evaluate.py output's run files (*.json)
experiment: null        # field | gap | ... (null: every run in the folder)
out: null               # a JSON file to write (null: print only)

defaults:
  - _self_
  - override hydra/job_logging: stdout

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
