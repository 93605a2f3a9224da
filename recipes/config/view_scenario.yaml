# recipes/view_scenario.py: look at a scenario file: a top-down map and the camera view at one position.
scenario: tasks/gap_row.yaml
along: 8.0          # metres along the row where the camera view is taken
offset: 0.0         # m left of the lane centre
heading: 0.0        # deg, + counter-clockwise
perception: analytic   # analytic (the ground-truth surrogate) | backbone (the trained RowFollowNet)
backbone: null         # RowFollowNet weights for perception=backbone (null: checkpoints/rowfollownet)
overrides: {}       # scenario fields, e.g. '+overrides.stage=harvested'
lane: null          # null: the scenario's first start lane
direction: 1
seed: 0
out: outputs/view

defaults:
  - _self_
  - override hydra/job_logging: stdout

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
