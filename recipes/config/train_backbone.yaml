# recipes/train_backbone.py: train RowFollowNet on flowering + harvested frames; ship checkpoints/rowfollownet/.
data: outputs/backbone_data
out: checkpoints/rowfollownet
seed: 0
minutes: 30          # wall-clock training budget (cosine schedule over it)
batch_size: 32
lr: 2.0e-3
weight_decay: 1.0e-4
sigma: 1.5           # target Gaussian spread, heatmap pixels
bf16: auto           # CPU autocast: true | false | auto (where the CPU has AMX / AVX512-BF16); weights stay fp32
threads: 2
model:
  width: 32          # ResNet-18 layout at half the standard width (CPU budget; 2.8 M parameters)
  head: 48
  input_size: [112, 160]
train_stages: [flowering, harvested]
exclude_gap_frames: true   # train on continuous rows only: long gaps stay out of distribution (docs/perception.md)
eval_stages: [flowering, harvested, cylinders]

defaults:
  - _self_
  - override hydra/job_logging: stdout

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
