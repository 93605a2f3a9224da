# recipes/calibrate_surrogate.py: tune the analytic heatmaps to the trained backbone, per stage.
data: outputs/backbone_data
weights: checkpoints/rowfollownet
stages: [flowering, harvested, cylinders]
rounds: 4
start: calibrated   # calibrated: continue from surrogate_calibrated.yaml where it has the stage | default
refine_evals: 600   # bounded Powell evaluations after the grid search (0: grid only)
out: docs/results/surrogate_calibration
threads: 2

defaults:
  - _self_
  - override hydra/job_logging: stdout

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
