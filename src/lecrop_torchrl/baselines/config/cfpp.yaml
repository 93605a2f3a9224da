# G1 CropFollow++ (src/lecrop_torchrl/baselines/cropfollow.py); tuned on tasks/field_flowering.yaml only
# (procedure and values: docs/baselines.md). Override any key with navigate.py method_options={...}.
row_spacing: 0.75          # m, the field's known row spacing (keypoint geometry)
v_target: 0.9              # m/s, the paper's field speed
reference:
  use: both                # average the left- and right-row lane-centre estimates
  smoothing: 0.5           # EMA on the heading/offset estimates (tuned; 0 = raw argmax geometry)
  max_offset: 0.6          # m, estimates beyond are rejected (previous reference kept)
  max_heading_deg: 45.0
controller:
  horizon: 30              # steps of 0.05 s (1.5 s)
  iterations: 3            # Gauss-Newton iterations per control step
  damping: 0.001
  weights: {q_y: 10.0, q_psi: 8.0, r_w: 0.2, r_dw: 5.0, terminal: 5.0}   # tuned (docs/baselines.md)
