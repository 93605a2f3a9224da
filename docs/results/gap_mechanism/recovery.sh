#!/bin/bash
cd "$(dirname "$0")/../../.."  # the repository root
mkdir -p outputs/gap_mechanism
.venv/bin/python recipes/probe_recovery.py \
  "+overrides.degraded=[{row: left, missing_plant_prob: 0.25}, {row: right, missing_plant_prob: 0.95, start: 6.1, end: 14.8}]" \
  out=outputs/gap_mechanism/recovery_p0.95 > outputs/gap_mechanism/recovery_p0.95.log 2>&1
