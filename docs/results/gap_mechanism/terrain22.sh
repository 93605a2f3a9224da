#!/bin/bash
cd "$(dirname "$0")/../../.."  # the repository root
mkdir -p outputs/gap_mechanism
DEG="{row: left, missing_plant_prob: 0.25}, {row: right, missing_plant_prob: 0.95, start: 6.1, end: 14.8}"
.venv/bin/python recipes/probe_recovery.py kicks=[0] seeds=[0,1,2,3,4,5] methods=[cfpp,lecropfollow] \
  "scenarios=[tasks/gap_row.yaml,tasks/gap_row_harvested.yaml]" "+overrides.degraded=[$DEG]" +overrides.seed=22 \
  out=outputs/gap_mechanism/terrain22 > outputs/gap_mechanism/terrain22.log 2>&1
