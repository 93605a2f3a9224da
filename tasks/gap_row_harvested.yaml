# Calibrated on the baselines alone (docs/results/field_calibration/README.md, recipes/config/calibrate_field_full.yaml):
# the dense low canopy and its dim light, the opposite (right) row thinned to p = 0.9 over the gap.
# The paper's gap row after harvest: the same rows, plants and 8.7 m gap as gap_row.yaml (left row, 6.1-14.8 m,
# left row degraded), with the harvested stage's look (residual short stalks, bare-soil palette, few leaves, as in
# field_harvested.yaml). The paper pools its 15 gap runs across the two stages; the gap experiment alternates them.
name: gap_row_harvested
stage: harvested
row_spacing: 0.75
row_length: 22.0
num_rows: 6
plant_spacing: 0.2
plant_spacing_jitter: 0.04
lateral_jitter: 0.04
plant_radius: [0.012, 0.02]
plant_height: [0.3, 0.7]
missing_plant_prob: 0.05
gaps:
  - {row: left, start: 6.1, end: 14.8}
degraded:
  - {row: left, missing_plant_prob: 0.25}
  - {row: right, missing_plant_prob: 0.9, start: 6.1, end: 14.8}
occluders: {density: 0.05, size: 0.1}
canopy: {closure: 1.4, leaves_per_plant: 4, height: [0.3, 0.9], droop_deg: 25.0}
light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45}
terrain: {roughness: 0.005, bump_height: 0.02}
start: {lane: center, offset: 0.0, heading: 0.0}
randomize: false
seed: 21
