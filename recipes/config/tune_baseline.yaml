# recipes/tune_baseline.py: grid tuning of a baseline on short runs of a tuning scenario (never the gap row)
method: cfpp                                        # cfpp | cfpp_sampling | crow
grid: recipes/config/baselines/tune_${method}.yaml  # option path -> list of values
scenario: tasks/field_flowering.yaml
runs: 3
row_length: 25.0
threads: 1
out: outputs/tune_${method}.json

defaults:
  - _self_
  - override hydra/job_logging: stdout

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
