# The plain world of field_harvested.yaml before the field realism (regular rows, no canopy over the lane, flat light), kept
# for regression; evaluated with the backbone trained on such worlds.
# The same plantation after harvest: residual short stalks, bare-soil palette, few leaves.
name: field_harvested_clean
stage: harvested
row_spacing: 0.75
row_length: 74.6
num_rows: 8
plant_spacing: 0.2
plant_spacing_jitter: 0.04
lateral_jitter: 0.04
plant_radius: [0.012, 0.02]
plant_height: [0.3, 0.7]
missing_plant_prob: 0.12
gaps: []
random_gaps: {per_100m: 2.0, length: [0.5, 2.0]}
occluders: {density: 0.05, size: 0.1}
terrain: {roughness: 0.01, bump_height: 0.03}
start: {lane: [left_border, center, right_border], offset: 0.0, heading: 0.0}
randomize: false
seed: 12
backbone: checkpoints/rowfollownet_clean
