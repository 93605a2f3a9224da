# recipes/bench.py: speed figures measured side by side in one run (median of repeats).
section: env        # env | agent | backbone | eval | deploy | train | all
out: null           # also write the figures as JSON here
threads: 1          # torch.set_num_threads for the run
keep_freed_memory: true  # agent section: glibc keeps freed heap memory from then on (lecrop_torchrl.allocator)
steps: 400
repeats: 3
scenario: tasks/train_cylinders.yaml
field_worlds:                                # env section: camera, LiDAR and backbone steps/s in each field world
  clean: tasks/field_flowering_clean.yaml    #   the plain flowering row
  calibrated: tasks/field_flowering.yaml     #   the level calibrated on the baselines (docs/results/field_calibration/)
realism: {}                                  # optional field-realism overrides on the first world (a "realism" cell), e.g. +realism.canopy={closure:1.3}
deploy_frames: 30          # deploy section: timed frames per cell (after deploy_warmup)
deploy_warmup: 5
deploy_threads: [1, 2]
deploy_runtimes: [torch, onnx]
deploy_configs: [shipped, paper]  # shipped checkpoints; paper: recipes/config/agent/paper.yaml, random weights
train_config: lecropfollow           # train section: the training loop of recipes/config/<this>.yaml ...
train_perceptions: [analytic, backbone]  # ... with these heatmaps
train_seed_steps: 40                 # seed steps before the timed ones (one pre-training update)
train_steps: 60                      # timed env steps, one update each
train_buffer: 4000                   # replay capacity (transitions) of the timed run
train_env_steps: 40                  # env steps of the sim / render / heatmap split
train_overrides: []                  # extra overrides of the training config, e.g. '[bf16=true]'

defaults:
  - _self_
  - override hydra/job_logging: stdout

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
