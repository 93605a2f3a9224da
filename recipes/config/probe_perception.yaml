# recipes/probe_perception.py: heatmap entropy, keypoint errors and the recovered pose along a row.
scenario: tasks/gap_row.yaml
along: [3.0, 5.0, 7.0, 8.0, 9.0, 10.0, 11.0, 12.0, 13.0, 14.0, 16.0, 18.0]   # metres along the row
perception: backbone   # backbone | analytic
backbone: null         # RowFollowNet weights for perception=backbone (null: checkpoints/rowfollownet)
direction: 1
seed: 0
threads: 1
overrides: {}          # scenario fields, e.g. +overrides.stage=harvested
out: outputs/probe_perception   # writes <out>.csv

defaults:
  - _self_
  - override hydra/job_logging: stdout

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
