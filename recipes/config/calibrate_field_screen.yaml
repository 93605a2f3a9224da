# A screen of both baselines on a few realism levels: short rows, few runs.
#   python recipes/calibrate_field.py --config-name calibrate_field_screen
defaults:
  - calibrate_field
  - _self_

field_runs: 2
gap_runs: 4
row_length: 25.0
workers: 2
backbone: null           # the shipped backbone, trained over the realism ranges on continuous rows
out: outputs/calibration_screen_low_canopy
levels:
  - name: canopy_low_1.0          # leaves 0.3-1.4 m meeting over the lane: at camera (0.5 m) and LiDAR (0.45 m) height
    overrides:
      canopy: {closure: 1.0}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45}
  - name: canopy_low_0.8_irregular
    overrides:
      canopy: {closure: 0.8}
      planting: {drift_amplitude: 0.15, drift_wavelength: 25.0, lean_deg: 10.0, lodged_prob: 0.03, double_prob: 0.1, missing_cluster: 3.0}
      ground_cover: {weeds_per_m2: 2.0, residue_per_m2: 1.0}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, flecks_per_m2: 1.0, exposure_target: 0.45}
  - name: canopy_low_1.2_dense
    overrides:
      canopy: {closure: 1.2, leaves_per_plant: 4}
      planting: {drift_amplitude: 0.2, drift_wavelength: 20.0, lean_deg: 15.0, lodged_prob: 0.05, double_prob: 0.15, missing_cluster: 4.0}
      ground_cover: {weeds_per_m2: 4.0, residue_per_m2: 2.0}
      terrain: {roughness: 0.005, bump_height: 0.02, furrow_depth: 0.03, rut_depth: 0.02}
      light: {ambient: 0.25, diffuse: 0.35, sun: 0.5, flecks_per_m2: 2.0, exposure_target: 0.45}
