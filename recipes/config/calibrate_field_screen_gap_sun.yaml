# A gap-only screen of both baselines on the dense low canopy (the right row intact) with sunlit ground where the
# gap opens the canopy: a cause the camera has and the LiDAR has not.
#   python recipes/calibrate_field.py --config-name calibrate_field_screen_gap_sun
defaults:
  - calibrate_field_screen
  - _self_

field_runs: 0
gap_runs: 4
out: outputs/calibration_screen_gap_sun
levels:
  - name: dense_low_1.4_gap_sun_10
    overrides:
      canopy: {closure: 1.4, leaves_per_plant: 4, height: [0.3, 0.9], droop_deg: 25.0}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45, gap_sun_per_m2: 10.0}
  - name: dense_low_1.4_gap_sun_25
    overrides:
      canopy: {closure: 1.4, leaves_per_plant: 4, height: [0.3, 0.9], droop_deg: 25.0}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45, gap_sun_per_m2: 25.0}
