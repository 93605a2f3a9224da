"""CropFollow++ (G1) and its Gaussian-sampling variant (G2): heatmap keypoints -> geometry -> control.

Perception is the shared heatmap (``heatmap`` [3,56,80]: VP, left row, right row). As CropFollow++ does,
each channel is reduced to its argmax (:func:`~lecrop_torchrl.perception.analytic.heatmap_argmax`), and the
keypoint-geometry module (:func:`~lecrop_torchrl.perception.keypoints.pose_from_keypoints`, flat ground and
the nominal camera mount) turns the three keypoints into the robot's heading and lateral offset. The
controller tracks the row centre (offset 0, heading 0) on the filtered unicycle model
(:mod:`~lecrop_torchrl.baselines.unicycle`): a Gauss-Newton MPC at fixed ``v`` (G1) or MPPI (G2).

Only the heatmap and ``prev_action`` are read; never ground truth.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch
from tensordict.nn import TensorDictModule
from torch import nn

from lecrop_torchrl.baselines.common import load_config, warn_if_no_backbone
from lecrop_torchrl.baselines.unicycle import MPPITracker, TrackingMPC
from lecrop_torchrl.geometry.camera import CameraModel
from lecrop_torchrl.geometry.keypoints import pose_from_keypoints
from lecrop_torchrl.perception.analytic import heatmap_argmax
from lecrop_torchrl.robot import ROBOT

OUT_KEYS = ["action", ("baseline", "offset"), ("baseline", "heading"), ("baseline", "valid")]


class KeypointReference:
    """Heatmap -> (heading, offset, valid) by argmax keypoints and the keypoint geometry.

    ``valid`` is False when neither row intercept back-projects to the ground (offset NaN) or the result
    is outside ``max_offset`` / ``max_heading_deg``; the caller then keeps its previous reference.
    ``smoothing`` in [0, 1) low-passes the estimates (0: none).
    """

    def __init__(self, row_spacing: float = 0.75, use: str = "both", smoothing: float = 0.0,
                 max_offset: float = 0.6, max_heading_deg: float = 45.0, camera: CameraModel = ROBOT.camera):
        self.row_spacing, self.use, self.smoothing = float(row_spacing), use, float(smoothing)
        self.max_offset, self.max_heading = float(max_offset), math.radians(max_heading_deg)
        self.camera = camera
        self.reset()

    def reset(self):
        self.heading, self.offset = 0.0, 0.0  # the protocol starts/resets on the lane centre

    def keypoints(self, heatmap: np.ndarray) -> np.ndarray:
        return heatmap_argmax(heatmap)

    def measure(self, heatmap: np.ndarray) -> tuple[float, float, bool]:
        """Raw (heading, offset, valid) of one heatmap [3,56,80]."""
        heading, offset = pose_from_keypoints(self.keypoints(heatmap), self.row_spacing, self.camera, use=self.use)
        ok = math.isfinite(offset) and abs(offset) <= self.max_offset and abs(heading) <= self.max_heading
        return heading, offset, ok

    def __call__(self, heatmap: np.ndarray) -> tuple[float, float, bool]:
        heading, offset, ok = self.measure(heatmap)
        if ok:
            s = self.smoothing
            self.heading = s * self.heading + (1 - s) * heading
            self.offset = s * self.offset + (1 - s) * offset
        return self.heading, self.offset, ok


class KeypointControlPolicy(nn.Module):
    """heatmap, prev_action, is_init -> action (+ the reference it tracked, under ``"baseline"``).

    Stateful (warm start, smoothed reference): resets where ``is_init`` is True. Unbatched input only.
    """

    def __init__(self, reference: KeypointReference, controller: TrackingMPC | MPPITracker):
        super().__init__()
        self.reference, self.controller = reference, controller

    def start_run(self, seed: int):
        """A new run from ``seed``: the controller's sampling restarts (see ``evaluation.methods.start_run``)."""
        if hasattr(self.controller, "start_run"):
            self.controller.start_run(seed)

    def forward(self, heatmap: torch.Tensor, prev_action: torch.Tensor, is_init: torch.Tensor):
        if heatmap.dim() != 3:
            raise ValueError(f"{type(self).__name__} drives one env (heatmap [3,56,80]); got {tuple(heatmap.shape)}")
        if bool(is_init.reshape(-1)[0]):
            self.reference.reset()
            self.controller.reset()
        heading, offset, ok = self.reference(heatmap.detach().cpu().float().numpy())
        action = self.controller(offset, heading, prev_action)
        return (action.to(prev_action.dtype), torch.tensor(offset, dtype=torch.float32),
                torch.tensor(heading, dtype=torch.float32), torch.tensor(ok))


def _build(name: str, controller_cls, **options: Any) -> TensorDictModule:
    cfg = load_config(name, **options)
    warn_if_no_backbone(name)
    ref = KeypointReference(row_spacing=cfg["row_spacing"], **cfg["reference"])
    ctrl = controller_cls(v_target=cfg["v_target"], **cfg["controller"])
    module = KeypointControlPolicy(ref, ctrl)
    return TensorDictModule(module, in_keys=["heatmap", "prev_action", "is_init"], out_keys=OUT_KEYS)


def cfpp_policy(**options: Any) -> TensorDictModule:
    """G1 CropFollow++: argmax keypoints + Gauss-Newton MPC (``baselines/config/cfpp.yaml``)."""
    return _build("cfpp", TrackingMPC, **options)


def cfpp_sampling_policy(**options: Any) -> TensorDictModule:
    """G2: the same keypoint reference + MPPI (``baselines/config/cfpp_sampling.yaml``)."""
    return _build("cfpp_sampling", MPPITracker, **options)
