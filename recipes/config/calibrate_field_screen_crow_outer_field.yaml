# CROW with the next rows out as a fallback (see calibrate_field_crow_outer_gap) in the fields of the dense low
# canopy: a screen (2 + 2 runs of 25 m), beside the same level without the fallback (calibrate_field_screen_dense).
#   python recipes/calibrate_field.py --config-name calibrate_field_screen_crow_outer_field
defaults:
  - calibrate_field_screen
  - _self_

methods: [crow]
method_options: {crow: {outer_rows: true}}
gap_runs: 0
out: outputs/calibration_screen_crow_outer_field
levels:
  - name: dense_low_1.4
    overrides:
      canopy: {closure: 1.4, leaves_per_plant: 4, height: [0.3, 0.9], droop_deg: 25.0}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45}
