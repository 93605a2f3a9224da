"""Perception transforms: ground truth or pixels -> ``heatmap`` -> the agent's ``observation`` vector."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded
from torchrl.envs import Transform

from lecrop_torchrl.paths import BACKBONE_DIR
from lecrop_torchrl.perception.analytic import (
    HEATMAP_SHAPE,
    SurrogateParams,
    render_heatmap,
    surrogate_params,
)
from lecrop_torchrl.perception.heatmap_transform import HeatmapTransform
from lecrop_torchrl.perception.observation import HEATMAP_OBS_SCALE, OBSERVATION_SIZE, heatmap_observation

__all__ = ["HEATMAP_OBS_SCALE", "OBSERVATION_SIZE", "AnalyticHeatmap", "ObservationVector", "backbone_transform"]

_ANALYTIC_IN = [("info", "keypoints"), ("info", "outer_keypoints"), ("info", "visibility"), ("info", "occlusion"),
                ("info", "noise_seed")]


class AnalyticHeatmap(HeatmapTransform):
    """Writes ``heatmap`` [3,56,80] from the ground-truth keypoints and visibility (see
    :func:`~lecrop_torchrl.perception.analytic.render_heatmap`). Stateless: the noise of each step is drawn
    from the env's per-step ``("info", "noise_seed")``, so rollouts are reproducible from the env seed and
    the transform works unchanged inside batched envs."""

    def __init__(self, params: SurrogateParams | None = None, stage: str = "flowering"):
        super().__init__(in_keys=list(_ANALYTIC_IN), out_keys=["heatmap"])
        self.params = params or surrogate_params(stage)

    def _call(self, tensordict: TensorDictBase) -> TensorDictBase:
        kp, outer, vis, occ, seed = (tensordict.get(k).cpu().numpy() for k in _ANALYTIC_IN)
        batch = kp.shape[:-2]
        flat = int(np.prod(batch)) if batch else 1
        kp, outer = kp.reshape(flat, 3, 2), outer.reshape(flat, 2, 2)
        vis, occ, seed = vis.reshape(flat, 3), occ.reshape(flat), seed.reshape(flat)
        maps = np.stack([render_heatmap(kp[i], outer[i], vis[i], float(occ[i]), np.random.default_rng(int(seed[i])),
                                        self.params) for i in range(flat)])
        tensordict.set("heatmap", torch.from_numpy(maps.reshape(*batch, *HEATMAP_SHAPE)).to(tensordict.device))
        return tensordict


class ObservationVector(Transform):
    """``observation`` = [flatten(heatmap) * HEATMAP_OBS_SCALE, prev_action] (13442 floats, the paper's o_t;
    :func:`~lecrop_torchrl.perception.observation.heatmap_observation`, shared with the robot-side controller).

    Written as one transform because ``FlattenObservation`` + ``CatTensors`` would either keep a second,
    flattened copy of the heatmap in every frame or delete ``prev_action``, which the policies read."""

    def __init__(self):
        super().__init__(in_keys=["heatmap", "prev_action"], out_keys=["observation"])

    def _call(self, tensordict: TensorDictBase) -> TensorDictBase:
        tensordict.set("observation", heatmap_observation(tensordict.get("heatmap"), tensordict.get("prev_action")))
        return tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return self._call(tensordict_reset)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        observation_spec["observation"] = Unbounded((OBSERVATION_SIZE,), dtype=torch.float32,
                                                    device=observation_spec.device)
        return observation_spec


def backbone_transform(path: str | Path | None = None, device="cpu", bf16: bool = False) -> Transform:
    """The frozen RowFollowNet ``pixels -> heatmap`` transform from the shipped weights (or ``path``).

    Raises :class:`~lecrop_torchrl.perception.backbone.CheckpointError` naming the path when the weights are
    missing or corrupt."""
    from lecrop_torchrl.perception.backbone import BackboneHeatmap

    return BackboneHeatmap.from_checkpoint(BACKBONE_DIR if path is None else path, device=device, bf16=bf16)
