"""TorchRL wrapping of the ``crop_row`` domain and the :func:`make_env` factory.

We write a small :class:`~torchrl.envs.EnvBase` around the dm_control ``Environment`` instead of using
``DMControlWrapper`` because the field protocol needs a reset *option* (``spawn_x``: restart at the lane
centre where a collision happened, keeping the field) and the ground truth is nested under ``"info"``; the
dm_control semantics are kept (discount 0 -> ``terminated``, other episode ends -> ``truncated``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase, InitTracker, TransformedEnv

from lecrop_torchrl.envs.crop_row import CropRow, make_environment
from lecrop_torchrl.envs.scenario import _SCHEMA, Scenario, load_scenario
from lecrop_torchrl.paths import ROOT
from lecrop_torchrl.robot import ROBOT

# Observation entries of the dm_control task -> (TensorDict key, shape, dtype).
_INFO = {
    "offset": ((), torch.float32), "heading_error": ((), torch.float32), "x_along_row": ((), torch.float32),
    "roll_pitch": ((2,), torch.float32), "pose": ((3,), torch.float32), "velocity": ((2,), torch.float32),
    "command": ((2,), torch.float32), "keypoints": ((3, 2), torch.float32),
    "outer_keypoints": ((2, 2), torch.float32), "visibility": ((3,), torch.float32),
    "occlusion": ((), torch.float32), "in_gap": ((2,), torch.bool), "collision_kind": ((), torch.int64),
    "wheel_saturation": ((2,), torch.float32), "noise_seed": ((), torch.int64),
}
_SENSORS = {"gyro": (3,), "accelerometer": (3,), "orientation": (4,), "wheel_speed": (2,)}
ENV_OPTIONS = ("lane", "direction", "max_steps", "v_target", "grace_steps", "max_distance", "reward_weights")


class CropRowEnv(EnvBase):
    """The crop-row domain as a TorchRL env (batch size ``[]``).

    Keys: ``action`` [2] in [-1, 1]; ``prev_action`` [2] (the previous *filtered* action, normalised);
    ``pixels`` [224, 320, 3] uint8 when ``pixels=True``; ``lidar`` [8, 180] ranges when ``lidar=True``;
    ``("info", k)`` ground truth (offset, heading_error, x_along_row, roll_pitch, pose, velocity, command,
    keypoints, outer_keypoints, visibility, occlusion, in_gap, collision_kind, wheel_saturation, noise_seed);
    ``("sensors", k)`` gyro, accelerometer, orientation, wheel_speed. ``env.reset(spawn_x=x)`` restarts at the
    lane centre ``x`` metres along the row, keeping the field (the paper's reset after a collision);
    ``spawn_offset`` (m) and ``spawn_heading`` (rad) move that spawn pose off the centre line.
    """

    def __init__(self, scenario: Scenario, *, pixels: bool = False, lidar: bool = False, seed: int = 0,
                 device: str | torch.device = "cpu", **options: Any):
        super().__init__(device=device, batch_size=[])
        self.scenario = scenario
        self.pixels, self.lidar = pixels, lidar
        self._dm_env = make_environment(scenario, lidar=lidar, seed=_mix_seed(scenario.seed, seed), **options)
        self._make_specs()

    @property
    def task(self) -> CropRow:
        return self._dm_env.task

    @property
    def physics(self):
        return self._dm_env.physics

    def _make_specs(self):
        cam = ROBOT.camera
        info = Composite({k: (Categorical(2, shape, dtype=torch.bool) if dt is torch.bool else
                              Unbounded(shape, dtype=dt)) for k, (shape, dt) in _INFO.items()})
        sensors = Composite({k: Unbounded(shape, dtype=torch.float32) for k, shape in _SENSORS.items()})
        obs = {"prev_action": Bounded(-1.0, 1.0, (2,), dtype=torch.float32), "info": info, "sensors": sensors}
        if self.pixels:
            obs["pixels"] = Bounded(0, 255, (cam.height, cam.width, 3), dtype=torch.uint8)
        if self.lidar:
            spec = self.task._lidar.spec
            obs["lidar"] = Bounded(0.0, spec.max_range, (spec.layers, spec.azimuths), dtype=torch.float32)
        self.observation_spec = Composite(obs, device=self.device)
        self.action_spec = Bounded(-1.0, 1.0, (2,), dtype=torch.float32, device=self.device)
        self.reward_spec = Unbounded((1,), dtype=torch.float32, device=self.device)
        flag = Categorical(2, (1,), dtype=torch.bool, device=self.device)
        self.done_spec = Composite(done=flag, terminated=flag.clone(), truncated=flag.clone(), device=self.device)

    def _to_tensordict(self, obs: dict) -> TensorDict:
        info = {k: torch.as_tensor(np.asarray(obs[k]), dtype=dt) for k, (_, dt) in _INFO.items()}
        sensors = {k: torch.as_tensor(obs[k], dtype=torch.float32) for k in _SENSORS}
        out = {"prev_action": torch.as_tensor(obs["prev_action"], dtype=torch.float32), "info": info,
               "sensors": sensors}
        if self.pixels:
            cam = ROBOT.camera
            out["pixels"] = torch.from_numpy(self.task.front_frame(self.physics, cam.height, cam.width).copy())
        if self.lidar:
            out["lidar"] = torch.from_numpy(obs["lidar"])
        return TensorDict(out, batch_size=[], device=self.device)

    def _reset(self, tensordict: TensorDictBase | None = None, spawn_x: float | None = None,
               spawn_offset: float = 0.0, spawn_heading: float = 0.0, **kwargs) -> TensorDictBase:
        if spawn_x is not None:
            self.task.spawn_x = float(spawn_x)
            self.task.spawn_offset, self.task.spawn_heading = float(spawn_offset), float(spawn_heading)
        ts = self._dm_env.reset()
        td = self._to_tensordict(ts.observation)
        false = torch.zeros(1, dtype=torch.bool, device=self.device)
        td.update({"done": false, "terminated": false.clone(), "truncated": false.clone()})
        return td

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action").detach().cpu().numpy().astype(np.float64)
        ts = self._dm_env.step(action)
        if ts.first():
            raise RuntimeError("CropRowEnv.step called after the episode ended: call reset() first")
        td = self._to_tensordict(ts.observation)
        terminated = ts.last() and ts.discount == 0.0
        truncated = ts.last() and not terminated
        td.update({
            "reward": torch.tensor([ts.reward], dtype=torch.float32),
            "done": torch.tensor([ts.last()]), "terminated": torch.tensor([terminated]),
            "truncated": torch.tensor([truncated]),
        })
        return td

    def _set_seed(self, seed: int | None) -> None:
        self.task._random = np.random.RandomState(_mix_seed(self.scenario.seed, 0 if seed is None else seed))
        self.task.field = None  # a new seed draws a new field at the next reset


def _mix_seed(scenario_seed: int, seed: int) -> int:
    """One 31-bit seed from the scenario's seed and the env seed."""
    return int(np.random.SeedSequence([scenario_seed, int(seed)]).generate_state(1)[0] % (2**31 - 1))


def make_env(scenario: str | Path | Scenario, *, perception: str = "analytic", pixels: bool = False,
             lidar: bool = False, seed: int = 0, device: str | torch.device = "cpu",
             backbone: str | Path | None = None, **overrides: Any) -> TransformedEnv:
    """The crop-row env with perception transforms.

    Args:
        scenario: a scenario YAML path (any path) or a :class:`Scenario`.
        perception: ``"analytic"`` (ground-truth surrogate heatmaps), ``"backbone"`` (the trained
            RowFollowNet on rendered pixels) or ``"none"`` (no heatmap, no ``observation``).
        pixels: also return the 224x320 camera image as ``pixels``.
        lidar: also return LiDAR ranges as ``lidar``.
        backbone: RowFollowNet weights (a folder or ``model.pt``) for ``perception="backbone"``; default the
            scenario's ``backbone``, else the shipped ones (``lecrop_torchrl.paths.BACKBONE_DIR``).
        seed: env seed, mixed with the scenario's own seed.
        overrides: scenario fields (e.g. ``row_length=10``) and env options (``lane``, ``direction``,
            ``max_steps`` (None: no step limit), ``v_target``, ``grace_steps``, ``max_distance``).

    Returns a ``TransformedEnv`` (with TorchRL's ``InitTracker``: ``is_init`` marks the first step after
    every reset) whose ``observation`` is the flattened ``heatmap`` [3,56,80] (scaled, see
    :data:`~lecrop_torchrl.envs.transforms.HEATMAP_OBS_SCALE`) followed by ``prev_action``: 13442 floats.
    """
    from lecrop_torchrl.envs.transforms import AnalyticHeatmap, ObservationVector, backbone_transform

    if perception not in ("analytic", "backbone", "none"):
        raise ValueError(f"perception must be 'analytic', 'backbone' or 'none', got {perception!r}")
    options = {k: overrides.pop(k) for k in list(overrides) if k in ENV_OPTIONS}
    unknown = [k for k in overrides if k not in _SCHEMA]
    if unknown:
        raise TypeError(f"make_env: unknown option(s) {unknown}; scenario fields are {list(_SCHEMA)}, "
                        f"env options are {list(ENV_OPTIONS)}")
    if isinstance(scenario, Scenario):
        if overrides:
            scenario = scenario.replace(**overrides)
    else:
        scenario = load_scenario(scenario, **overrides)
    transforms = []
    if perception == "backbone":
        if backbone is None and scenario.backbone is not None:
            backbone = ROOT / scenario.backbone
        transforms.append(backbone_transform(backbone, device=device))  # a clear error where no weights exist
        pixels_needed = True
    else:
        pixels_needed = pixels
    base = CropRowEnv(scenario, pixels=pixels_needed, lidar=lidar, seed=seed, device=device, **options)
    if perception == "analytic":
        transforms.append(AnalyticHeatmap(stage=scenario.stage))
    if perception != "none":
        transforms.append(ObservationVector())
    env = TransformedEnv(base, InitTracker())  # "is_init": stateful policies reset on it
    for t in transforms:
        env.append_transform(t)
    if perception == "backbone" and not pixels:
        from torchrl.envs import ExcludeTransform

        env.append_transform(ExcludeTransform("pixels"))
    return env


def scenario_of(env) -> Scenario:
    """The scenario of a crop-row env (a ``CropRowEnv`` or a transformed one)."""
    base = getattr(env, "base_env", env)
    return base.scenario


__all__ = ["CropRowEnv", "make_env", "scenario_of", "ENV_OPTIONS"]
