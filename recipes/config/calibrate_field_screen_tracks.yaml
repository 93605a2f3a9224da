# A field screen of both baselines on the dense low canopy with a tractor's tyre track along each lane, beside the
# lane centre (terrain.track_*): it takes one of the robot's wheels and not the other, so the robot and its camera
# roll while it drives along it. The keypoint geometry assumes the nominal mount (flat ground); the LiDAR sees the
# stalks where they stand whatever the roll. CROW with the next rows out as its fallback.
#   python recipes/calibrate_field.py --config-name calibrate_field_screen_tracks
defaults:
  - calibrate_field_screen
  - _self_

method_options: {crow: {outer_rows: true}}
gap_runs: 0
out: outputs/calibration_screen_tracks
levels:
  - name: dense_low_1.4_track_0.03
    overrides:
      canopy: {closure: 1.4, leaves_per_plant: 4, height: [0.3, 0.9], droop_deg: 25.0}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45}
      terrain: {roughness: 0.01, bump_height: 0.03, track_depth: 0.03, track_width: 0.3, track_offset: 0.2}
  - name: dense_low_1.4_track_0.05
    overrides:
      canopy: {closure: 1.4, leaves_per_plant: 4, height: [0.3, 0.9], droop_deg: 25.0}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45}
      terrain: {roughness: 0.01, bump_height: 0.03, track_depth: 0.05, track_width: 0.3, track_offset: 0.2}
  - name: dense_low_1.4_track_0.05_wander
    overrides:
      canopy: {closure: 1.4, leaves_per_plant: 4, height: [0.3, 0.9], droop_deg: 25.0}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45}
      terrain: {roughness: 0.01, bump_height: 0.03, track_depth: 0.05, track_width: 0.3, track_offset: 0.2, track_wander: 0.1, track_wavelength: 15.0}
