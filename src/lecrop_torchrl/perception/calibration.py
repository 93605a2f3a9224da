"""Calibrating the analytic surrogate against the trained backbone on the same rendered states.

For every held-out frame we have the backbone's heatmap and the ground truth the surrogate needs
(keypoints, visibility, occlusion). Per stage we search the surrogate's parameters (coordinate descent on
a small grid, then a bounded continuous refinement with scipy's Powell method) so that, in each
condition (full row, gap, occlusion) and channel, its median spatial entropy and median keypoint error
match the backbone's; the goal is every ratio within 25 %. The surrogate's noise is drawn with one fixed
seed for every candidate (common random numbers), so the objective is deterministic.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.optimize import minimize

from lecrop_torchrl.geometry.keypoints import CHANNELS
from lecrop_torchrl.perception.analytic import SurrogateParams, render_heatmap, spatial_entropy
from lecrop_torchrl.perception.dataset import CONDITIONS, condition_of
from lecrop_torchrl.perception.metrics import keypoint_errors

SEARCH = {
    "diffuse_weight": [0.0, 0.1, 0.25, 0.5, 1.0],
    "evidence_scale": [0.3, 0.5, 0.7, 0.85, 1.0],
    "sigma_sharp": [0.6, 0.8, 1.1, 1.3, 1.5, 1.7, 2.0, 2.4, 3.2],
    "sigma_gain": [0.1, 0.2, 0.35, 0.5, 1.0, 2.0, 3.0],
    "sigma_outer": [2.0, 3.0, 4.0, 6.0, 9.0],
    "jitter": [0.1, 0.3, 0.45, 0.6, 0.8, 1.0, 1.6, 2.5],
    "vp_jitter": [0.05, 0.1, 0.2, 0.3, 0.45, 0.6, 0.8, 1.0, 1.6],
    "jitter_gain": [0.0, 0.5, 1.0, 2.0, 4.0, 8.0],
    "vp_jitter_gain": [0.0, 0.5, 1.0, 2.0, 4.0, 6.0, 10.0],
    "occlusion_weight": [0.0, 0.2, 0.4, 0.6, 0.8],
    "floor": [0.001, 0.005, 0.02, 0.05, 0.1, 0.2, 0.35],
    "vp_diffuse": [1.0, 1.5, 2.0, 3.0],
}


def outer_keypoints(keypoints: np.ndarray) -> np.ndarray:
    """Bottom intercepts of the rows beyond the left/right rows [N,2,2], extrapolated one row spacing
    (the intercept is affine in the row's lateral position along the image bottom line)."""
    kp = np.asarray(keypoints, float)
    left, right = kp[:, 1], kp[:, 2]
    return np.stack([left + (left - right), right + (right - left)], 1)


def surrogate_heatmaps(data: dict, params: SurrogateParams, seed: int = 0) -> np.ndarray:
    """Surrogate heatmaps [N,3,56,80] for the frames of ``data``."""
    outer = outer_keypoints(data["keypoints"])
    rng = np.random.default_rng(seed)
    return np.stack([render_heatmap(data["keypoints"][i], outer[i], data["visibility"][i],
                                    float(data["occlusion"][i]), rng, params) for i in range(len(outer))])


def condition_stats(heatmaps: np.ndarray, data: dict) -> dict:
    """Median entropy and keypoint error per condition and channel: {cond: {"entropy": [3], "kp_err": [3]}}."""
    ent = spatial_entropy(np.asarray(heatmaps, np.float64))
    err = keypoint_errors(heatmaps, data["keypoints"])
    cond = condition_of(data["visibility"], data["occlusion"])
    out = {}
    for ci, name in enumerate(CONDITIONS):
        m = cond == ci
        if m.sum() >= 5:
            out[name] = {"entropy": np.median(ent[m], 0), "kp_err": np.median(err[m], 0), "frames": int(m.sum())}
    return out


def _log_ratios(sur: dict, ref: dict) -> np.ndarray:
    """log(surrogate / backbone) of every condition's median entropy and keypoint error (errors floored at
    0.5 px, below which the argmax grid cannot resolve them)."""
    out = []
    for cond, r in ref.items():
        s = sur[cond]
        out.append(np.log(s["entropy"] / r["entropy"]))
        out.append(np.log(np.maximum(s["kp_err"], 0.5) / np.maximum(r["kp_err"], 0.5)))
    return np.concatenate(out)


def mismatch(sur: dict, ref: dict) -> float:
    """Search objective: mean squared log ratio plus the worst one (smooth enough for coordinate search,
    while still pulling the worst condition in: the goal is on the worst ratio)."""
    lr = np.abs(_log_ratios(sur, ref))
    return float(np.mean(lr**2) + lr.max())


def calibrate(backbone_heatmaps: np.ndarray, data: dict, rounds: int = 3, start: SurrogateParams | None = None,
              refine_evals: int = 0, progress=None) -> tuple[SurrogateParams, float]:
    """Coordinate search of :data:`SEARCH` minimising :func:`mismatch` for one stage's frames, then (when
    ``refine_evals`` > 0) :func:`refine` from its optimum."""
    ref = condition_stats(backbone_heatmaps, data)
    # start from a single gently widening Gaussian (no diffuse mode): closest in shape to the backbone
    best = start or SurrogateParams(diffuse_weight=0.0, sigma_gain=0.35, jitter_gain=1.0, vp_jitter_gain=1.0)
    best_score = mismatch(condition_stats(surrogate_heatmaps(data, best), data), ref)
    for _ in range(rounds):
        improved = False
        for name, values in SEARCH.items():
            for v in values:
                cand = dataclasses.replace(best, **{name: v})
                score = mismatch(condition_stats(surrogate_heatmaps(data, cand), data), ref)
                if progress is not None:
                    progress()
                if score < best_score - 1e-4:
                    best, best_score, improved = cand, score, True
        if not improved:
            break
    if refine_evals:
        best, best_score = refine(ref, data, best, best_score, refine_evals, progress)
    return best, best_score


def refine(ref: dict, data: dict, start: SurrogateParams, start_score: float, max_evals: int,
           progress=None) -> tuple[SurrogateParams, float]:
    """Bounded Powell search over every :data:`SEARCH` parameter, within the grid's range, from ``start``.

    The grid search alone stalls where two parameters must move together (e.g. a stage-wide evidence
    scale against the gap's extra jitter); a derivative-free line search per direction gets past that.
    """
    names = list(SEARCH)
    bounds = [(min(SEARCH[n]), max(SEARCH[n])) for n in names]
    seen: dict = {}

    def objective(x: np.ndarray) -> float:
        cand = dataclasses.replace(start, **{n: float(v) for n, v in zip(names, x, strict=True)})
        score = mismatch(condition_stats(surrogate_heatmaps(data, cand), data), ref)
        if progress is not None:
            progress()
        if score < seen.get("score", start_score):
            seen.update(score=score, params=cand)
        return score

    x0 = np.array([getattr(start, n) for n in names], float)
    minimize(objective, x0, method="Powell", bounds=bounds, options={"maxfev": max_evals, "xtol": 1e-2, "ftol": 1e-4})
    # rounded to 3 decimals for the committed yaml; re-scored so the reported score is the shipped one's
    found = seen.get("params", start)
    best = dataclasses.replace(found, **{n: round(float(getattr(found, n)), 3) for n in names})
    score = mismatch(condition_stats(surrogate_heatmaps(data, best), data), ref)
    return (best, score) if score <= start_score else (start, start_score)


def comparison_rows(backbone: dict, surrogate: dict, stage: str) -> list[dict]:
    """Rows of the committed comparison table (one per condition and channel)."""
    rows = []
    for cond, b in backbone.items():
        s = surrogate[cond]
        for c, ch in enumerate(CHANNELS):
            rows.append({
                "stage": stage, "condition": cond, "channel": ch, "frames": b["frames"],
                "entropy_backbone": round(float(b["entropy"][c]), 3), "entropy_surrogate": round(float(s["entropy"][c]), 3),
                "kp_err_backbone": round(float(b["kp_err"][c]), 3), "kp_err_surrogate": round(float(s["kp_err"][c]), 3),
                "entropy_ratio": round(float(s["entropy"][c] / b["entropy"][c]), 3),
                "kp_err_ratio": round(float(max(s["kp_err"][c], 0.5) / max(b["kp_err"][c], 0.5)), 3),
            })
    return rows
