# recipes/probe_dispersion.py: the backbone's heatmap dispersion (spatial entropy per channel) in the agent's
# training world against the field's worlds (the task files: the calibrated level), at the same poses in every world.
training: train_cylinders          # the world the agent trains in (a key of worlds)
worlds:
  train_cylinders: {scenario: tasks/train_cylinders.yaml, overrides: {}}
  field_flowering: {scenario: tasks/field_flowering.yaml, overrides: {}}
  field_harvested: {scenario: tasks/field_harvested.yaml, overrides: {}}
  gap_row: {scenario: tasks/gap_row.yaml, overrides: {}}
  gap_row_harvested: {scenario: tasks/gap_row_harvested.yaml, overrides: {}}
  field_flowering_clean: {scenario: tasks/field_flowering_clean.yaml, overrides: {}}  # the plain world, for contrast
perception: backbone               # backbone | analytic
backbone: null                     # RowFollowNet weights (null: each scenario's own, else checkpoints/rowfollownet)
draw: {fields: 8, per_field: 12, margin: 2.0, offset: 0.1, heading_deg: 8.0, seed: 0}
alpha: 0.05
threads: 1
out: outputs/probe_dispersion      # writes dispersion.json, .csv, .png there

defaults:
  - _self_
  - override hydra/job_logging: stdout

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
