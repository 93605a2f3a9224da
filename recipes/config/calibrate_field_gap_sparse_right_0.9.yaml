# The gap protocol in full (15 runs per method, both looks pooled) at the level the gap screen pointed to: the dense
# low canopy with the opposite row thinned to p = 0.9 over the gap.
#   python recipes/calibrate_field.py --config-name calibrate_field_gap_sparse_right_0.9
defaults:
  - calibrate_field_screen_gap_sparse
  - _self_

gap_runs: 15
out: outputs/calibration_screen_gap_sparse
levels:
  - name: dense_low_1.4_right_0.9
    overrides:
      canopy: {closure: 1.4, leaves_per_plant: 4, height: [0.3, 0.9], droop_deg: 25.0}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45}
      degraded: [{row: left, missing_plant_prob: 0.25}, {row: right, missing_plant_prob: 0.9, start: 6.1, end: 14.8}]
