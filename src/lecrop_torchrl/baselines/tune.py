"""Grid tuning of a baseline on short runs of a tuning scenario (never the gap row).

    python -m lecrop_torchrl.baselines.tune method=cfpp grid=<yaml> [runs=3 row_length=25 out=<json>]

The grid file maps option paths (``reference.smoothing``, ``controller.weights``...) to lists of values;
every combination is driven for ``runs`` runs of the scenario (lanes cycling through ``start.lane``,
directions alternating, seeds 100+i so they differ from the evaluation seeds 0..N-1) under the field
protocol. Ranked by collisions, then by RMS true lateral offset (ground truth is read here as a *metric*,
never by the policy). Writes a JSON table; the chosen values go into ``baselines/config/<method>.yaml``.
"""

from __future__ import annotations

import itertools
import json
import sys
import time

import numpy as np
import torch
import yaml

from lecrop_torchrl.envs import load_scenario, make_env
from lecrop_torchrl.evaluation.field_protocol import run_field_protocol
from lecrop_torchrl.evaluation.methods import make_policy
from lecrop_torchrl.io import write_json_atomic


def _nest(path: str, value):
    out = value
    for k in reversed(path.split(".")):
        out = {k: out}
    return out


def _deep_update(a: dict, b: dict) -> dict:
    for k, v in b.items():
        a[k] = _deep_update(a.get(k, {}), v) if isinstance(v, dict) and isinstance(a.get(k), dict) else v
    return a


def evaluate(method: str, options: dict, scenario: str, runs: int, row_length: float, seed0: int = 100) -> dict:
    sc = load_scenario(scenario)
    policy, spec = make_policy(method, **options)
    perception = spec.perception
    sq, n, col = [], 0, []
    for i in range(runs):
        env = make_env(scenario, perception=perception, lidar=spec.lidar, seed=seed0 + i,
                       lane=sc.lanes[i % len(sc.lanes)], direction=-1 if i % 2 else 1, max_steps=None,
                       row_length=row_length)
        offs = []
        r = run_field_protocol(env, policy, on_step=lambda td, offs=offs: offs.append(float(td["next", "info", "offset"])))
        col.append(r.collisions)
        sq.append(float(np.sum(np.square(offs))))
        n += len(offs)
    return {"collisions": col, "total_collisions": int(sum(col)), "rms_offset": float(np.sqrt(sum(sq) / max(n, 1)))}


def main(argv: list[str]) -> None:
    torch.set_num_threads(1)
    args = dict(a.split("=", 1) for a in argv)
    method, grid_file = args["method"], args["grid"]
    scenario = args.get("scenario", "tasks/field_flowering.yaml")
    if "gap_row" in scenario:
        raise ValueError("baselines are never tuned on the gap row")
    runs, row_length = int(args.get("runs", 3)), float(args.get("row_length", 25))
    with open(grid_file) as f:
        grid = yaml.safe_load(f)
    keys = list(grid)
    table = []
    for values in itertools.product(*(grid[k] for k in keys)):
        opts: dict = {}
        for k, v in zip(keys, values, strict=True):
            _deep_update(opts, _nest(k, v))
        t0 = time.time()
        res = evaluate(method, opts, scenario, runs, row_length)
        res.update(options=dict(zip(keys, values, strict=True)), wall_s=round(time.time() - t0, 1))
        table.append(res)
        print(json.dumps(res), flush=True)
    table.sort(key=lambda r: (r["total_collisions"], r["rms_offset"]))
    out = args.get("out", f"outputs/tune_{method}.json")
    write_json_atomic({"method": method, "scenario": scenario, "runs": runs, "row_length": row_length,
                       "ranked": table}, out)
    print("best:", json.dumps(table[0]["options"]), "->", table[0]["total_collisions"], "collisions,",
          f"rms offset {table[0]['rms_offset']:.3f} m; wrote {out}")


if __name__ == "__main__":
    main(sys.argv[1:])
