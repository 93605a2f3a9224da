# G2 Gaussian-sampling variant of CropFollow++ (MPPI on the unicycle model); tuned on tasks/field_flowering.yaml only.
row_spacing: 0.75
v_target: 0.9
reference:
  use: both
  smoothing: 0.5           # tuned (docs/baselines.md)
  max_offset: 0.6
  max_heading_deg: 45.0
controller:
  horizon: 30
  iterations: 3            # the paper's planner settings for sampling
  samples: 256
  elites: 48
  temperature: 0.5
  std_init: 0.5
  std_min: 0.05
  std_max: 2.0
  seed: 0
  weights: {q_y: 10.0, q_psi: 8.0, r_w: 0.2, r_dw: 5.0, q_v: 10.0, terminal: 5.0}   # tuned
