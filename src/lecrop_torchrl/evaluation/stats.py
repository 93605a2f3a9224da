"""Statistics of navigation results: success counts from ``navigate.py`` summaries and Fisher's exact test.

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

    if alternative not in ALTERNATIVES:
        raise ValueError(f"alternative={alternative!r}: expected one of {ALTERNATIVES}")
    for name, s, n in (("a", successes_a, runs_a), ("b", successes_b, runs_b)):
        if not 0 <= s <= n or n == 0:
            raise ValueError(f"{name}: {s} successes of {n} runs is not a count")
    table = [[successes_a, runs_a - successes_a], [successes_b, runs_b - successes_b]]
    odds, p = _fisher(table, alternative=alternative)
    return {"table": table, "alternative": alternative,
            "sidedness": "two-sided" if alternative == "two-sided" else "one-sided",
            "hypothesis": {"greater": "A succeeds more often than B", "less": "A succeeds less often than B",
                           "two-sided": "A and B succeed at different rates"}[alternative],
            "odds_ratio": float(odds), "p_value": float(p)}


def compare_success(a: Iterable[str | os.PathLike], b: Iterable[str | os.PathLike], *,
                    alternative: str) -> dict[str, Any]:
    """Pooled successes of method A's summaries against method B's, and Fisher's exact test of the two."""
    sa, sb = successes(a), successes(b)
    test = fisher_exact(sa["successes"], sa["runs"], sb["successes"], sb["runs"], alternative=alternative)
    return {"a": sa, "b": sb, "test": test}
