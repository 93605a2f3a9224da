# recipes/compare_success.py: Fisher's exact test of two methods' successes (navigate.py summaries, pooled)
a: []                   # summary.json files of method A
b: []                   # summary.json files of method B
alternative: greater    # greater (one-sided: A succeeds more often) | less | two-sided
out: null               # write the result (counts, inputs with sha256, test, provenance) as JSON here

defaults:
  - _self_
  - override hydra/job_logging: stdout

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
