# recipes/evaluate.py: the paper's experiments (field trials, harvested generalisation, gap ablation, failure modes).
#   python recipes/evaluate.py experiment=all out_dir=outputs/eval
experiment: all           # field | harvested | gap | failures | all   (failures = field + gap runs, classified)
out_dir: outputs/eval
seed: 0
runs: {field: 12, harvested: 12, gap: 15}
methods: {}               # per experiment, e.g. +methods.gap=[cfpp,lecropfollow]; default: the paper's
perception: null          # force one perception for every method (default: each method's own)
agent_checkpoint: null    # an agent checkpoint for the lecropfollow* methods (default: the shipped one)
agent_options: {}         # their policy options, e.g. +agent_options.choice=mean (the paper's elite mean)
backbone: null            # RowFollowNet weights for backbone perception (null: checkpoints/rowfollownet)
overrides: {}             # scenario fields for every experiment (CI: +overrides.row_length=...)
backend: process          # serial | process | ray
workers: 2                # worker processes / Ray CPUs (one run per core)
ray_address: null         # an existing Ray cluster (ray.init(address=...)); null starts a local one
max_steps_per_run: 20000
resume: true              # re-use the finished runs in ${out_dir}/runs (same jobs, same weights)

defaults:
  - _self_
  - override hydra/job_logging: stdout

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
