# recipes/compare_report.py: two methods compared inside one evaluate.py report (its metrics.json)
metrics: null   # the report's metrics.json
tests: []       # each {experiment: field|harvested|gap, a: <method>, b: <method>, measure: success|collisions, alternative: greater|less|two-sided}
out: null       # write the comparisons (per-run values, tests, input sha256, provenance) as JSON here

defaults:
  - _self_
  - override hydra/job_logging: stdout

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
