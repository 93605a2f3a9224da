"""Grid tuning of a baseline on short runs of a tuning scenario (never the gap row): ``recipes/tune_baseline.py``.

The grid file maps option paths (``reference.smoothing``, ``controller.weights``...) to lists of values;
every combination is driven for ``runs`` runs of the scenario (lanes cycling through ``start.lane``,
directions alternating, seeds 100+i so they differ from the evaluation seeds 0..N-1) under the field
protocol. Ranked by collisions, then by RMS true lateral offset (ground truth is read here as a *metric*,
never by the policy). Writes a JSON table; the chosen values go into ``baselines/config/<method>.yaml``.
"""

from __future__ import annotations

import itertools
import json
import time
from pathlib import Path

import numpy as np
import yaml

from lecrop_torchrl.envs import load_scenario, make_env
from lecrop_torchrl.evaluation.field_protocol import run_field_protocol
from lecrop_torchrl.evaluation.methods import make_policy
from lecrop_torchrl.io import write_json_atomic
from lecrop_torchrl.provenance import provenance


def _nest(path: str, value):
    out = value
    for k in reversed(path.split(".")):
        out = {k: out}
    return out


def _deep_update(a: dict, b: dict) -> dict:
    for k, v in b.items():
        a[k] = _deep_update(a.get(k, {}), v) if isinstance(v, dict) and isinstance(a.get(k), dict) else v
    return a


def score_options(method: str, options: dict, scenario: str, runs: int, row_length: float, seed0: int = 100) -> dict:
    """Collisions per run and RMS true lateral offset of ``method`` with ``options`` on ``runs`` short runs."""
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


def tune_grid(method: str, grid_file: str | Path, *, scenario: str = "tasks/field_flowering.yaml", runs: int = 3,
              row_length: float = 25.0, out: str | Path | None = None) -> dict:
    """Drive every combination of ``grid_file``'s values; returns (and writes to ``out``) the ranked table."""
    if "gap_row" in str(scenario):
        raise ValueError(f"scenario={scenario}: baselines are never tuned on the gap row")
    grid_file = Path(grid_file)
    if not grid_file.is_file():
        raise FileNotFoundError(f"grid={grid_file}: no such grid file")
    grid = yaml.safe_load(grid_file.read_text())
    if not isinstance(grid, dict) or not all(isinstance(v, list) and v for v in grid.values()):
        raise ValueError(f"grid={grid_file}: expected a mapping of option paths to non-empty lists of values")
    keys = list(grid)
    table = []
    for values in itertools.product(*(grid[k] for k in keys)):
        opts: dict = {}
        for k, v in zip(keys, values, strict=True):
            _deep_update(opts, _nest(k, v))
        t0 = time.time()
        res = score_options(method, opts, scenario, runs, row_length)
        res.update(options=dict(zip(keys, values, strict=True)), wall_s=round(time.time() - t0, 1))
        table.append(res)
        print(json.dumps(res), flush=True)
    table.sort(key=lambda r: (r["total_collisions"], r["rms_offset"]))
    result = {"method": method, "scenario": str(scenario), "runs": runs, "row_length": row_length, "ranked": table,
              "provenance": provenance({"method": method, "grid": str(grid_file), "grid_values": grid})}
    if out is not None:
        write_json_atomic(result, out)
    return result
