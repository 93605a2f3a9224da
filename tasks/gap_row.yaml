# Calibrated on the baselines alone (docs/results/field_calibration/README.md, recipes/config/calibrate_field_full.yaml):
# the dense low canopy and its dim light, the opposite (right) row thinned to p = 0.9 over the gap.
# The paper's unstructured row: an 8.7 m plantation gap on the left row from 6.1 m to 14.8 m, with the
# left row degraded (more missing plants) elsewhere. Runs alternate direction (navigate.py does that).
name: gap_row
stage: flowering
row_spacing: 0.75
row_length: 22.0
num_rows: 6
plant_spacing: 0.2
plant_spacing_jitter: 0.04
lateral_jitter: 0.04
plant_radius: [0.012, 0.02]
plant_height: [1.8, 2.4]
missing_plant_prob: 0.05
gaps:
  - {row: left, start: 6.1, end: 14.8}
degraded:
  - {row: left, missing_plant_prob: 0.25}
  - {row: right, missing_plant_prob: 0.9, start: 6.1, end: 14.8}
occluders: {density: 0.15, size: 0.15}
canopy: {closure: 1.4, leaves_per_plant: 4, height: [0.3, 0.9], droop_deg: 25.0}
light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45}
terrain: {roughness: 0.005, bump_height: 0.02}
start: {lane: center, offset: 0.0, heading: 0.0}
randomize: false
seed: 21
