# A screen of both baselines on a dense low canopy (leaves 0.3-0.9 m, four per plant, reaching past the lane centre:
# they hide the view down the row at camera height), with and without irregular planting; the shipped backbone.
#   python recipes/calibrate_field.py --config-name calibrate_field_screen_dense
defaults:
  - calibrate_field_screen
  - _self_

out: outputs/calibration_screen_dense
levels:
  - name: dense_low_1.4
    overrides:
      canopy: {closure: 1.4, leaves_per_plant: 4, height: [0.3, 0.9], droop_deg: 25.0}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45}
  - name: dense_low_1.4_irregular
    overrides:
      canopy: {closure: 1.4, leaves_per_plant: 4, height: [0.3, 0.9], droop_deg: 25.0}
      planting: {drift_amplitude: 0.15, drift_wavelength: 25.0, lean_deg: 10.0, lodged_prob: 0.03, double_prob: 0.1, missing_cluster: 3.0}
      ground_cover: {weeds_per_m2: 2.0, residue_per_m2: 1.0}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, flecks_per_m2: 1.0, exposure_target: 0.45}
  - name: dense_low_1.2_irregular
    overrides:
      canopy: {closure: 1.2, leaves_per_plant: 4, height: [0.3, 0.9], droop_deg: 25.0}
      planting: {drift_amplitude: 0.15, drift_wavelength: 25.0, lean_deg: 10.0, lodged_prob: 0.03, double_prob: 0.1, missing_cluster: 3.0}
      ground_cover: {weeds_per_m2: 2.0, residue_per_m2: 1.0}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, flecks_per_m2: 1.0, exposure_target: 0.45}
