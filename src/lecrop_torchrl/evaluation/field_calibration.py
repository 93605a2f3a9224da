"""Calibrating the simulated field's difficulty on the methods that learn nothing (G1 CF++, G3 CROW).

Each candidate *level* is a set of scenario overrides (canopy, planting, ground cover, light, terrain) applied to
every task file. A level is driven with the baselines under the paper's protocols: the flowering field (collisions
per 74.6 m row), the harvested field (the same, reported without a paper figure) and the gap pooled over the two
stages (successes of 15). It is scored against the bands the paper's measurements give (:data:`TARGETS`) and on
the *kind* of failure: most of CF++'s collisions must be semantic (perception and occlusion, by the failure
classifier), and CF++'s gap failures must lie inside the gap. The learned agent takes no part.

Screens may use shorter rows (``row_length``) and fewer runs: field collisions are then scaled to a 74.6 m row.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from typing import Any

import numpy as np

from lecrop_torchrl.evaluation.experiments import Job, jobs_for
from lecrop_torchrl.evaluation.report import aggregate

PAPER_ROW = 74.6  # m, the paper's field rows


@dataclasses.dataclass(frozen=True)
class Band:
    lo: float
    hi: float

    def distance(self, value: float) -> float:
        """0 inside the band, else how far outside, in units of the band's width (at least 1)."""
        width = max(self.hi - self.lo, 1.0)
        return max(self.lo - value, value - self.hi, 0.0) / width


#: The bands the calibrated world must meet (the paper's mean ± 1 sd for the field; its gap counts widened by
#: the binomial spread of 15 runs), and the kind of failure.
TARGETS: dict[str, Band] = {
    "field_collisions_per_row/cfpp": Band(3.7, 6.9),  # paper 5.3 ± 1.6
    "field_collisions_per_row/crow": Band(5.1, 7.9),  # paper 6.5 ± 1.4
    "gap_successes_of_15/cfpp": Band(0.0, 2.0),  # paper 1 / 15
    "gap_successes_of_15/crow": Band(5.0, 11.0),  # paper 8 / 15
    "semantic_share/cfpp": Band(0.6, 1.0),  # the paper: 70 semantic failures across the baselines
    "gap_failures_inside_share/cfpp": Band(0.5, 1.0),  # CF++ fails in the gap (paper: ~8.1 m in), not before it
}


PROTOCOLS = ("field", "harvested", "gap")


def protocol_overrides(overrides: dict[str, Any], experiment_overrides: dict[str, dict[str, Any]] | None,
                       experiment: str) -> dict[str, Any]:
    """The scenario fields a level sets on ``experiment``'s task files: its own, then that protocol's
    (``experiment_overrides``, see :func:`level_jobs`); a misspelt protocol is named."""
    extra = experiment_overrides or {}
    unknown = sorted(set(extra) - set(PROTOCOLS))
    if unknown:
        raise ValueError(f"experiment_overrides: unknown protocol(s) {unknown}; use field, harvested or gap")
    return {**overrides, **extra.get(experiment, {})}


def level_jobs(overrides: dict[str, Any], *, root: str, methods: Iterable[str] = ("cfpp", "crow"),
               field_runs: int = 12, gap_runs: int = 15, row_length: float | None = None, seed: int = 0,
               perception: dict[str, str | None] | None = None, max_steps: int = 20000,
               backbone: str | None = None, method_options: dict[str, dict[str, Any]] | None = None,
               experiment_overrides: dict[str, dict[str, Any]] | None = None) -> list[Job]:
    """The runs of one level: the flowering and harvested fields (``row_length`` short rows for a screen, or the
    task files' own) and the pooled gap, for each method (``perception``: per-method override, e.g. analytic;
    ``method_options``: per-method options of its policy, e.g. ``{"crow": {"outer_rows": True}}``).

    ``experiment_overrides`` (``{"field" | "harvested" | "gap": {...}}``) replace scenario fields over the level's
    own for one protocol's task files only: a real farm's gap row and its full rows are different rows, and the
    calibrated values become the defaults of each task file apart (for example a thinned opposite row over the gap,
    which the field rows must not get)."""
    by = {e: protocol_overrides(overrides, experiment_overrides, e) for e in PROTOCOLS}
    short = {"row_length": float(row_length)} if row_length else {}
    jobs: list[Job] = []
    for method in methods:
        p = (perception or {}).get(method)
        kw = dict(root=root, seed=seed, methods=[method], perception=p, max_steps=max_steps, backbone=backbone,
                  method_options=method_options)
        if field_runs:
            for experiment in ("field", "harvested"):
                jobs += jobs_for(experiment, runs=field_runs, overrides={**by[experiment], **short}, **kw)
        if gap_runs:
            jobs += jobs_for("gap", runs=gap_runs, overrides=by["gap"], **kw)
    return jobs


def score_level(records: list[dict[str, Any]], *, gap: tuple[float, float] | None) -> dict[str, Any]:
    """The level's figures (per 74.6 m row and per 15 gap runs), each target band's distance, and in-band flags."""
    # the harvested rows are scored here below (the report's harvested table is the agent's alone)
    metrics = aggregate([r for r in records if r["experiment"] != "harvested"], gap=gap)
    figures: dict[str, Any] = {}
    for stage, experiment in (("flowering", "field"), ("harvested", "harvested")):
        for m in dict.fromkeys(r["method"] for r in records if r["experiment"] == experiment):
            runs = [r for r in records if r["experiment"] == experiment and r["method"] == m]
            per_m = np.array([r["collisions"] / max(r["row_length"], 1e-9) for r in runs])
            key = "field_collisions_per_row" if stage == "flowering" else "harvested_collisions_per_row"
            figures[f"{key}/{m}"] = float(per_m.mean() * PAPER_ROW)
            figures[f"{key}_sd/{m}"] = float(per_m.std(ddof=1) * PAPER_ROW) if len(per_m) > 1 else 0.0
            figures[f"{key}_runs/{m}"] = len(runs)
    for m, entry in metrics.get("gap", {}).items():
        n = entry["runs"]
        successes = int(round(entry["success_rate"] * n))
        figures[f"gap_successes/{m}"] = f"{successes} / {n}"
        figures[f"gap_successes_of_15/{m}"] = 15.0 * successes / n
        into = entry.get("failure_m_into_gap", [])
        if into and gap is not None:
            length = gap[1] - gap[0]
            figures[f"gap_failures_inside_share/{m}"] = float(np.mean([0.0 <= x <= length + 2.0 for x in into]))
            figures[f"gap_failure_m_into_gap_median/{m}"] = float(np.median(into))
    for m, entry in metrics.get("failures", {}).get("per_method", {}).items():
        total = entry["total"]
        figures[f"semantic_share/{m}"] = entry["semantic"] / total if total else None
        figures[f"failure_modes/{m}"] = entry["modes"]
    distances = {k: band.distance(figures[k]) for k, band in TARGETS.items() if figures.get(k) is not None}
    return {"figures": figures, "distance": distances, "total_distance": float(sum(distances.values())),
            "in_band": {k: d == 0.0 for k, d in distances.items()},
            "all_in_band": bool(distances) and all(d == 0.0 for d in distances.values())
                           and len(distances) == len(TARGETS)}


def pick_level(scores: dict[str, dict[str, Any]]) -> str:
    """The first level (in the order given: easiest first) meeting every band, else the one closest to them."""
    for name, score in scores.items():
        if score["all_in_band"]:
            return name
    return min(scores, key=lambda name: scores[name]["total_distance"])


def table_rows(scores: dict[str, dict[str, Any]], chosen: str) -> list[dict[str, Any]]:
    """One row per level and target: the band, the measured figure, in band or not."""
    rows = []
    for name, score in scores.items():
        for key, band in TARGETS.items():
            value = score["figures"].get(key)
            rows.append({"level": name, "chosen": name == chosen, "target": key, "band": f"[{band.lo:g}, {band.hi:g}]",
                         "measured": None if value is None else round(float(value), 2),
                         "in_band": score["in_band"].get(key)})
    return rows

