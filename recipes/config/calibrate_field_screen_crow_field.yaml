# A field screen of both baselines on the dense low canopy with stalks a little further off their row line than
# the task files' ±4 cm (between the ±4 cm where CROW collides 3.0 times per row and the ±7 cm where it collides
# 9.0 times): where CROW's field figure meets its band. CROW with the next rows out as its fallback.
#   python recipes/calibrate_field.py --config-name calibrate_field_screen_crow_field
defaults:
  - calibrate_field_screen
  - _self_

method_options: {crow: {outer_rows: true}}
gap_runs: 0
out: outputs/calibration_screen_crow_field
levels:
  - name: dense_low_1.4_jitter_0.05
    overrides:
      lateral_jitter: 0.05
      canopy: {closure: 1.4, leaves_per_plant: 4, height: [0.3, 0.9], droop_deg: 25.0}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45}
  - name: dense_low_1.4_jitter_0.06
    overrides:
      lateral_jitter: 0.06
      canopy: {closure: 1.4, leaves_per_plant: 4, height: [0.3, 0.9], droop_deg: 25.0}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45}
