# A screen of both baselines on a few realism levels, with the candidate backbone trained over the realism ranges:
#   python recipes/calibrate_field.py --config-name calibrate_field_screen
defaults:
  - calibrate_field
  - _self_

field_runs: 2
gap_runs: 4
row_length: 25.0
workers: 2
backbone: checkpoints/rowfollownet_realism
out: outputs/calibration_screen
levels:
  - name: plain
    overrides: {}
  - name: canopy_high_1.0        # leaves 0.6-1.6 m reaching the lane centre (CROW's screen: 13.9 per row, 2 / 4)
    overrides:
      canopy: {closure: 1.0, height: [0.6, 1.6]}
  - name: canopy_high_0.8_irregular
    overrides:
      canopy: {closure: 0.8, height: [0.6, 1.6]}
      planting: {drift_amplitude: 0.15, drift_wavelength: 25.0, lean_deg: 10.0, lodged_prob: 0.03, double_prob: 0.1, missing_cluster: 3.0}
      ground_cover: {weeds_per_m2: 2.0, residue_per_m2: 1.0}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, flecks_per_m2: 1.0, exposure_target: 0.45}
