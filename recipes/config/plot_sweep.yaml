# recipes/plot_sweep.py: success rates of several evaluate.py outputs against a swept value.
points: []          # [[value, out_dir], ...]
xlabel: swept value
experiment: gap
methods: null      # only these methods, e.g. [cfpp,crow,lecropfollow]; null: all
out: outputs/sweep  # writes <out>.csv and <out>.png

defaults:
  - _self_
  - override hydra/job_logging: stdout

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
