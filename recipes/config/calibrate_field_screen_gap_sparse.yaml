# A gap-only screen of both baselines on the dense low canopy, with the opposite (right) row thinned over the gap
# (6.1-14.8 m) as well: the paper's CROW "passes when at least one row remains within the LiDAR field of view", so in
# its gap the right row too must at times have been out of view.
#   python recipes/calibrate_field.py --config-name calibrate_field_screen_gap_sparse
defaults:
  - calibrate_field_screen
  - _self_

field_runs: 0
gap_runs: 4
out: outputs/calibration_screen_gap_sparse
levels:
  - name: dense_low_1.4_right_0.8
    overrides:
      canopy: {closure: 1.4, leaves_per_plant: 4, height: [0.3, 0.9], droop_deg: 25.0}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45}
      degraded: [{row: left, missing_plant_prob: 0.25}, {row: right, missing_plant_prob: 0.8, start: 6.1, end: 14.8}]
  - name: dense_low_1.4_right_0.95
    overrides:
      canopy: {closure: 1.4, leaves_per_plant: 4, height: [0.3, 0.9], droop_deg: 25.0}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45}
      degraded: [{row: left, missing_plant_prob: 0.25}, {row: right, missing_plant_prob: 0.95, start: 6.1, end: 14.8}]
