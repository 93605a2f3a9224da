# A screen of the canopy's effect on G3 CROW alone (it needs no backbone): short rows, few runs.
#   python recipes/calibrate_field.py --config-name calibrate_field_screen_crow
defaults:
  - calibrate_field
  - _self_

methods: [crow]
field_runs: 3
gap_runs: 4
row_length: 25.0
workers: 1
out: outputs/calibration_screen_crow
levels:
  - name: plain
    overrides: {}
  - name: canopy_high_1.0        # leaves 0.6-1.6 m: above the LiDAR's 0.45 m plane
    overrides:
      canopy: {closure: 1.0, height: [0.6, 1.6]}
  - name: canopy_low_0.5         # leaves from 0.3 m reach half-way into the lane, through the LiDAR plane
    overrides:
      canopy: {closure: 0.5, height: [0.3, 1.4]}
  - name: canopy_low_0.8
    overrides:
      canopy: {closure: 0.8, height: [0.3, 1.4]}
  - name: canopy_low_1.0
    overrides:
      canopy: {closure: 1.0, height: [0.3, 1.4]}
  - name: weeds_lean_high_1.0
    overrides:
      canopy: {closure: 1.0, height: [0.6, 1.6]}
      planting: {lean_deg: 12.0, lodged_prob: 0.04, double_prob: 0.1, missing_cluster: 3.0}
      ground_cover: {weeds_per_m2: 4.0, weed_height: [0.2, 0.5], residue_per_m2: 2.0}
