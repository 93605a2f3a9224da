#!/bin/bash
cd "$(dirname "$0")/../../.."  # the repository root
mkdir -p outputs/gap_mechanism
DEG="{row: left, missing_plant_prob: 0.25}, {row: right, missing_plant_prob: 0.95, start: 6.1, end: 14.8}"
COMMON="kicks=[0] seeds=[0,1,2,3,4,5] methods=[cfpp,lecropfollow]"
run() { .venv/bin/python recipes/probe_recovery.py $COMMON "scenarios=[$1]" "+overrides.degraded=[$DEG]" "${@:3}" out=outputs/gap_mechanism/occl_$2 > outputs/gap_mechanism/occl_$2.log 2>&1; }
run tasks/gap_row_harvested.yaml E_harvested_short_dense_occluders "+overrides.occluders={density: 0.15, size: 0.15}"
run tasks/gap_row.yaml F_flowering_short_sparse_occluders "+overrides.plant_height=[0.3,0.7]" "+overrides.occluders={density: 0.05, size: 0.1}"
