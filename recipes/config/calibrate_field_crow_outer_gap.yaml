# CROW as the paper describes it: the 3 x 3 m window tracks the rows beside the lane and, where the lane's own row
# is not found on a side, the next row out on that side ("succeeding when at least one row remains within the
# LiDAR field of view"). The gap protocol in full (15 runs, both looks pooled) on the dense low canopy, with the
# opposite row thinned to p = 0.9 over the gap and with it intact. CF++ does not change with this option; its
# runs at these levels are in calibrate_field_gap_sparse_right_0.9 and calibrate_field_screen_dense.
#   python recipes/calibrate_field.py --config-name calibrate_field_crow_outer_gap
defaults:
  - calibrate_field_screen
  - _self_

methods: [crow]
method_options: {crow: {outer_rows: true}}
field_runs: 0
gap_runs: 15
out: outputs/calibration_crow_outer_gap
levels:
  - name: dense_low_1.4_right_0.9
    overrides:
      canopy: {closure: 1.4, leaves_per_plant: 4, height: [0.3, 0.9], droop_deg: 25.0}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45}
      degraded: [{row: left, missing_plant_prob: 0.25}, {row: right, missing_plant_prob: 0.9, start: 6.1, end: 14.8}]
  - name: dense_low_1.4
    overrides:
      canopy: {closure: 1.4, leaves_per_plant: 4, height: [0.3, 0.9], droop_deg: 25.0}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45}
  - name: dense_low_1.4_lane_rows_only      # the same runs without the fallback, for the paired comparison
    method_options: {crow: {outer_rows: false}}
    overrides:
      canopy: {closure: 1.4, leaves_per_plant: 4, height: [0.3, 0.9], droop_deg: 25.0}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45}
