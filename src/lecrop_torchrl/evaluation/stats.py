"""Statistics of navigation results: success counts from ``navigate.py`` summaries, Fisher's exact test of two
success counts, and the Mann-Whitney U test of two samples of per-run counts (collisions).

Every test states its sidedness: ``alternative="greater"`` (one-sided: method A succeeds more often than B, the
direction a pre-registered hypothesis names), ``"less"`` (one-sided, the other way) or ``"two-sided"``.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from lecrop_torchrl.io import sha256_file

ALTERNATIVES = ("greater", "less", "two-sided")


def _sided(alternative: str, hypotheses: dict[str, str]) -> dict[str, str]:
    """A test's ``alternative``, its sidedness and the hypothesis it names (from ``hypotheses``); a misspelt
    alternative is refused."""
    if alternative not in ALTERNATIVES:
        raise ValueError(f"alternative={alternative!r}: expected one of {ALTERNATIVES}")
    return {"alternative": alternative, "sidedness": "two-sided" if alternative == "two-sided" else "one-sided",
            "hypothesis": hypotheses[alternative]}


def successes(summaries: Iterable[str | os.PathLike]) -> dict[str, Any]:
    """Runs without a collision, pooled over ``navigate.py`` ``summary.json`` files (all of one method)."""
    files, methods, wins, runs = [], set(), 0, 0
    for path in summaries:
        path = Path(path)
        try:
            summary = json.loads(path.read_text())
        except (OSError, ValueError) as err:
            raise ValueError(f"{path}: not a readable navigate.py summary ({err})") from err
        if "runs" not in summary or "method" not in summary:
            raise ValueError(f"{path}: not a navigate.py summary (no 'runs' or 'method')")
        methods.add(summary["method"])
        n_ok = sum(int(r["collisions"]) == 0 for r in summary["runs"])
        wins, runs = wins + n_ok, runs + len(summary["runs"])
        files.append({"file": str(path), "sha256": sha256_file(path), "method": summary["method"],
                      "scenario": summary.get("scenario"), "seed": summary.get("seed"), "successes": n_ok,
                      "runs": len(summary["runs"])})
    if len(methods) != 1:
        raise ValueError(f"expected the summaries of one method, got {sorted(methods) or 'none'}")
    return {"method": methods.pop(), "successes": wins, "runs": runs, "inputs": files}


def fisher_exact(successes_a: int, runs_a: int, successes_b: int, runs_b: int, *,
                 alternative: str) -> dict[str, Any]:
    """Fisher's exact test of the 2x2 table ``[[s_a, n_a - s_a], [s_b, n_b - s_b]]`` (scipy)."""
    from scipy.stats import fisher_exact as _fisher

    sided = _sided(alternative, {"greater": "A succeeds more often than B", "less": "A succeeds less often than B",
                                 "two-sided": "A and B succeed at different rates"})
    for name, s, n in (("a", successes_a, runs_a), ("b", successes_b, runs_b)):
        if not 0 <= s <= n or n == 0:
            raise ValueError(f"{name}: {s} successes of {n} runs is not a count")
    table = [[successes_a, runs_a - successes_a], [successes_b, runs_b - successes_b]]
    odds, p = _fisher(table, alternative=alternative)
    return {"table": table, **sided, "odds_ratio": float(odds), "p_value": float(p)}


def mann_whitney(a: Iterable[float], b: Iterable[float], *, alternative: str) -> dict[str, Any]:
    """Mann-Whitney U test of samples ``a`` and ``b`` (scipy; exact where it can be, ties by the normal
    approximation with its tie correction). ``"greater"``: A's values tend to be larger than B's. Where every value
    is the same there is no evidence of a difference: U = n_a n_b / 2, p = 1."""
    from scipy.stats import mannwhitneyu

    sided = _sided(alternative, {"greater": "A's values tend to be larger than B's",
                                 "less": "A's values tend to be smaller than B's",
                                 "two-sided": "A's and B's values differ in location"})
    a, b = [float(x) for x in a], [float(x) for x in b]
    if not a or not b:
        raise ValueError(f"Mann-Whitney needs two non-empty samples; got {len(a)} and {len(b)} values")
    if len(set(a) | set(b)) > 1:
        res = mannwhitneyu(a, b, alternative=alternative)
        u, p = float(res.statistic), float(res.pvalue)
    else:
        u, p = len(a) * len(b) / 2, 1.0
    return {"n": [len(a), len(b)], **sided, "U": u, "p_value": p}


def compare_success(a: Iterable[str | os.PathLike], b: Iterable[str | os.PathLike], *,
                    alternative: str) -> dict[str, Any]:
    """Pooled successes of method A's summaries against method B's, and Fisher's exact test of the two."""
    sa, sb = successes(a), successes(b)
    test = fisher_exact(sa["successes"], sa["runs"], sb["successes"], sb["runs"], alternative=alternative)
    return {"a": sa, "b": sb, "test": test}


MEASURES = ("success", "collisions")


def compare_in_report(metrics: str | os.PathLike, *, experiment: str, a: str, b: str, measure: str,
                      alternative: str) -> dict[str, Any]:
    """Method ``a`` against method ``b`` in one experiment of an ``evaluate.py`` report (its ``metrics.json``):
    ``measure="success"`` (runs without a collision, Fisher's exact test) or ``"collisions"`` (collisions per
    run, Mann-Whitney U). The per-run values come from the report's runs; the file is named with its sha256."""
    path = Path(metrics)
    try:
        runs = json.loads(path.read_text())["runs"]
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ValueError(f"{path}: not an evaluate.py metrics.json with its runs ({err})") from err
    if measure not in MEASURES:
        raise ValueError(f"measure={measure!r}: expected one of {MEASURES}")
    values = {}
    for method in (a, b):
        values[method] = [int(r["collisions"]) for r in runs
                          if r.get("experiment") == experiment and r.get("method") == method]
        if not values[method]:
            have = sorted({r.get("method") for r in runs if r.get("experiment") == experiment})
            raise ValueError(f"{path}: no {experiment} runs of {method!r}; the report has {have or 'none'}")
    va, vb = values[a], values[b]
    if measure == "success":
        test = fisher_exact(sum(c == 0 for c in va), len(va), sum(c == 0 for c in vb), len(vb), alternative=alternative)
        test["test"] = "Fisher exact"
    else:
        test = mann_whitney(va, vb, alternative=alternative)
        test["test"] = "Mann-Whitney U"
    return {"experiment": experiment, "measure": measure, "a": {"method": a, "per_run_collisions": va},
            "b": {"method": b, "per_run_collisions": vb}, "test": test,
            "input": {"file": str(path), "sha256": sha256_file(path)}}
