# recipes/calibrate_field.py: realism levels driven by the baselines alone, scored against the paper's bands.
# Levels go from the plain world upwards; the first that meets every band is chosen (else the closest).
methods: [cfpp, crow]
field_runs: 12          # per method, flowering and harvested each (the paper's 12 runs of 74.6 m)
gap_runs: 15            # per method, pooled over gap_row and gap_row_harvested
row_length: null        # null: the task files' rows; a number: shorter rows for a screen (collisions are per 74.6 m)
seed: 0
workers: 2
max_steps_per_run: 20000
perception: {}          # per-method perception override, e.g. {cfpp: analytic} (default: each method's own)
backbone: null          # RowFollowNet weights for backbone perception (null: checkpoints/rowfollownet)
method_options: {}      # per-method policy options over the package configs, e.g. {crow: {outer_rows: true}};
                        # a level may carry its own method_options too (over these)
out: outputs/calibrate_field
levels:
  - name: plain
    overrides: {}
  - name: canopy
    overrides:
      canopy: {closure: 1.0}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45}
  - name: canopy_irregular
    overrides:
      canopy: {closure: 1.1}
      planting: {drift_amplitude: 0.15, drift_wavelength: 25.0, lean_deg: 10.0, lodged_prob: 0.03, double_prob: 0.1, missing_cluster: 3.0}
      ground_cover: {weeds_per_m2: 2.0, residue_per_m2: 1.0}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, flecks_per_m2: 1.0, exposure_target: 0.45}
  - name: dense
    overrides:
      canopy: {closure: 1.3, leaves_per_plant: 4}
      planting: {drift_amplitude: 0.2, drift_wavelength: 20.0, lean_deg: 15.0, lodged_prob: 0.05, double_prob: 0.15, missing_cluster: 4.0}
      ground_cover: {weeds_per_m2: 4.0, residue_per_m2: 2.0}
      terrain: {roughness: 0.005, bump_height: 0.02, furrow_depth: 0.03, rut_depth: 0.02}
      light: {ambient: 0.25, diffuse: 0.35, sun: 0.5, flecks_per_m2: 2.0, exposure_target: 0.45}

defaults:
  - _self_
  - override hydra/job_logging: stdout

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
