"""Heatmap quality per stage and condition: keypoint error of each channel's argmax, pose error after the
keypoint geometry, and spatial entropy (the paper's dispersion = keypoint uncertainty)."""

from __future__ import annotations

import numpy as np

from lecrop_torchrl.geometry.keypoints import CHANNELS, pose_from_keypoints
from lecrop_torchrl.perception.analytic import (
    HEATMAP_SHAPE,
    IMAGE_TO_HEATMAP,
    heatmap_argmax,
    spatial_entropy,
)
from lecrop_torchrl.perception.dataset import CONDITIONS, condition_of


def keypoint_errors(heatmaps: np.ndarray, keypoints: np.ndarray) -> np.ndarray:
    """[N,3] distance (heatmap pixels) between each channel's argmax and the true keypoint clipped to the
    grid (a keypoint outside the frame, e.g. a row intercept beyond the image edge, is scored against the
    nearest point the heatmap can show)."""
    limits = np.array([HEATMAP_SHAPE[2], HEATMAP_SHAPE[1]], float) - 0.5
    true = np.clip(np.asarray(keypoints) / IMAGE_TO_HEATMAP, 0.5, limits)
    pred = heatmap_argmax(heatmaps) / IMAGE_TO_HEATMAP
    return np.linalg.norm(pred - true, axis=-1)


def pose_errors(heatmaps: np.ndarray, heading: np.ndarray, offset: np.ndarray, row_spacing: float = 0.75):
    """Absolute heading (deg) and offset (m) errors of the pose recovered from the argmax keypoints."""
    kps = heatmap_argmax(heatmaps)
    est = np.array([pose_from_keypoints(k, row_spacing) for k in kps])
    return np.degrees(np.abs(est[:, 0] - heading)), np.abs(est[:, 1] - offset)


def _stats(x: np.ndarray) -> dict:
    x = x[np.isfinite(x)]
    if not len(x):
        return {"median": float("nan"), "p90": float("nan"), "n": 0}
    return {"median": round(float(np.median(x)), 4), "p90": round(float(np.percentile(x, 90)), 4), "n": int(len(x))}


def heatmap_metrics(heatmaps: np.ndarray, data: dict) -> dict:
    """Metrics by stage and condition (full, gap, occlusion) for heatmaps [N,3,56,80] of ``data`` (a split
    from :func:`~lecrop_torchrl.perception.dataset.load_split`)."""
    err = keypoint_errors(heatmaps, data["keypoints"])
    h_err, o_err = pose_errors(heatmaps, data["heading"], data["offset"])
    ent = spatial_entropy(np.asarray(heatmaps, np.float64))
    cond = condition_of(data["visibility"], data["occlusion"])
    out = {}
    for stage in sorted(set(data["stage"].tolist())):
        for ci, cname in enumerate(CONDITIONS):
            m = (data["stage"] == stage) & (cond == ci)
            if not m.any():
                continue
            entry = {"frames": int(m.sum())}
            for c, ch in enumerate(CHANNELS):
                entry[f"kp_err_px_{ch}"] = _stats(err[m, c])
                entry[f"entropy_{ch}"] = _stats(ent[m, c])
            entry["kp_err_px_all"] = _stats(err[m].reshape(-1))
            entry["heading_err_deg"] = _stats(h_err[m])
            entry["offset_err_m"] = _stats(o_err[m])
            out[f"{stage}/{cname}"] = entry
    return out


def format_metrics(metrics: dict) -> str:
    """The per stage / condition table of :func:`heatmap_metrics` (keypoint error in heatmap pixels)."""
    lines = [f"{'stage/condition':<22} {'frames':>6} {'kp err med/p90 [hm px]':>24} {'heading err med':>16} "
             f"{'offset err med':>15} {'entropy VP/L/R':>18}"]
    for key, m in metrics.items():
        ent = "/".join(f"{m[f'entropy_{c}']['median']:.2f}" for c in ("vanishing_point", "left_row", "right_row"))
        lines.append(f"{key:<22} {m['frames']:>6} {m['kp_err_px_all']['median']:>11.2f} / {m['kp_err_px_all']['p90']:<10.2f} "
                     f"{m['heading_err_deg']['median']:>13.2f} deg {100 * m['offset_err_m']['median']:>11.1f} cm {ent:>18}")
    return "\n".join(lines)
