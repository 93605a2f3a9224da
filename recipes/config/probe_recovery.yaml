# recipes/probe_recovery.py: closed-loop recovery from a heading kick at a given place along the row.
scenarios: [tasks/gap_row.yaml, tasks/gap_row_harvested.yaml]   # one figure column per scenario
methods: [cfpp, lecropfollow]
spawn_at: 4.0             # m along the row (travel direction): the run starts on the lane centre here
kick_at: 8.5              # m: the robot is turned in place when it passes here (the gap: 6.1-14.8 m, 7.2-15.9 reversed)
follow: 5.0               # m driven after the kick before the run ends (unless it collides first)
kicks: [-4.0, 0.0, 4.0]   # deg, + counter-clockwise (toward the left row); 0: the plain drive
seeds: [0, 1, 2]          # env seeds: each draws its own field (mixed with the scenario's seed)
directions: [1, -1]
max_steps: 2000           # guard against a stuck robot (outcome "timeout")
workers: 2                # runs at once, one process each
threads: 1                # torch and Mesa threads per worker
overrides: {}             # scenario fields, e.g. '+overrides.degraded=[...]'
out: outputs/probe_recovery   # writes <out>.json, <out>.csv, <out>_summary.csv, <out>_readings.csv, <out>.png

defaults:
  - _self_
  - override hydra/job_logging: stdout

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
