# LeCropFollow's agent: train only in the cylinder world. The shipped agent is made by
#   python recipes/train_lecropfollow.py       (recipes/config/train_lecropfollow.yaml: the two phases + ship)
# which runs this config twice: analytic pre-training, then fine-tuning on the frozen backbone's heatmaps.
defaults:
  - train_agent
  - override agent: cpu
  - override env: crop_row
  - _self_

task: train_cylinders
env:
  scenario: tasks/train_cylinders.yaml
  perception: backbone        # the shipped agent must have seen backbone heatmaps
agent:
  episodic: true              # a collision ends the episode: learn it (termination head) and plan with it
  termination_pos_weight: 30.0  # collisions are ~1 in 100 transitions: weight them in the termination BCE
  seed_steps: 200
  buffer_size: 40000          # 107 kB per transition: 4.3 GB in memory
steps: 1200
eval_every: 200
eval_episodes: 4
eval_max_steps: 300
checkpoint_every: 400
keep_best: true
save_buffer: false            # no buffer in checkpoints (a resume refills from fresh episodes); long runs set
                              # save_buffer=true buffer_dtype=float16: the written transitions, ~54 kB each
threads: 2
out: outputs/train_agent/lecropfollow-s${seed}
