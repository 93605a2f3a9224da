"""The agent's observation vector from a heatmap and the previous filtered action (the paper's o_t).

Pure functions shared by the simulator's :class:`~lecrop_torchrl.envs.transforms.ObservationVector` and the
robot-side :class:`~lecrop_torchrl.deploy.Controller`, so both build the observation with one implementation.
"""

from __future__ import annotations

import numpy as np
import torch

from lecrop_torchrl.perception.analytic import HEATMAP_SHAPE

__all__ = ["HEATMAP_OBS_SCALE", "OBSERVATION_SIZE", "heatmap_observation"]

HEATMAP_OBS_SCALE = HEATMAP_SHAPE[1] * HEATMAP_SHAPE[2] / 100.0
"""The observation carries ``heatmap * 44.8``: a linear rescaling (nothing of the distribution is lost) that
puts a sharp peak near 3.6 and a uniform channel at 0.01, a range an MLP encoder takes well."""
OBSERVATION_SIZE = int(np.prod(HEATMAP_SHAPE)) + 2


def heatmap_observation(heatmap: torch.Tensor, prev_action: torch.Tensor) -> torch.Tensor:
    """``[flatten(heatmap) * HEATMAP_OBS_SCALE, prev_action]``: heatmap [..., 3, 56, 80], prev_action [..., 2]
    (the previous *filtered* action, normalised) -> observation [..., 13442] in the heatmap's dtype."""
    if tuple(heatmap.shape[-3:]) != HEATMAP_SHAPE:
        raise ValueError(f"heatmap must be [..., {', '.join(map(str, HEATMAP_SHAPE))}], got {tuple(heatmap.shape)}")
    if prev_action.shape[-1] != 2:
        raise ValueError(f"prev_action must be [..., 2], got {tuple(prev_action.shape)}")
    flat = heatmap.flatten(-3) * HEATMAP_OBS_SCALE
    return torch.cat([flat, prev_action.to(flat.dtype)], -1)
