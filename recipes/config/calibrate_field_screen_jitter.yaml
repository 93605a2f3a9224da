# A field screen of both baselines on the dense low canopy with stalks set further off their row line (irregular
# planting: lateral_jitter, uniform ±j; the task files have 0.04 m). CROW with the next rows out as its fallback.
#   python recipes/calibrate_field.py --config-name calibrate_field_screen_jitter
defaults:
  - calibrate_field_screen
  - _self_

method_options: {crow: {outer_rows: true}}
gap_runs: 0
out: outputs/calibration_screen_jitter
levels:
  - name: dense_low_1.4_jitter_0.07
    overrides:
      lateral_jitter: 0.07
      canopy: {closure: 1.4, leaves_per_plant: 4, height: [0.3, 0.9], droop_deg: 25.0}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45}
  - name: dense_low_1.4_jitter_0.1
    overrides:
      lateral_jitter: 0.1
      canopy: {closure: 1.4, leaves_per_plant: 4, height: [0.3, 0.9], droop_deg: 25.0}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45}
