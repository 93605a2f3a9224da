# A field-only screen of both baselines on the dense low canopy with rows that lose plants in clusters (a
# poorly established stand: both rows at times thin at once, as over the gap with its opposite row thinned).
#   python recipes/calibrate_field.py --config-name calibrate_field_screen_thin_rows
defaults:
  - calibrate_field_screen
  - _self_

field_runs: 2
gap_runs: 0
out: outputs/calibration_screen_thin_rows
levels:
  - name: dense_low_1.4_missing_0.2_cluster_10
    overrides:
      canopy: {closure: 1.4, leaves_per_plant: 4, height: [0.3, 0.9], droop_deg: 25.0}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45}
      missing_plant_prob: 0.2
      planting: {missing_cluster: 10.0}
  - name: dense_low_1.4_missing_0.3_cluster_15
    overrides:
      canopy: {closure: 1.4, leaves_per_plant: 4, height: [0.3, 0.9], droop_deg: 25.0}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45}
      missing_plant_prob: 0.3
      planting: {missing_cluster: 15.0}
