"""Closed-loop recovery from a heading kick: does a method steer back after a disturbance at a given place?

Each run spawns the robot on the lane centre at ``spawn_at`` (m along the row in the travel direction), lets
the method drive, turns the robot in place by ``kick`` degrees (``Physics.turn_robot``: + counter-clockwise,
the body velocity turns with it) when it passes ``kick_at``, and follows it for ``follow`` metres or until a
collision. A kick of 0 measures the plain drive through the same stretch. Every (scenario, method, env seed,
direction, kick) is one run; each env seed draws its own field (mixed with the scenario's seed).

    python recipes/probe_recovery.py 'scenarios=[tasks/gap_row.yaml,tasks/gap_row_harvested.yaml]' \\
        "+overrides.degraded=[{row: right, missing_plant_prob: 0.95, start: 6.1, end: 14.8}]"
    python recipes/probe_recovery.py 'methods=[oracle]' 'kicks=[-5,5]' 'seeds=[0]' follow=2

Each step's trace also holds what the heatmap says (for camera methods): the pose CF++'s keypoint geometry
reads from its argmaxes and the row channels' entropies (nats).

Writes ``<out>.json`` (runs with their traces), ``<out>.csv`` (one row per run), ``<out>_summary.csv``
(passed and the mean peak |offset| after the kick, per scenario, method and kick), ``<out>_readings.csv`` (what
the argmax geometry reads against the true pose, with the near rows in view or gone: :func:`readings`) and ``<out>.png`` (offset
against the distance from the kick, every run, one panel per method and scenario); prints the summary.
"""

from __future__ import annotations

from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from lecrop_torchrl.evaluation.recovery import plot, readings, run_all, runs_for, summarize
from lecrop_torchrl.evaluation.report import write_csv
from lecrop_torchrl.io import write_json_atomic
from lecrop_torchrl.provenance import provenance


@hydra.main(config_path="config", config_name="probe_recovery", version_base="1.3")
def main(cfg: DictConfig) -> None:
    results = run_all(runs_for(cfg), int(cfg.workers))
    out = Path(cfg.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_json_atomic({"config": OmegaConf.to_container(cfg), "provenance": provenance(cfg), "runs": results},
                      f"{out}.json", indent=None)
    write_csv(Path(f"{out}.csv"), [{k: v for k, v in r.items() if k not in ("trace", "overrides")} for r in results])
    summary = summarize(results)
    write_csv(Path(f"{out}_summary.csv"), summary)
    fits = readings(results)
    if fits:
        write_csv(Path(f"{out}_readings.csv"), fits)
    plot(results, Path(f"{out}.png"))
    for s in summary + fits:
        print("  ".join(f"{k} {v}" for k, v in s.items()))
    print(f"wrote {out}.json, {out}.csv, {out}_summary.csv{', ' + str(out) + '_readings.csv' if fits else ''}, {out}.png")


if __name__ == "__main__":
    main()
