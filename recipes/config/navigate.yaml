# recipes/navigate.py: drive N runs of a scenario with one method under the paper's field protocol.
scenario: tasks/gap_row.yaml
method: oracle            # lecropfollow | lecropfollow_h1 | lecropfollow_prior | oracle | cfpp | cfpp_sampling | crow
runs: 3
seed: 0
out: outputs/navigate
perception: null          # null: the method's own (oracle: none; learned methods: backbone)
backbone: null            # RowFollowNet weights for backbone perception (null: checkpoints/rowfollownet)
alternate_direction: true # odd runs drive the row the other way
max_steps_per_run: 20000  # guard against a stuck robot
threads: 1                # torch and Mesa threads per run (the backbone, the planner, the renderer)
workers: 1                # runs driven at once, one worker process each (make demo: 3); results do not depend on it
plot: true                # <out>/trajectory.png
rrd: null                 # path of a rerun recording (.rrd) of all runs; open with `rerun <file>`
bag: null                 # folder of a ROS 2 bag of the first run (camera, odometry, commands); must not exist
overrides: {}             # scenario fields, e.g. +overrides.row_length=5
method_options: {}        # passed to the method's policy factory

defaults:
  - _self_
  - override hydra/job_logging: stdout

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
