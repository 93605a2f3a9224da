# The calibration in full, one level per task file: the dense low canopy and its light everywhere; stalks ±5 cm
# off their row line in the field rows (CROW's field band); the gap row's opposite row thinned to p = 0.9 over the
# gap (both baselines' gap bands). CROW with the next rows out (its default). The paper's protocols in full.
#   python recipes/calibrate_field.py --config-name calibrate_field_full
defaults:
  - calibrate_field
  - _self_

out: outputs/calibrate_field_full
levels:
  - name: dense_low_1.4_jitter_0.05_right_0.9
    overrides:
      canopy: {closure: 1.4, leaves_per_plant: 4, height: [0.3, 0.9], droop_deg: 25.0}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45}
    experiment_overrides:
      field: {lateral_jitter: 0.05}
      harvested: {lateral_jitter: 0.05}
      gap:
        degraded: [{row: left, missing_plant_prob: 0.25}, {row: right, missing_plant_prob: 0.9, start: 6.1, end: 14.8}]
