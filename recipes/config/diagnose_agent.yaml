# recipes/diagnose_agent.py: value against realised return, and a latent probe, for a crop_row agent.
checkpoint: null            # null: the shipped agent (checkpoints/lecropfollow/agent.pt)
scenario: tasks/train_cylinders.yaml
perception: analytic        # analytic | backbone
choice: mean                # mean (the paper: weighted mean of the elites, navigation's default) | gumbel (TD-MPC2: one elite drawn by weight)
episodes: 2
max_steps: 300
probe_episodes: 6
seed: 11
threads: 1

defaults:
  - _self_
  - override hydra/job_logging: stdout

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
