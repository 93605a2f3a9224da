# recipes/bench.py: speed figures measured side by side in one run (median of repeats).
section: env        # env | agent | backbone | eval | deploy | all
out: null           # also write the figures as JSON here
threads: 1          # torch.set_num_threads for the run
keep_freed_memory: true  # agent section: glibc keeps freed heap memory from then on (lecrop_torchrl.allocator)
steps: 400
repeats: 3
scenario: tasks/train_cylinders.yaml
deploy_frames: 30          # deploy section: timed frames per cell (after deploy_warmup)
deploy_warmup: 5
deploy_threads: [1, 2]
deploy_runtimes: [torch, onnx]
deploy_configs: [shipped, paper]  # shipped checkpoints; paper: recipes/config/agent/paper.yaml, random weights

defaults:
  - _self_
  - override hydra/job_logging: stdout

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
