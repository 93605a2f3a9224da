"""Analytic heatmaps: a fast surrogate of RowFollowNet computed from ground truth.

Each channel (VP, left row, right row) is a spatial distribution over the 56x80 heatmap grid (it sums to 1).
Where the evidence is good (the row's plants are present in the near field, nothing occludes the camera) the
channel is a sharp Gaussian at the projected keypoint. As evidence fades (a gap, missing plants, leaves in
front of the lens) the mass spreads out and moves toward the *outer* row seen through the gap, which is what
a keypoint network trained on full rows tends to latch onto; the peak also jitters with seeded noise.
The constants here are calibrated against the trained backbone in the backbone issue (docs/results/).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import yaml

HEATMAP_SHAPE = (3, 56, 80)  # channels, rows, cols
IMAGE_TO_HEATMAP = 4.0  # the camera image (224x320) is 4x the heatmap grid


@dataclasses.dataclass(frozen=True)
class SurrogateParams:
    """Shape of the surrogate's response to evidence (heatmap pixels)."""

    sigma_sharp: float = 1.4  # spread with full evidence
    sigma_gain: float = 3.0  # extra spread (x sigma_sharp) when evidence is gone
    sigma_outer: float = 4.0  # spread of the mode on the outer row
    jitter: float = 0.4  # row peak jitter with full evidence
    vp_jitter: float = 0.4  # vanishing-point peak jitter with full evidence
    jitter_gain: float = 4.0  # extra jitter when evidence is gone
    vp_jitter_gain: float = 6.0
    occlusion_weight: float = 0.8  # how much an occluded view removes evidence
    floor: float = 0.02  # uniform mass that every channel keeps
    pixel_noise: float = 0.08  # multiplicative uniform pixel noise, +-8 %
    evidence_scale: float = 1.0  # domain factor: how well the backbone reads this stage at all
    vp_diffuse: float = 3.0  # spread of the VP's diffuse mode, x sigma_outer
    diffuse_weight: float = 1.0  # share of the missing evidence that goes to the diffuse mode (0: none)


CALIBRATED = Path(__file__).with_name("surrogate_calibrated.yaml")


def surrogate_params(stage: str) -> SurrogateParams:
    """The surrogate's parameters for a stage: calibrated against the backbone when
    ``surrogate_calibrated.yaml`` exists (``recipes/calibrate_surrogate.py``), else the defaults."""
    if CALIBRATED.is_file():
        table = yaml.safe_load(CALIBRATED.read_text()) or {}
        if stage in table.get("stages", {}):
            return SurrogateParams(**table["stages"][stage])
    return SurrogateParams()


_ROW_C = (np.arange(HEATMAP_SHAPE[1]) + 0.5).astype(np.float32)  # pixel-centre coordinates
_COL_C = (np.arange(HEATMAP_SHAPE[2]) + 0.5).astype(np.float32)


def _profiles(coord: np.ndarray, centers: np.ndarray, sigmas: np.ndarray) -> np.ndarray:
    """Normalised 1-D Gaussian profiles [K, len(coord)]."""
    g = np.exp(-((coord[None, :] - centers[:, None]) ** 2) / (2.0 * sigmas[:, None] ** 2)).astype(np.float32)
    return g / np.maximum(g.sum(axis=1, keepdims=True), 1e-12)


def render_heatmap(keypoints: np.ndarray, outer_keypoints: np.ndarray, visibility: np.ndarray, occlusion: float,
                   rng: np.random.Generator, params: SurrogateParams = SurrogateParams()) -> np.ndarray:
    """Heatmap [3,56,80] (float32, each channel sums to 1).

    Args:
        keypoints: [3,2] image pixels (u, v) of the VP, left and right row intercepts.
        outer_keypoints: [2,2] image pixels of the intercepts of the rows beyond the left and right rows.
        visibility: [3] evidence in [0, 1] for each channel (near-field plant presence).
        occlusion: [0, 1] how much of the near view is covered by leaves.
        rng: the generator that draws the noise (seeded per step by the env).

    Each channel mixes a sharp Gaussian at the jittered keypoint (weight = evidence) with a diffuse one
    (around the VP for the VP channel, on the outer row for the row channels), keeps a uniform floor, and
    gets multiplicative pixel noise. Gaussians are separable, so each is an outer product of normalised
    1-D profiles and is normalised by construction (this runs every env step).
    """
    p = params
    kp = np.asarray(keypoints, float) / IMAGE_TO_HEATMAP
    outer = np.asarray(outer_keypoints, float) / IMAGE_TO_HEATMAP
    evidence = np.clip(p.evidence_scale * np.asarray(visibility, float) * (1.0 - p.occlusion_weight * occlusion),
                       0.0, 1.0)
    lack = 1.0 - evidence
    limits = np.array([HEATMAP_SHAPE[2], HEATMAP_SHAPE[1]], float)
    gains = np.array([p.vp_jitter_gain, p.jitter_gain, p.jitter_gain])
    noise = rng.normal(0.0, 1.0, (5, 2))
    base = np.array([p.vp_jitter, p.jitter, p.jitter])
    sharp = np.clip(kp + noise[:3] * (base * (1.0 + gains * lack))[:, None], 0.0, limits)
    alt = np.concatenate([sharp[:1], np.clip(outer + 1.5 * noise[3:], 0.0, limits)])
    centers = np.concatenate([sharp, alt])
    sigmas = np.concatenate([p.sigma_sharp * (1.0 + p.sigma_gain * lack),
                             [p.vp_diffuse * p.sigma_outer, p.sigma_outer, p.sigma_outer]])
    weights = (1.0 - p.floor) * np.concatenate([evidence + (1.0 - p.diffuse_weight) * lack, p.diffuse_weight * lack])
    gu = _profiles(_COL_C, centers[:, 0], sigmas) * weights[:, None].astype(np.float32)
    gv = _profiles(_ROW_C, centers[:, 1], sigmas)
    # sum over the two modes of each channel of outer(gv, gu): one batched matmul
    both = np.stack([gv[:3], gv[3:]], axis=1)  # [3, 2, 56]
    mix = np.matmul(both.transpose(0, 2, 1), np.stack([gu[:3], gu[3:]], axis=1))  # [3, 56, 80]
    mix += np.float32(p.floor / mix[0].size)
    mix *= rng.random(mix.shape, dtype=np.float32) * np.float32(2 * p.pixel_noise) + np.float32(1 - p.pixel_noise)
    mix /= mix.sum(axis=(1, 2), keepdims=True)
    return mix


def spatial_entropy(heatmap: np.ndarray) -> np.ndarray:
    """Entropy (nats) of each channel's spatial distribution; works on [..., C, H, W] numpy or torch."""
    p = heatmap / heatmap.sum(axis=(-2, -1), keepdims=True)
    logp = np.log(np.clip(p, 1e-12, None)) if isinstance(p, np.ndarray) else p.clamp_min(1e-12).log()
    return -(p * logp).sum(axis=(-2, -1)) if isinstance(p, np.ndarray) else -(p * logp).sum(dim=(-2, -1))


def heatmap_argmax(heatmap: np.ndarray) -> np.ndarray:
    """Image-pixel (u, v) of each channel's mode, [..., C, 2] (the CropFollow++ keypoints)."""
    h = np.asarray(heatmap)
    flat = h.reshape(*h.shape[:-2], -1).argmax(-1)
    rows, cols = np.divmod(flat, h.shape[-1])
    return np.stack([(cols + 0.5) * IMAGE_TO_HEATMAP, (rows + 0.5) * IMAGE_TO_HEATMAP], axis=-1)
