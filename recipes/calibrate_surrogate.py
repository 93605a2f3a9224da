"""Calibrate the analytic surrogate against the trained RowFollowNet on the same held-out states.

    python recipes/calibrate_surrogate.py

Writes ``src/lecrop_torchrl/perception/surrogate_calibrated.yaml`` (loaded by ``make_env(perception=
"analytic")``) and the comparison table/figure under ``docs/results/surrogate_calibration.*``.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import hydra
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import torch
import yaml
from omegaconf import DictConfig
from tqdm import tqdm

from lecrop_torchrl.io import write_json_atomic, write_text_atomic
from lecrop_torchrl.perception.analytic import CALIBRATED, SurrogateParams
from lecrop_torchrl.perception.backbone import load_backbone
from lecrop_torchrl.perception.calibration import (
    SEARCH,
    calibrate,
    comparison_rows,
    condition_stats,
    surrogate_heatmaps,
)
from lecrop_torchrl.perception.dataset import STAGE_SCENARIOS, load_split
from lecrop_torchrl.perception.training import predict
from lecrop_torchrl.provenance import provenance


def _plot(rows: list[dict], path: Path):
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.2))
    labels = [f"{r['stage'][:4]}/{r['condition'][:4]}/{r['channel'][:4]}" for r in rows]
    x = np.arange(len(rows))
    for ax, key, title in ((axes[0], "entropy", "median spatial entropy [nats]"),
                           (axes[1], "kp_err", "median keypoint error [heatmap px]")):
        ax.bar(x - 0.2, [r[f"{key}_backbone"] for r in rows], 0.4, label="backbone")
        ax.bar(x + 0.2, [r[f"{key}_surrogate"] for r in rows], 0.4, label="surrogate (calibrated)")
        ax.set_xticks(x, labels, rotation=90, fontsize=6)
        ax.set_title(title)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


@hydra.main(config_path="config", config_name="calibrate_surrogate", version_base="1.3")
def main(cfg: DictConfig) -> None:
    if cfg.start not in ("calibrated", "default"):
        raise SystemExit(f"start must be 'calibrated' or 'default', got {cfg.start!r}")
    torch.set_num_threads(cfg.threads)
    model = load_backbone(cfg.weights)
    out = Path(cfg.out)
    # a run over some stages keeps the others' calibration and comparison rows
    table = yaml.safe_load(CALIBRATED.read_text()) if CALIBRATED.is_file() else {"stages": {}}
    previous = json.loads(out.with_suffix(".json").read_text()) if out.with_suffix(".json").is_file() else {}
    rows = [r for r in previous.get("rows", []) if r["stage"] not in cfg.stages]
    report = {k: v for k, v in previous.get("stages", {}).items() if k not in cfg.stages}
    for stage in cfg.stages:
        data = load_split(cfg.data, "heldout", (stage,))
        backbone = predict(model, data["images"])
        ref = condition_stats(backbone, data)
        before = condition_stats(surrogate_heatmaps(data, SurrogateParams()), data)
        # the search is local (coordinate descent, then Powell): continuing from the stage's current
        # calibration can only improve on it; "default" starts over
        start = None
        if cfg.start == "calibrated" and stage in table.get("stages", {}):
            start = SurrogateParams(**table["stages"][stage])
        bar = tqdm(total=cfg.rounds * sum(len(v) for v in SEARCH.values()) + cfg.refine_evals,
                   desc=f"calibrating {stage}")
        params, score = calibrate(backbone, data, rounds=cfg.rounds, start=start, refine_evals=cfg.refine_evals,
                                  progress=lambda bar=bar: bar.update(1))
        bar.close()
        after = condition_stats(surrogate_heatmaps(data, params), data)
        table["stages"][stage] = dataclasses.asdict(params)
        stage_rows = comparison_rows(ref, after, stage)
        rows += stage_rows
        worst = max(max(abs(r["entropy_ratio"] - 1), abs(r["kp_err_ratio"] - 1)) for r in stage_rows)
        report[stage] = {"frames": int(len(data["images"])), "objective": round(score, 3),
                         "worst_relative_deviation": round(worst, 3), "within_25pct": bool(worst <= 0.25),
                         "default_rows": comparison_rows(ref, before, stage)}
        print(f"{stage}: worst relative deviation {worst:.1%} ({'within' if worst <= 0.25 else 'outside'} 25 %)")
    write_text_atomic("# written by recipes/calibrate_surrogate.py: surrogate parameters per stage\n"
                      + yaml.safe_dump(table, sort_keys=True), CALIBRATED)
    out.parent.mkdir(parents=True, exist_ok=True)
    rows.sort(key=lambda r: list(STAGE_SCENARIOS).index(r["stage"]))
    write_json_atomic({"rows": rows, "stages": report, "params": table, "provenance": provenance(cfg)},
                      out.with_suffix(".json"))
    lines = ["| stage | condition | channel | frames | entropy backbone | entropy surrogate | kp err backbone | "
             "kp err surrogate | entropy ratio | kp err ratio |", "|" + "---|" * 10]
    lines += [f"| {r['stage']} | {r['condition']} | {r['channel']} | {r['frames']} | {r['entropy_backbone']} | "
              f"{r['entropy_surrogate']} | {r['kp_err_backbone']} | {r['kp_err_surrogate']} | {r['entropy_ratio']} | "
              f"{r['kp_err_ratio']} |" for r in rows]
    write_text_atomic("\n".join(lines) + "\n", out.with_suffix(".md"))
    _plot(rows, out.with_suffix(".png"))
    print(f"wrote {CALIBRATED} and {out}.{{json,md,png}}")


if __name__ == "__main__":
    main()
