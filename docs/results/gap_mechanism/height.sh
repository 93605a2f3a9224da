#!/bin/bash
cd "$(dirname "$0")/../../.."  # the repository root
mkdir -p outputs/gap_mechanism
DEG="{row: left, missing_plant_prob: 0.25}, {row: right, missing_plant_prob: 0.95, start: 6.1, end: 14.8}"
COMMON="kicks=[0] seeds=[0,1,2,3,4,5] methods=[cfpp,lecropfollow]"
run() { .venv/bin/python recipes/probe_recovery.py $COMMON "scenarios=[$1]" "+overrides.degraded=[$DEG]" "${@:3}" out=outputs/gap_mechanism/height_$2 > outputs/gap_mechanism/height_$2.log 2>&1; }
run tasks/gap_row.yaml A_flowering_tall
run tasks/gap_row.yaml B_flowering_short "+overrides.plant_height=[0.3,0.7]"
run tasks/gap_row_harvested.yaml C_harvested_short
run tasks/gap_row_harvested.yaml D_harvested_tall "+overrides.plant_height=[1.8,2.4]"
