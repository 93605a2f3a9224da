"""How well a termination head tells the transitions that ended in a collision from the others.

The goal is stated as an operating point, "recall >= 0.8 at <= 5 % false positives": the head's threshold is free,
so besides the fixed ``p > 0.5`` the scores give the ROC's area and the recall at the threshold that keeps the false
positives within ``fp_budget``. On a head whose probabilities are shifted (pos_weight in the BCE, few positives)
the two can differ a lot.
"""

from __future__ import annotations

import math

import torch
from scipy.stats import mannwhitneyu

__all__ = ["termination_scores"]


def termination_scores(p: torch.Tensor, ended: torch.Tensor, fp_budget: float = 0.05) -> dict[str, float]:
    """Scores of probabilities ``p`` [N] against the ``ended`` flags [N] (bool or 0/1).

    ``recall`` / ``false_pos_rate`` at p > 0.5; ``auc``: the probability that a random ended transition scores
    above a random other one (ties count half; the Mann-Whitney U over n_pos * n_neg); ``recall_at_fp_budget``
    with ``threshold_at_fp_budget``: the smallest threshold t among the negatives' scores with
    P(p_neg > t) <= ``fp_budget``, and the share of positives above it; medians of p per class. NaN where a class
    is empty.
    """
    p = torch.as_tensor(p, dtype=torch.float64).reshape(-1)
    pos = torch.as_tensor(ended).reshape(-1).bool()
    if p.shape != pos.shape:
        raise ValueError(f"termination_scores: {p.numel()} probabilities for {pos.numel()} flags")
    nan = float("nan")
    n_pos, n_neg = int(pos.sum()), int((~pos).sum())
    out = {"recall": float(((p > 0.5) & pos).sum() / n_pos) if n_pos else nan,
           "false_pos_rate": float(((p > 0.5) & ~pos).sum() / n_neg) if n_neg else nan,
           "auc": nan, "recall_at_fp_budget": nan, "threshold_at_fp_budget": nan, "fp_budget": float(fp_budget),
           "p_pos_median": float(p[pos].median()) if n_pos else nan,
           "p_neg_median": float(p[~pos].median()) if n_neg else nan}
    if not (n_pos and n_neg):
        return out
    u = mannwhitneyu(p[pos].numpy(), p[~pos].numpy(), alternative="two-sided").statistic  # ties count half
    out["auc"] = float(u) / (n_pos * n_neg)
    neg = torch.sort(p[~pos], descending=True).values
    k = int(math.floor(fp_budget * n_neg))  # at most k negatives may lie strictly above the threshold
    t = float(neg[k]) if k < n_neg else float(neg[-1])
    out["threshold_at_fp_budget"] = t
    out["recall_at_fp_budget"] = float((p[pos] > t).sum() / n_pos)
    return out
