# LeCropFollow's agent, the paper's recipe: train only in the cylinder world on the frozen backbone's heatmaps.
#   python recipes/train_agent.py --config-name lecropfollow
#   python recipes/ship_agent.py run=outputs/train_agent/lecropfollow-s1     # -> checkpoints/lecropfollow/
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
  batch_size: 128             # half the cpu config's: ~2x the updates per hour on 2 cores
  buffer_size: 40000          # 107 kB per transition: 4.3 GB in memory
steps: 30000
eval_every: 3000
eval_episodes: 4
eval_max_steps: 500
checkpoint_every: 1000
save_buffer: false            # 4 GB buffers do not go into checkpoints; resume refills from fresh episodes
threads: 1                    # leaves the second core to the simulator-side work of other jobs
out: outputs/train_agent/lecropfollow-s${seed}
