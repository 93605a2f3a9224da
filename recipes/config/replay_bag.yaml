# recipes/replay_bag.py: a ROS 2 bag's camera topic through the controller -> commands bag, .rrd, plot
bag: null         # bag folder (rosbag2: metadata.yaml + .db3 / .mcap)
topic: null       # sensor_msgs/Image or sensor_msgs/CompressedImage topic
out: outputs/replay
overwrite: false  # replace <out>/commands if it exists
mode: full        # full | h1 | prior
runtime: torch    # torch | onnx
onnx_dir: null    # runtime=onnx: a folder from recipes/export.py
backbone: null    # null: checkpoints/rowfollownet
agent: null       # null: checkpoints/lecropfollow/agent.pt
seed: 0           # the controller's random stream (MPPI samples)
threads: null     # torch / onnxruntime intra-op threads (null: as set)
period_s: 0.0     # > 0: skip frames closer than this to the last controlled one (0.05: 20 Hz)
max_frames: null  # stop after this many controlled frames

defaults:
  - _self_
  - override hydra/job_logging: stdout

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
