# Calibrated on the baselines alone (docs/results/field_calibration/README.md, recipes/config/calibrate_field_full.yaml):
# the dense low canopy and its dim light, stalks up to 4.5 cm off their row line
# (recipes/config/calibrate_field_full_field.yaml).
# The same plantation after harvest: residual short stalks, bare-soil palette, few leaves.
name: field_harvested
stage: harvested
row_spacing: 0.75
row_length: 74.6
num_rows: 8
plant_spacing: 0.2
plant_spacing_jitter: 0.04
lateral_jitter: 0.045
plant_radius: [0.012, 0.02]
plant_height: [0.3, 0.7]
missing_plant_prob: 0.12
gaps: []
random_gaps: {per_100m: 2.0, length: [0.5, 2.0]}
occluders: {density: 0.05, size: 0.1}
canopy: {closure: 1.4, leaves_per_plant: 4, height: [0.3, 0.9], droop_deg: 25.0}
light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45}
terrain: {roughness: 0.01, bump_height: 0.03}
start: {lane: [left_border, center, right_border], offset: 0.0, heading: 0.0}
randomize: false
seed: 12
