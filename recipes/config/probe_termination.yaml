# recipes/probe_termination.py: can a termination head read collisions from an agent's latent?
checkpoint: null            # null: the shipped agent (checkpoints/lecropfollow/agent.pt)
source: env                 # env: failure-rich episodes in `scenario` | buffer: the checkpoint's own replay buffer
scenario: tasks/train_cylinders.yaml
perception: analytic        # analytic | backbone (the heatmaps the agent's phase saw)
transitions: 3000           # failure-rich transitions to collect (analytic heatmaps)
max_heading_deg: 20.0       # episodes start at a random heading in +-this, offset in +-0.15 m
updates: 1500               # updates of each fresh head
inputs: [latent_next]       # fresh heads on: latent_next d(h(o),a) | latent_action [h(o),a] | observation [o,a]
samplings: [uniform]        # uniform (BCE weighted pos_weight, as the agent) | balanced (half collisions a batch)
pos_weight: 30.0
weight_decay: 0.0           # AdamW's, for the fresh heads
fp_budget: 0.05             # the goal's operating point: recall at <= 5 % false positives
out: null                   # a JSON path for the scores and their provenance
seed: 0
threads: 2

defaults:
  - _self_
  - override hydra/job_logging: stdout

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
