"""The occlusion rule under both readings of its "heading spike (>45°)": the perceived heading (what the
classifier uses) and the robot's own heading from its recorded path, with the rule's uncertainty condition,
per method, over the run files of an ``evaluate.py`` output folder.

    python recipes/failure_readings.py runs=docs/results/field_calibration/claim_test/runs out=...
"""

from __future__ import annotations

import json
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from lecrop_torchrl.evaluation.failures import heading_readings
from lecrop_torchrl.io import write_json_atomic
from lecrop_torchrl.provenance import provenance


@hydra.main(config_path="config", config_name="failure_readings", version_base="1.3")
def main(cfg: DictConfig) -> None:
    folder = Path(cfg.runs)
    files = sorted(folder.glob("*.json"))
    if not files:
        raise SystemExit(f"failure_readings: no run files (*.json) in {folder}")
    records = []
    for f in files:
        try:
            record = json.loads(f.read_text())["record"]
        except (json.JSONDecodeError, KeyError) as err:
            raise SystemExit(f"failure_readings: {f} is not an evaluation run file ({err})") from err
        if cfg.experiment in (None, record["experiment"]):
            records.append(record)
    table = heading_readings(records)
    print(f"{'method':20s} {'collisions':>10s} {'uncertain':>9s} {'perceived>45':>12s} {'robot>45':>8s} "
          f"{'occl. perceived':>15s} {'occl. robot':>11s}  robot heading median / p90 / max")
    for method, m in table.items():
        h = m["robot_heading_deg"]
        hs = f"{h['median']:.1f} / {h['p90']:.1f} / {h['max']:.1f}" if h else "-"
        print(f"{method:20s} {m['collisions']:10d} {m['uncertain']:9d} {m['perceived_spike']:12d} "
              f"{m['robot_spike']:8d} {m['occlusion_perceived']:15d} {m['occlusion_robot']:11d}  {hs}")
    if cfg.out:
        write_json_atomic({"methods": table, "runs": len(records),
                           "provenance": provenance(OmegaConf.to_container(cfg, resolve=True))}, cfg.out)
        print(f"wrote {cfg.out}")


if __name__ == "__main__":
    main()
