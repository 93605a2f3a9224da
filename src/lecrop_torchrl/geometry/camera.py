"""The robot's forward camera: a pinhole model with its mount, and projection of lane-frame points.

Image coordinates are continuous pixels, ``u`` to the right and ``v`` down, origin at the top-left corner,
principal point at the centre. Lane frame: ``x`` along the travel direction, ``y`` to the robot's left, ``z`` up,
origin on the lane centre line at ground level. Shared by the simulator (which renders through it and labels
keypoints) and perception (which inverts it), so it sits below both.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np


@dataclasses.dataclass(frozen=True)
class CameraModel:
    """Pinhole camera on the robot: intrinsics from the vertical field of view, mount ahead of the centre."""

    width: int = 320
    height: int = 224
    fovy_deg: float = 70.0
    mount_x: float = 0.25  # camera ahead of the robot centre (m)
    mount_height: float = 0.5  # above flat ground (m), on a short mast
    pitch_deg: float = 12.0  # downward

    @property
    def focal(self) -> float:
        """Focal length in pixels (square pixels)."""
        return (self.height / 2) / math.tan(math.radians(self.fovy_deg) / 2)

    @property
    def bottom_v(self) -> float:
        """Image row of the bottom edge used for the row intercepts."""
        return float(self.height)

    def rotation(self, heading: float, pitch: float | None = None, roll: float = 0.0) -> np.ndarray:
        """Camera-to-lane rotation; camera axes: x right, y down, z forward (optical axis)."""
        p = math.radians(self.pitch_deg) if pitch is None else pitch
        # Forward-left-up body axes after yaw (heading), pitch (down positive) and roll.
        cy, sy, cp, sp, cr, sr = math.cos(heading), math.sin(heading), math.cos(p), math.sin(p), math.cos(roll), math.sin(roll)
        yaw_m = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
        pitch_m = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])  # positive p tilts the forward axis down
        roll_m = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
        body = yaw_m @ pitch_m @ roll_m  # columns: forward, left, up in the lane frame
        forward, left, up = body[:, 0], body[:, 1], body[:, 2]
        return np.stack([-left, -up, forward], axis=1)  # columns: camera x (right), y (down), z (forward)

    def position(self, offset: float, heading: float, height: float | None = None) -> np.ndarray:
        """Camera centre in the lane frame for a robot at ``offset`` with ``heading``."""
        h = self.mount_height if height is None else height
        return np.array([self.mount_x * math.cos(heading), offset + self.mount_x * math.sin(heading), h])


def project(points: np.ndarray, cam_pos: np.ndarray, cam_rot: np.ndarray, cam: CameraModel) -> np.ndarray:
    """Project lane-frame points [N,3] to pixels [N,2]; ``cam_rot`` columns are camera x/y/z (right/down/fwd)."""
    pc = (np.asarray(points, float) - cam_pos) @ cam_rot
    z = np.maximum(pc[:, 2], 1e-9)
    return np.stack([cam.width / 2 + cam.focal * pc[:, 0] / z, cam.height / 2 + cam.focal * pc[:, 1] / z], axis=1)
