# recipes/bench.py: speed figures measured side by side in one run (median of repeats).
section: env        # env | agent | backbone | eval | all
out: null           # also write the figures as JSON here
threads: 1          # torch.set_num_threads for the run
keep_freed_memory: true  # agent section: glibc keeps freed heap memory from then on (lecrop_torchrl.allocator)
steps: 400
repeats: 3
scenario: tasks/train_cylinders.yaml

defaults:
  - _self_
  - override hydra/job_logging: stdout

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
