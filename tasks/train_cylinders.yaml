# The simplified training world of the paper: untextured cylinders, 0.75 m rows, colours 80/10/10.
# Re-drawn every episode (randomize: true): plant positions, sizes, colours, missing plants, random gaps (some
# one-sided with a thinned opposite row),
# start offset and heading.
name: train_cylinders
stage: cylinders
row_spacing: 0.75
row_length: 30.0
num_rows: 4
plant_spacing: 0.3
plant_spacing_jitter: 0.05
lateral_jitter: 0.03
plant_radius: [0.03, 0.06]
plant_height: [0.6, 1.4]
colors: {green: 0.8, red: 0.1, blue: 0.1}
missing_plant_prob: 0.05
gaps: []
# random gaps: half of them with the row across one neighbouring lane thinned over the same stretch (a one-sided
# gap as gap_row's), so that the training heatmaps are at least as dispersed as the field's gaps
# (docs/results/lecropfollow_training/README.md, dispersion)
random_gaps: {per_100m: 8.0, length: [1.0, 6.0], opposite_thinned: 0.5, opposite_missing: [0.6, 0.95]}
occluders: {density: 0.0, size: 0.15}
terrain: {roughness: 0.0, bump_height: 0.0}
start: {lane: center, offset: [-0.08, 0.08], heading: [-10.0, 10.0]}
randomize: true
seed: 0
