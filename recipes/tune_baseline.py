"""Tune a baseline's options on a grid, on short runs of a tuning scenario (never the gap row).

    python recipes/tune_baseline.py method=cfpp grid=recipes/config/baselines/tune_cfpp.yaml [runs=3 row_length=25]

Every combination is driven for ``runs`` runs (lanes cycling through ``start.lane``, directions alternating, seeds
100+i so they differ from the evaluation seeds 0..N-1) under the field protocol, and ranked by collisions, then
by RMS true lateral offset (ground truth read as a *metric*, never by the policy). Writes the ranked table to
``out``; the chosen values go into ``src/lecrop_torchrl/baselines/config/<method>.yaml`` by hand.
"""

from __future__ import annotations

import json

import hydra
import torch
from omegaconf import DictConfig

from lecrop_torchrl.evaluation.tuning import tune_grid


@hydra.main(config_path="config", config_name="tune_baseline", version_base="1.3")
def main(cfg: DictConfig) -> None:
    torch.set_num_threads(int(cfg.threads))
    try:
        result = tune_grid(cfg.method, cfg.grid, scenario=cfg.scenario, runs=int(cfg.runs),
                           row_length=float(cfg.row_length), out=cfg.out)
    except (FileNotFoundError, ValueError) as err:
        raise SystemExit(f"tune_baseline: {err}") from err
    best = result["ranked"][0]
    print("best:", json.dumps(best["options"]), "->", best["total_collisions"], "collisions,",
          f"rms offset {best['rms_offset']:.3f} m; wrote {cfg.out}")


if __name__ == "__main__":
    main()
