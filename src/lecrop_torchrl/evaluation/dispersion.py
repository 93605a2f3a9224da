"""Heatmap dispersion of a world as the backbone sees it: the spatial entropy (nats) of each channel over frames
drawn from the world at poses shared by every world compared.

The paper trains the agent in a cylinder world that is out of distribution for the backbone, so that training sees
heatmaps at least as diffuse as the field's ("a lower bound"). :func:`world_dispersion` samples one world;
:func:`compare_to_training` says, per channel and field world, whether the training world is at least as dispersed
(one-sided Mann-Whitney U, H1: the training world's entropy is stochastically greater; scipy).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats

from lecrop_torchrl.geometry.keypoints import CHANNELS
from lecrop_torchrl.perception.analytic import spatial_entropy


@dataclass(frozen=True)
class PoseDraw:
    """Where frames are taken: ``fields`` redraws of the world (env seeds), ``per_field`` poses in each, along the
    row in [margin, length - margin] m, off the centre line by U(-offset, offset) m and U(-heading, heading) deg."""

    fields: int = 8
    per_field: int = 12
    margin: float = 2.0
    offset: float = 0.1
    heading_deg: float = 8.0
    seed: int = 0

    def poses(self, row_length: float) -> np.ndarray:
        """[fields, per_field, 3] of (along m, offset m, heading rad); the same fractions along every row."""
        rng = np.random.default_rng(self.seed)
        u = rng.uniform(0.0, 1.0, (self.fields, self.per_field))
        lo, hi = self.margin, max(self.margin, row_length - self.margin)
        along = lo + u * (hi - lo)
        off = rng.uniform(-self.offset, self.offset, u.shape)
        head = np.radians(rng.uniform(-self.heading_deg, self.heading_deg, u.shape))
        return np.stack([along, off, head], -1)


def world_dispersion(scenario: Any, *, perception: str = "backbone", backbone: str | None = None,
                     draw: PoseDraw = PoseDraw(), progress: Any = None) -> np.ndarray:
    """Entropy [frames, channels] of ``scenario`` (a path or :class:`~lecrop_torchrl.envs.Scenario`) at ``draw``'s
    poses. ``progress``: a callable called once per frame (a progress bar's ``update``)."""
    from lecrop_torchrl.envs import Scenario, load_scenario, make_env

    scn = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    poses = draw.poses(scn.row_length)
    env = make_env(scn, perception=perception, seed=draw.seed, max_steps=None, backbone=backbone)
    out = []
    try:
        for k, field in enumerate(poses):
            env.set_seed(draw.seed + 1000 * k)  # a new field (a randomised world redraws its plants)
            for along, off, head in field:
                td = env.reset(spawn_x=float(along), spawn_offset=float(off), spawn_heading=float(head))
                out.append(spatial_entropy(td["heatmap"].numpy().astype(np.float64)))
                if progress is not None:
                    progress()
    finally:
        env.close()
    return np.stack(out)


def summarise(entropy: np.ndarray) -> dict[str, dict[str, float]]:
    """Per channel: mean, p10, p50, p90 and the number of frames."""
    return {c: {"mean": round(float(e.mean()), 4), "p10": round(float(np.percentile(e, 10)), 4),
                "p50": round(float(np.median(e)), 4), "p90": round(float(np.percentile(e, 90)), 4), "frames": len(e)}
            for c, e in zip(CHANNELS, entropy.T, strict=True)}


def compare_to_training(training: np.ndarray, field: np.ndarray, *, alpha: float = 0.05) -> dict[str, dict[str, Any]]:
    """Per channel: the mean difference (training - field, nats), the one-sided Mann-Whitney U p-value for
    "the training world is more dispersed", the two-sided one for "they differ", and whether the training world
    is at least as dispersed (its mean not below the field's, or the two-sided test finds no difference)."""
    res = {}
    for j, c in enumerate(CHANNELS):
        a, b = training[:, j], field[:, j]
        greater = stats.mannwhitneyu(a, b, alternative="greater").pvalue
        two = stats.mannwhitneyu(a, b, alternative="two-sided").pvalue
        diff = float(a.mean() - b.mean())
        res[c] = {"mean_diff": round(diff, 4), "p_greater_one_sided": float(greater),
                  "p_two_sided": float(two), "at_least_as_dispersed": bool(diff >= 0 or two >= alpha)}
    return res
