# A stress test beyond the paper (not one of its experiments): gap_row with BOTH rows of the lane missing over
# the same 8.7 m (6.1-14.8 m), so the lane loses both row references at once; the left row stays degraded elsewhere.
name: gap_row_both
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
  - {row: right, start: 6.1, end: 14.8}
degraded:
  - {row: left, missing_plant_prob: 0.25}
occluders: {density: 0.15, size: 0.15}
terrain: {roughness: 0.005, bump_height: 0.02}
start: {lane: center, offset: 0.0, heading: 0.0}
randomize: false
seed: 21
