# The field protocols in full (flowering and harvested, 12 runs of 74.6 m per method) at stalks ±4.5 cm off their
# row line under the dense low canopy: CROW's field band, if ±5 cm (calibrate_field_full.yaml) puts it above. The
# gap row does not get the jitter, so its protocol is calibrate_field_full.yaml's and is not driven again here.
#   python recipes/calibrate_field.py --config-name calibrate_field_full_field
defaults:
  - calibrate_field_full
  - _self_

gap_runs: 0
out: outputs/calibrate_field_full_field
levels:
  - name: dense_low_1.4_jitter_0.045
    overrides:
      canopy: {closure: 1.4, leaves_per_plant: 4, height: [0.3, 0.9], droop_deg: 25.0}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45}
    experiment_overrides:
      field: {lateral_jitter: 0.045}
      harvested: {lateral_jitter: 0.045}
