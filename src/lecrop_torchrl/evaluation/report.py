"""Aggregate experiment runs into the paper's tables, statistics and figures, and write ``report.md``.

Input: the run records of :func:`lecrop_torchrl.evaluation.experiments.run_job`. Output (into
``out_dir``): ``metrics.json`` (deterministic: no wall-clock figures), ``field.csv``, ``field_runs.csv``,
``harvested.csv``, ``gap.csv``, ``failures.csv``, PNG figures and ``report.md`` with the paper's numbers
beside ours. :func:`plot_sweep` draws the success rates of several such outputs against a swept value.
"""

from __future__ import annotations

import csv
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from .failures import FAILURE_MODES, PHYSICAL, SEMANTIC
from .stats import mann_whitney

__all__ = ["PAPER", "aggregate", "plot_sweep", "write_csv", "write_outputs"]

#: The paper's numbers (Tables II-III, Sec. V-B/C/D).
PAPER = {
    "field": {"cfpp": (5.3, 1.6, 38.9), "crow": (6.5, 1.4, 37.9), "lecropfollow": (5.1, 1.8, 38.9)},
    "lecropfollow_runs": [(8, 18.1), (4, 38.9), (7, 16.5), (8, 21.3), (4, 30.3), (6, 24.2), (4, 27.4), (4, 26.4),
                          (3, 38.7), (3, 35.3), (4, 31.3), (6, 26.9)],
    "harvested": {"collisions": (4.8, 1.5), "max_dist": (28.4, 5.7), "U_collisions": 63, "p_collisions": 0.62,
                  "U_distance": 68, "p_distance": 0.74},
    "gap_success": {"cfpp": 0.067, "crow": 0.533, "lecropfollow": 0.933},
    "gap_failures_into_gap_m": 8.1,
    "semantic_failures": {"cfpp": 70, "lecropfollow": 29},
}
LABELS = {"cfpp": "G1 CF++", "cfpp_sampling": "G2 Gauss. sampling", "crow": "G3 CROW", "lecropfollow_prior": "L1 prior",
          "lecropfollow_h1": "L2 H=1", "lecropfollow": "L3 LeCropFollow", "oracle": "oracle"}


def _by(records, **match) -> list[dict]:
    return [r for r in records if all(r.get(k) == v for k, v in match.items())]


def _methods(records, experiment) -> list[str]:
    seen: list[str] = []
    for r in records:
        if r["experiment"] == experiment and r["method"] not in seen:
            seen.append(r["method"])
    return seen


def _stats(runs: list[dict]) -> dict[str, float]:
    col = np.array([r["collisions"] for r in runs], float)
    clear = np.array([r["max_dist_without_collision"] for r in runs], float)
    return {
        "runs": len(runs),
        "collisions_mean": float(col.mean()),
        "collisions_std": float(col.std(ddof=1)) if len(col) > 1 else 0.0,
        "collisions_median": float(np.median(col)),
        "max_dist_mean": float(clear.mean()),
        "max_dist_std": float(clear.std(ddof=1)) if len(clear) > 1 else 0.0,
        "max_dist_max": float(clear.max()),
        "success_rate": float((col == 0).mean()),
        "completed": int(sum(r["completed"] for r in runs)),
    }


def _gap_position(failure: dict, run: dict, gap: tuple[float, float]) -> float:
    """Metres into the gap (in the travel direction) of a failure; negative before the gap."""
    x_along = failure["x"]
    start, end = gap
    if run["direction"] > 0:
        return x_along - start
    return x_along - (run["row_length"] - end)


def aggregate(records: list[dict], *, gap: tuple[float, float] | None = None) -> dict[str, Any]:
    """All metrics of the experiments present in ``records``."""

    metrics: dict[str, Any] = {}
    if _by(records, experiment="field"):
        metrics["field"] = {m: _stats(_by(records, experiment="field", method=m)) for m in _methods(records, "field")}
    if _by(records, experiment="harvested"):
        harv = _by(records, experiment="harvested", method="lecropfollow")
        entry: dict[str, Any] = {"lecropfollow": _stats(harv)}
        flow = _by(records, experiment="field", method="lecropfollow")
        if flow and harv:
            for name, key in (("collisions", "collisions"), ("distance", "max_dist_without_collision")):
                test = mann_whitney([r[key] for r in flow], [r[key] for r in harv], alternative="two-sided")
                entry[f"mannwhitney_{name}"] = {"U": test["U"], "p": test["p_value"]}
        metrics["harvested"] = entry
    if _by(records, experiment="gap"):
        gap_m: dict[str, Any] = {}
        for m in _methods(records, "gap"):
            runs = _by(records, experiment="gap", method=m)
            entry = _stats(runs)
            entry["collisions_per_run"] = [r["collisions"] for r in runs]
            # the paper pools the gap runs over two stages (one scenario file each): successes / runs per file
            clean: dict[str, list[bool]] = {}
            for r in runs:
                clean.setdefault(r["scenario"], []).append(r["collisions"] == 0)
            entry["success_by_scenario"] = {name: [sum(v), len(v)] for name, v in clean.items()}
            if gap is not None:
                entry["failure_m_into_gap"] = [round(_gap_position(f, r, gap), 2) for r in runs for f in r["failures"]]
            gap_m[m] = entry
        metrics["gap"] = gap_m
    fails = [(r["method"], f) for r in records if r["experiment"] in ("field", "gap") for f in r["failures"]]
    if _by(records, experiment="field") or _by(records, experiment="gap"):
        per: dict[str, Any] = {}
        for m in dict.fromkeys(r["method"] for r in records if r["experiment"] in ("field", "gap")):
            c = Counter(f.get("cause", "other") for mm, f in fails if mm == m)
            per[m] = {"modes": {k: c.get(k, 0) for k in FAILURE_MODES},
                      "semantic": sum(c.get(k, 0) for k in SEMANTIC),
                      "physical": sum(c.get(k, 0) for k in PHYSICAL),
                      "other": c.get("other", 0), "total": sum(c.values())}
        ratio = None
        if "cfpp" in per and "lecropfollow" in per and per["lecropfollow"]["semantic"]:
            ratio = per["cfpp"]["semantic"] / per["lecropfollow"]["semantic"]
        metrics["failures"] = {"per_method": per, "semantic_ratio_cfpp_over_lecropfollow": ratio}
    return metrics


def write_csv(path: Path, rows: list[dict]) -> None:
    """``rows`` (dicts with the first row's keys) as a CSV table at ``path``; nothing for no rows."""
    if not rows:
        return
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def _paired_bars(ax, methods, a, b, labels, ylabel=None, fontsize=8, rotation=0):
    """Two bars per method (``a`` left, ``b`` right, the second lighter), labelled x ticks, legend."""
    x = np.arange(len(methods))
    ax.bar(x - 0.2, a, 0.4, label=labels[0])
    ax.bar(x + 0.2, b, 0.4, label=labels[1], alpha=0.6)
    ax.set_xticks(x, [LABELS.get(m, m) for m in methods], fontsize=fontsize, rotation=rotation)
    if ylabel:
        ax.set_ylabel(ylabel)
    ax.legend(fontsize=7)


def _save(fig, out: Path, name: str, made: list[str]) -> None:
    fig.tight_layout()
    fig.savefig(out / name, dpi=120)
    import matplotlib.pyplot as plt

    plt.close(fig)
    made.append(name)


def _figures(metrics: dict, out: Path, gap: tuple[float, float] | None) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    made = []
    if "field" in metrics:
        ms = list(metrics["field"])
        fig, ax = plt.subplots(1, 2, figsize=(9, 3.4))
        _paired_bars(ax[0], ms, [metrics["field"][m]["collisions_mean"] for m in ms],
                     [PAPER["field"].get(m, (np.nan,))[0] for m in ms], ("ours (sim)", "paper (field)"),
                     "collisions per run")
        _paired_bars(ax[1], ms, [metrics["field"][m]["max_dist_max"] for m in ms],
                     [PAPER["field"].get(m, (0, 0, np.nan))[2] for m in ms], ("ours (sim)", "paper (field)"),
                     "max distance w/o collision [m]")
        fig.suptitle("Field trials, flowering stage")
        _save(fig, out, "field.png", made)
    if "gap" in metrics:
        ms = list(metrics["gap"])
        fig, ax = plt.subplots(1, 2, figsize=(10, 3.6))
        ax[0].boxplot([metrics["gap"][m]["collisions_per_run"] for m in ms], tick_labels=[LABELS.get(m, m) for m in ms])
        ax[0].set_ylabel("collisions per run")
        ax[0].tick_params(axis="x", labelsize=7, rotation=20)
        _paired_bars(ax[1], ms, [metrics["gap"][m]["success_rate"] * 100 for m in ms],
                     [PAPER["gap_success"].get(m, np.nan) * 100 for m in ms], ("ours (sim)", "paper"),
                     "success rate [%]", fontsize=7, rotation=20)
        fig.suptitle("Gap ablation (runs per method as configured)")
        _save(fig, out, "gap.png", made)
        if any(metrics["gap"][m].get("failure_m_into_gap") for m in ms):
            fig, ax = plt.subplots(figsize=(7, 3))
            for i, m in enumerate(ms):
                pos = metrics["gap"][m].get("failure_m_into_gap", [])
                ax.plot(pos, np.full(len(pos), i) + np.linspace(-0.15, 0.15, len(pos)), "x", ms=6)
            ax.axvspan(0, (gap[1] - gap[0]) if gap else 0.0, color="orange", alpha=0.25, label="gap")
            ax.set_yticks(range(len(ms)), [LABELS.get(m, m) for m in ms], fontsize=7)
            ax.set_xlabel("collision position [m into the gap, travel direction]")
            ax.legend(fontsize=7)
            _save(fig, out, "gap_failure_positions.png", made)
    if "failures" in metrics:
        per = metrics["failures"]["per_method"]
        ms = list(per)
        fig, ax = plt.subplots(1, 2, figsize=(10, 3.6))
        bottom = np.zeros(len(ms))
        for mode in FAILURE_MODES:
            vals = np.array([per[m]["modes"][mode] for m in ms], float)
            ax[0].bar(range(len(ms)), vals, bottom=bottom, label=mode)
            bottom += vals
        ax[0].set_xticks(range(len(ms)), [LABELS.get(m, m) for m in ms], fontsize=7, rotation=20)
        ax[0].set_ylabel("collisions")
        ax[0].legend(fontsize=6)
        _paired_bars(ax[1], ms, [per[m]["semantic"] for m in ms], [per[m]["physical"] for m in ms],
                     ("semantic", "physical"), "collisions", fontsize=7, rotation=20)
        fig.suptitle("Failure modes (field + gap runs, classified from telemetry)")
        _save(fig, out, "failures.png", made)
    return made



def _fmt(x, nd=1):
    return "–" if x is None or (isinstance(x, float) and np.isnan(x)) else f"{x:.{nd}f}"


def _report(metrics: dict, figures: list[str], meta: dict) -> str:
    lines = ["# LeCropFollow experiments (simulation)", "",
             f"Commit `{meta.get('commit')}`, seed {meta.get('seed')}, backend {meta.get('backend')}"
             f" x{meta.get('workers')}, wall-clock {meta.get('wall_s', 0) / 60:.1f} min on this machine.",
             f"Config: `{meta.get('config')}`",
             f"Scenario overrides: `{(meta.get('provenance') or {}).get('scenario_overrides', {})}`", ""]
    ran = meta.get("run_commits") or {}
    if set(ran) - {meta.get("commit")}:
        lines[-1:-1] = ["Runs re-used from the run cache were computed by other commits (runs per commit): "
                        + ", ".join(f"`{c}` {n}" for c, n in sorted(ran.items(), key=lambda kv: -kv[1])) + ".", ""]
    compute = meta.get("compute_s")
    if compute and compute.get("runs_timed"):
        lines[-1:-1] = [f"Run compute time (each run's wall-clock in its worker, cached runs included where timed): "
                        f"{compute['sum'] / 60:.1f} worker-min over {compute['runs_timed']} timed runs, i.e. "
                        f"{compute['sum'] / 60 / max(int(meta.get('workers') or 1), 1):.1f} min on "
                        f"{meta.get('workers')} workers without the cache.", ""]
    if "field" in metrics:
        lines += ["## Field trials, flowering stage (Table III)", "",
                  "| method | runs | collisions/run (ours) | paper | max dist w/o col. [m] (ours, max / mean) | paper |",
                  "|---|---|---|---|---|---|"]
        for m, s in metrics["field"].items():
            p = PAPER["field"].get(m)
            lines.append(f"| {LABELS.get(m, m)} | {s['runs']} | {_fmt(s['collisions_mean'])} ± {_fmt(s['collisions_std'])}"
                         f" | {f'{p[0]} ± {p[1]}' if p else '–'} | {_fmt(s['max_dist_max'])} / {_fmt(s['max_dist_mean'])}"
                         f" | {p[2] if p else '–'} |")
        lines.append("")
    if "harvested" in metrics:
        h = metrics["harvested"]
        s = h["lecropfollow"]
        pc, pd = PAPER["harvested"]["collisions"], PAPER["harvested"]["max_dist"]
        lines += ["## Harvested-stage generalisation", "",
                  f"LeCropFollow, {s['runs']} runs: {_fmt(s['collisions_mean'])} ± {_fmt(s['collisions_std'])} collisions"
                  f" (paper {pc[0]} ± {pc[1]}), max collision-free distance {_fmt(s['max_dist_mean'])} ± "
                  f"{_fmt(s['max_dist_std'])} m (paper {pd[0]} ± {pd[1]})."]
        for name in ("collisions", "distance"):
            mw = h.get(f"mannwhitney_{name}")
            if mw:
                lines.append(f"- Mann–Whitney U (two-sided) vs flowering, {name}: U = {mw['U']:.1f}, p = {mw['p']:.3f}"
                             f" (paper U = {PAPER['harvested'][f'U_{name}']}, p = {PAPER['harvested'][f'p_{name}']})")
        lines.append("")
    if "gap" in metrics:
        lines += ["## Gap ablation (Fig. 6)", "", "| method | runs | success (ours) | paper | collisions/run median (mean) "
                  "| successes per scenario |", "|---|---|---|---|---|---|"]
        for m, s in metrics["gap"].items():
            p = PAPER["gap_success"].get(m)
            per = ", ".join(f"{name} {k}/{n}" for name, (k, n) in s.get("success_by_scenario", {}).items())
            lines.append(f"| {LABELS.get(m, m)} | {s['runs']} | {s['success_rate']:.1%} | {f'{p:.1%}' if p else '–'}"
                         f" | {_fmt(s['collisions_median'])} ({_fmt(s['collisions_mean'], 2)}) | {per} |")
        pos = [x for s in metrics["gap"].values() for x in s.get("failure_m_into_gap", [])]
        if pos:
            lines.append(f"\nCollision positions relative to the gap entry: median {np.median(pos):.1f} m "
                         f"(paper: CF++ failures cluster around {PAPER['gap_failures_into_gap_m']} m into the gap).")
        lines.append("")
    if "failures" in metrics:
        f = metrics["failures"]
        lines += ["## Failure modes (Fig. 5)", "", "| method | " + " | ".join(FAILURE_MODES) + " | semantic | physical |",
                  "|---|" + "---|" * (len(FAILURE_MODES) + 2)]
        for m, s in f["per_method"].items():
            lines.append(f"| {LABELS.get(m, m)} | " + " | ".join(str(s["modes"][k]) for k in FAILURE_MODES)
                         + f" | {s['semantic']} | {s['physical']} |")
        r = f["semantic_ratio_cfpp_over_lecropfollow"]
        if {"cfpp", "lecropfollow"} <= set(f["per_method"]):
            ratio = _fmt(r, 2) if r is not None else "undefined (LeCropFollow had no semantic failure)"
            lines.append(f"\nSemantic failures CF++ / LeCropFollow: {ratio} (paper: 70 / 29 = 2.4x).")
        lines.append("")
    if figures:
        lines += ["## Figures", ""] + [f"![{p}]({p})" for p in figures] + [""]
    return "\n".join(lines)


def write_outputs(records: list[dict], out_dir: str | Path, *, meta: dict, gap: tuple[float, float] | None) -> dict:
    """Write metrics.json, CSV tables, figures and report.md; returns the metrics."""
    from ..io import write_json_atomic, write_text_atomic

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    metrics = aggregate(records, gap=gap)
    payload = {"metrics": metrics, "seed": meta.get("seed"), "config": meta.get("config"),
               "provenance": meta.get("provenance"),
               "runs": [{k: v for k, v in r.items() if k != "path"} for r in records]}
    write_json_atomic(payload, out / "metrics.json")
    for exp in ("field", "gap"):
        if exp in metrics:
            write_csv(out / f"{exp}.csv", [{"method": m, **{k: v for k, v in s.items() if not isinstance(v, list | dict)},
                                             **{f"successes_{n}": f"{k}/{t}" for n, (k, t) in
                                                s.get("success_by_scenario", {}).items()}}
                                            for m, s in metrics[exp].items()])
    if "harvested" in metrics:
        write_csv(out / "harvested.csv", [{"method": "lecropfollow", **metrics["harvested"]["lecropfollow"]}])
    write_csv(out / "field_runs.csv", [{"run": r["index"] + 1, "method": r["method"], "direction": r["direction"],
                                         "lane": r["lane"], "collisions": r["collisions"],
                                         "max_dist_without_collision": r["max_dist_without_collision"]}
                                        for r in records if r["experiment"] in ("field", "harvested")])
    if "failures" in metrics:
        write_csv(out / "failures.csv", [{"method": m, **s["modes"], "semantic": s["semantic"], "physical": s["physical"]}
                                          for m, s in metrics["failures"]["per_method"].items()])
    figures = _figures(metrics, out, gap)
    write_text_atomic(_report(metrics, figures, meta), out / "report.md")
    return metrics


def plot_sweep(points: list[tuple[float, str | Path]], out: str | Path, *, xlabel: str, experiment: str = "gap",
               methods: list[str] | None = None) -> list[dict]:
    """Success rate per method against a swept scenario value: ``points`` are ``(value, out_dir)`` pairs of
    :func:`write_outputs` directories (``methods``: only these; default all). Writes ``<out>.csv`` and
    ``<out>.png`` (95 % Clopper-Pearson intervals, ``scipy.stats.binomtest``) and returns the rows."""
    import json

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scipy.stats import binomtest

    rows = []
    for value, directory in sorted(points, key=lambda p: p[0]):
        path = Path(directory) / "metrics.json"
        if not path.is_file():
            raise FileNotFoundError(f"plot_sweep: {path}: no metrics.json (run recipes/evaluate.py there first)")
        metrics = json.loads(path.read_text())["metrics"]
        if experiment not in metrics:
            raise ValueError(f"plot_sweep: {path} has no {experiment!r} experiment (has {sorted(metrics)})")
        for method, st in metrics[experiment].items():
            if methods is not None and method not in methods:
                continue
            k = int(round(st["success_rate"] * st["runs"]))
            ci = binomtest(k, st["runs"]).proportion_ci(confidence_level=0.95, method="exact")
            rows.append({"value": value, "method": method, "successes": k, "runs": st["runs"],
                         "success_rate": k / st["runs"], "ci_low": round(ci.low, 4), "ci_high": round(ci.high, 4)})
    if not rows:
        raise ValueError(f"plot_sweep: none of methods={methods} in {[str(d) for _, d in points]}")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_csv(Path(f"{out}.csv"), rows)  # not with_suffix: a name like "sweep_p0.5" has a dot
    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    shown = list(dict.fromkeys(r["method"] for r in rows))
    values = [r["value"] for r in rows]
    shift = 0.01 * ((max(values) - min(values)) or 1.0)  # methods side by side at each value
    for i, m in enumerate(shown):
        rs = [r for r in rows if r["method"] == m]
        x = np.array([r["value"] for r in rs]) + (i - (len(shown) - 1) / 2) * shift
        y = np.array([r["success_rate"] for r in rs]) * 100
        err = np.array([[r["success_rate"] - r["ci_low"], r["ci_high"] - r["success_rate"]] for r in rs]).T * 100
        ax.errorbar(x, y, yerr=err, marker="o", capsize=3, label=LABELS.get(m, m))
    ax.set_xlabel(xlabel)
    ax.set_ylabel(f"{experiment} success [%] (95 % CI)")
    ax.set_ylim(-5, 105)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(f"{out}.png", dpi=120)
    plt.close(fig)
    return rows
