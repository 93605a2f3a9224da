"""A Livox-Mid-360-like LiDAR by ray casting (``mujoco.mj_multiRay``).

Field of view: 360 deg horizontally, -7 deg to +52 deg vertically (the Mid-360's); we cast a fixed pattern of
``layers`` elevations x ``azimuths`` directions (default 8 x 180 = 1440 rays, one sweep per control step)
from a mount 0.45 m above the ground. Rays see the ground and the plant geoms (groups 0 and 1), not the
robot itself. Ranges beyond ``max_range`` (or no hit) read ``max_range``.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np


@dataclasses.dataclass(frozen=True)
class LidarSpec:
    layers: int = 8
    azimuths: int = 180
    elevation_deg: tuple[float, float] = (-7.0, 52.0)
    mount: tuple[float, float, float] = (0.1, 0.0, 0.36)  # in the robot body frame (m)
    max_range: float = 10.0


class Lidar:
    """Casts the spec's rays from the robot each call; returns ranges [layers, azimuths] (float32)."""

    def __init__(self, physics, spec: LidarSpec = LidarSpec()):
        self.spec = spec
        el = np.radians(np.linspace(*spec.elevation_deg, spec.layers))
        az = np.linspace(-np.pi, np.pi, spec.azimuths, endpoint=False)
        e, a = np.meshgrid(el, az, indexing="ij")
        self.local_dirs = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], -1).reshape(-1, 3)
        self.n = len(self.local_dirs)
        self._body = physics.model.name2id("robot", "body")
        self._geomid = np.zeros(self.n, np.int32)
        self._dist = np.zeros(self.n, np.float64)
        self._groups = np.array([1, 1, 0, 0, 0, 0], np.uint8)

    def directions_world(self, physics) -> tuple[np.ndarray, np.ndarray]:
        """Ray origin (3,) and unit directions (n, 3) in the world frame for the current pose."""
        xmat = physics.data.xmat[self._body].reshape(3, 3)
        origin = physics.data.xpos[self._body] + xmat @ np.array(self.spec.mount)
        return origin, self.local_dirs @ xmat.T

    def scan(self, physics) -> np.ndarray:
        origin, dirs = self.directions_world(physics)
        m, d = physics.model.ptr, physics.data.ptr
        mujoco.mj_multiRay(m, d, origin, dirs.reshape(-1), self._groups, 1, self._body, self._geomid, self._dist,
                           None, self.n, self.spec.max_range)
        dist = np.where((self._dist < 0) | (self._dist > self.spec.max_range), self.spec.max_range, self._dist)
        return dist.reshape(self.spec.layers, self.spec.azimuths).astype(np.float32)
