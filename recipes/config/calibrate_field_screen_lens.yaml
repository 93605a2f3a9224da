# A field screen of CF++ on the dense low canopy with leaves that catch on the camera's lens and drag across it
# (canopy.lens_drag, envs/lens.py). The camera alone sees them, so CROW's figures at this canopy stand
# (screen_crow_outer_field/); the shipped backbone has never seen a leaf on the lens.
#   python recipes/calibrate_field.py --config-name calibrate_field_screen_lens
defaults:
  - calibrate_field_screen
  - _self_

methods: [cfpp]
gap_runs: 0
out: outputs/calibration_screen_lens
levels:
  - name: dense_low_1.4_lens_0.05_0.2
    overrides:
      canopy: {closure: 1.4, leaves_per_plant: 4, height: [0.3, 0.9], droop_deg: 25.0, lens_drag: [0.05, 0.2]}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45}
  - name: dense_low_1.4_lens_0.1_0.4
    overrides:
      canopy: {closure: 1.4, leaves_per_plant: 4, height: [0.3, 0.9], droop_deg: 25.0, lens_drag: [0.1, 0.4]}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45}
