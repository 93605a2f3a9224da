# The plain world of gap_row.yaml before the field realism (regular rows, no canopy over the lane, flat light), kept
# for regression; evaluated with the backbone trained on such worlds.
# The paper's unstructured row: an 8.7 m plantation gap on the left row from 6.1 m to 14.8 m, with the
# left row degraded (more missing plants) elsewhere. Runs alternate direction (navigate.py does that).
name: gap_row_clean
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
occluders: {density: 0.15, size: 0.15}
terrain: {roughness: 0.005, bump_height: 0.02}
start: {lane: center, offset: 0.0, heading: 0.0}
randomize: false
seed: 21
backbone: checkpoints/rowfollownet_clean
