# recipes/export.py: ONNX files of the backbone and the agent's networks + manifest.json
out: outputs/onnx
backbone: null   # RowFollowNet folder or model.pt (null: checkpoints/rowfollownet)
agent: null      # agent checkpoint (null: checkpoints/lecropfollow/agent.pt)
opset: 17

defaults:
  - _self_
  - override hydra/job_logging: stdout

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
