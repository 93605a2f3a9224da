# recipes/eval_backbone.py: held-out errors of RowFollowNet weights on a rendered data set
data: outputs/backbone_data
weights: checkpoints/rowfollownet     # a folder with model.pt (and its manifest) or a model.pt
split: heldout
stages: [flowering, harvested, cylinders]
threads: 2
out: null

defaults:
  - _self_
  - override hydra/job_logging: stdout

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
