# The plain world of field_flowering.yaml before the field realism (regular rows, no canopy over the lane, flat light), kept
# for regression; evaluated with the backbone trained on such worlds.
# Late-season corn at flowering (VT-R1): dense lower-canopy leaves that occlude the camera, 74.6 m rows.
# Runs spread over the left-border, centre and right-border lanes (start.lane lists them, in run order).
name: field_flowering_clean
stage: flowering
row_spacing: 0.75
row_length: 74.6
num_rows: 8
plant_spacing: 0.2
plant_spacing_jitter: 0.04
lateral_jitter: 0.04
plant_radius: [0.012, 0.02]
plant_height: [1.8, 2.4]
missing_plant_prob: 0.08
gaps: []
random_gaps: {per_100m: 2.0, length: [0.5, 2.0]}
occluders: {density: 0.25, size: 0.15}
terrain: {roughness: 0.01, bump_height: 0.03}
start: {lane: [left_border, center, right_border], offset: 0.0, heading: 0.0}
randomize: false
seed: 11
backbone: checkpoints/rowfollownet_clean
