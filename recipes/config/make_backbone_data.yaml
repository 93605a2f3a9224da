# recipes/make_backbone_data.py: render labelled camera frames for RowFollowNet.
out: outputs/backbone_data
seed: 0
frames: {flowering: 2400, harvested: 2400, cylinders: 480}  # cylinders: out-of-distribution evaluation only
frames_per_field: 120
heldout_fields: 0.15
image_size: [112, 160]        # stored at the net's input size (the 224x320 render, area-downsampled 2x)
offset: [-0.15, 0.15]         # m
heading_deg: [-15.0, 15.0]
pitch_jitter_deg: 3.0
roll_jitter_deg: 2.0
light: [0.2, 0.8]            # sun and headlight diffuse, drawn per frame
ambient: [0.15, 0.55]         # headlight ambient per frame (dim under a closed canopy)
realism: true                 # fields drawn over the realism ranges (canopy, wandering rows, clutter, light, furrows)
row_spacing: [0.75, 0.75]     # m, each field's row spacing drawn from this range (one value: every field at it)
tasks_dir: tasks

defaults:
  - _self_
  - override hydra/job_logging: stdout

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
