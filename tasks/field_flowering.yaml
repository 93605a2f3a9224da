# Calibrated on the baselines alone (docs/results/field_calibration/README.md, recipes/config/calibrate_field_full.yaml):
# the dense low canopy and its dim light, stalks up to 4.5 cm off their row line
# (recipes/config/calibrate_field_full_field.yaml).
# Late-season corn at flowering (VT-R1): dense lower-canopy leaves that occlude the camera, 74.6 m rows.
# Runs spread over the left-border, centre and right-border lanes (start.lane lists them, in run order).
name: field_flowering
stage: flowering
row_spacing: 0.75
row_length: 74.6
num_rows: 8
plant_spacing: 0.2
plant_spacing_jitter: 0.04
lateral_jitter: 0.045
plant_radius: [0.012, 0.02]
plant_height: [1.8, 2.4]
missing_plant_prob: 0.08
gaps: []
random_gaps: {per_100m: 2.0, length: [0.5, 2.0]}
occluders: {density: 0.25, size: 0.15}
canopy: {closure: 1.4, leaves_per_plant: 4, height: [0.3, 0.9], droop_deg: 25.0}
light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45}
terrain: {roughness: 0.01, bump_height: 0.03}
start: {lane: [left_border, center, right_border], offset: 0.0, heading: 0.0}
randomize: false
seed: 11
