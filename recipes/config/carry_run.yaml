# recipes/carry_run.py: a training run's folder packed into committed parts (and unpacked on the next machine)
action: pack            # pack | unpack
run: outputs/train_agent/lecropfollow-s0   # the run's output folder (holds checkpoint.pt)
dest: runs/lecropfollow-s0                 # the committed parts and carry.json
part_mb: 24.0           # each part at most this many MB (10**6 bytes): a committed file stays under 25 MB
overwrite: false        # unpack over a folder that already holds a checkpoint.pt

defaults:
  - _self_
  - override hydra/job_logging: stdout

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
