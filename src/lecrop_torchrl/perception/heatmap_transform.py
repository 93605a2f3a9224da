"""Base of the transforms that write ``heatmap`` [3,56,80] (analytic surrogate, RowFollowNet)."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded
from torchrl.envs import Transform

from lecrop_torchrl.perception.analytic import HEATMAP_SHAPE


class HeatmapTransform(Transform):
    """Subclasses implement ``_call``; reset frames get the same heatmap and the spec gains ``heatmap``."""

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return self._call(tensordict_reset)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        observation_spec["heatmap"] = Unbounded(HEATMAP_SHAPE, dtype=torch.float32, device=observation_spec.device)
        return observation_spec
