"""Calibrate the field's difficulty on the baselines alone: drive candidate realism levels with G1 CF++ and G3
CROW and pick the level where they reproduce the paper's field figures.

    python recipes/calibrate_field.py                                  # the levels of recipes/config/calibrate_field.yaml
    python recipes/calibrate_field.py field_runs=3 gap_runs=4 row_length=25 out=outputs/calibration_screen   # a screen

Each level is a set of scenario overrides applied to every task file (``overrides``), and optionally to one
protocol's task files only (``experiment_overrides: {field|harvested|gap: {...}}``); its runs are cached under
``<out>/runs/<level>/`` (an interrupted calibration resumes). Writes ``<out>/calibration.json`` (every figure,
the bands, the chosen level, what made it), ``calibration.md`` / ``.csv`` (the table) and ``calibration.png``.
The learned agent takes no part (:mod:`lecrop_torchrl.evaluation.field_calibration`).
"""

from __future__ import annotations

import time
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from lecrop_torchrl.envs import load_scenario
from lecrop_torchrl.evaluation.experiments import EXPERIMENTS, run_jobs
from lecrop_torchrl.evaluation.field_calibration import (
    TARGETS,
    level_jobs,
    pick_level,
    protocol_overrides,
    score_level,
    table_rows,
)
from lecrop_torchrl.evaluation.report import write_csv
from lecrop_torchrl.io import write_json_atomic, write_text_atomic
from lecrop_torchrl.paths import ROOT
from lecrop_torchrl.provenance import git_commit, provenance


def _plot(scores: dict, chosen: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(scores)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), dpi=110)
    for ax, key, label in ((axes[0], "field_collisions_per_row", "collisions per 74.6 m flowering row"),
                           (axes[1], "gap_successes_of_15", "gap successes of 15 (pooled)")):
        for m, color in (("cfpp", "C0"), ("crow", "C1")):
            band = TARGETS.get(f"{key}/{m}")
            values = [scores[n]["figures"].get(f"{key}/{m}") for n in names]
            ax.plot(range(len(names)), [float("nan") if v is None else v for v in values], "o-", color=color, label=m)
            if band is not None:
                ax.axhspan(band.lo, band.hi, color=color, alpha=0.12)
        ax.set_xticks(range(len(names)), names, rotation=30, ha="right", fontsize=7)
        ax.set_ylabel(label)
        ax.axvline(names.index(chosen), color="k", lw=0.8, ls="--")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    fig.suptitle("field calibration: shaded = the paper's band, dashed = the chosen level", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def calibrate(cfg: DictConfig) -> dict:
    out = Path(cfg.out)
    levels = OmegaConf.to_container(cfg.levels, resolve=True)
    if not levels:
        raise SystemExit("calibrate_field: levels is empty; give at least one {name, overrides}")
    names = [lv["name"] for lv in levels]
    if len(set(names)) != len(names):
        raise SystemExit(f"calibrate_field: level names must be unique, got {names}")
    perception = OmegaConf.to_container(cfg.perception, resolve=True) or {}
    method_options = cfg.get("method_options")
    method_options = OmegaConf.to_container(method_options, resolve=True) if method_options else {}
    unknown = sorted(set(method_options) - set(cfg.methods))
    if unknown:
        raise SystemExit(f"calibrate_field: method_options names {unknown}, not in methods {list(cfg.methods)}")
    commit = git_commit(short=True)
    scores, t0 = {}, time.time()
    for level in levels:
        overrides = level.get("overrides") or {}
        per_experiment = level.get("experiment_overrides") or {}
        try:
            # also validates the level
            gap_scn = load_scenario(ROOT / EXPERIMENTS["gap"][0][0], **protocol_overrides(overrides, per_experiment, "gap"))
            for name in ("field", "harvested"):
                load_scenario(ROOT / EXPERIMENTS[name][0][0], **protocol_overrides(overrides, per_experiment, name))
        except ValueError as err:
            raise SystemExit(f"calibrate_field: level {level['name']!r}: {err}") from err
        gap = (gap_scn.gaps[0].start, gap_scn.gaps[0].end) if gap_scn.gaps else None
        jobs = level_jobs(overrides, root=str(ROOT), methods=list(cfg.methods), field_runs=int(cfg.field_runs),
                          gap_runs=int(cfg.gap_runs), row_length=cfg.row_length, seed=int(cfg.seed),
                          perception=perception, max_steps=int(cfg.max_steps_per_run), backbone=cfg.backbone,
                          method_options={m: {**method_options.get(m, {}), **(level.get("method_options") or {}).get(m, {})}
                                          for m in cfg.methods},
                          experiment_overrides=per_experiment)
        cache = out / "runs" / level["name"]
        cache.mkdir(parents=True, exist_ok=True)
        records = run_jobs(jobs, backend="serial" if int(cfg.workers) <= 1 else "process", workers=int(cfg.workers),
                           cache_dir=cache, commit=commit)
        scores[level["name"]] = {**score_level(records, gap=gap), "overrides": overrides, "runs": len(records),
                                 **({"experiment_overrides": per_experiment} if per_experiment else {}),
                                 **({"method_options": level["method_options"]} if level.get("method_options") else {})}
        s = scores[level["name"]]
        print(f"{level['name']}: " + ", ".join(f"{k} {v:.2f}" if isinstance(v, float) else f"{k} {v}"
                                               for k, v in s["figures"].items() if not k.startswith("failure_modes")))
    chosen = pick_level(scores)
    rows = table_rows(scores, chosen)
    result = {"chosen": chosen, "chosen_meets_every_band": scores[chosen]["all_in_band"], "levels": scores,
              "targets": {k: [b.lo, b.hi] for k, b in TARGETS.items()}, "wall_s": round(time.time() - t0, 1),
              "provenance": provenance(OmegaConf.to_container(cfg, resolve=True), seeds=int(cfg.seed))}
    write_json_atomic(result, out / "calibration.json")
    write_csv(out / "calibration.csv", rows)
    lines = [f"# Field calibration ({commit})", "",
             f"Chosen level: **{chosen}** ({'meets every band' if result['chosen_meets_every_band'] else 'closest to the bands; not every band met'}).",
             "", "| level | target | band | measured | in band |", "|---|---|---|---|---|"]
    lines += [f"| {r['level']}{' (chosen)' if r['chosen'] else ''} | {r['target']} | {r['band']} | "
              f"{'–' if r['measured'] is None else r['measured']} | {r['in_band']} |" for r in rows]
    write_text_atomic("\n".join(lines) + "\n", out / "calibration.md")
    _plot(scores, chosen, out / "calibration.png")
    print(f"chosen: {chosen}; wrote {out / 'calibration.json'}, .md, .csv, .png")
    return result


@hydra.main(config_path="config", config_name="calibrate_field", version_base="1.3")
def main(cfg: DictConfig) -> None:
    calibrate(cfg)


if __name__ == "__main__":
    main()
