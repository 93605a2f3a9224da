"""Leaves across the lens: a canopy leaf the camera runs into bends over the lens and stays on it a while.

Under a closed canopy the camera does not pass through leaves: it pushes them, and a leaf at lens height folds over
the housing and drags across the glass until it slips off. What the camera then sees is the leaf, out of focus and
filling the frame, with the rows showing only where it has not yet covered or has already uncovered the view.
That is the paper's occlusion: a view the backbone cannot read, for a few frames.

:class:`LensLeaves` follows the camera through the field's canopy. A leaf *catches* when the lens (the housing,
``LENS_RADIUS``) comes within reach of its blade; it then stays for its ``drag`` (drawn per leaf from the scenario's
``canopy.lens_drag``, metres the camera travels on), as a flat ellipsoid just beyond the near clip plane that slides
across the view from one edge to the other while the camera travels that drag. A leaf that has slipped off does
not catch again in that episode. Nothing is random here: what is drawn is the field's, and where the camera goes.

At a spawn (a reset or the protocol's restart at a failure point) the last ``RUN_IN`` metres of approach along the
robot's heading are replayed first, so that a frame rendered at a spawned pose is as likely to show a leaf on the
lens as one on the way.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from lecrop_torchrl.envs.field import Field, leaf_pose

LENS_RADIUS = 0.03  # m: how close to a leaf's blade the camera's housing catches it
LENS_DISTANCE = 0.05  # m in front of the camera: just beyond the near clip plane (4 cm)
RUN_IN = 0.6  # m of approach replayed at a spawn
SAMPLE = 0.015  # m between the points of the camera's path tested against the leaves (a blade is ~5 mm thick)


class LensLeaves:
    """Which canopy leaf lies across the lens, and where on the view, as the camera moves through ``field``."""

    def __init__(self, field: Field):
        c = field.canopy
        self.enabled = c is not None and c.drag is not None and bool(np.any(c.drag > 0))
        if not self.enabled:
            self.reset()
            return
        pos, quat = leaf_pose(field, c.plant, c.yaw, c.length, c.z, c.droop, c.roll)
        order = np.argsort(pos[:, 0], kind="stable")
        self._index = order  # canopy leaf index of each sorted entry
        self._centre = pos[order]
        # columns: along the leaf, across its width, through its blade (quaternions are MuJoCo's w, x, y, z)
        self._axes = Rotation.from_quat(quat[order], scalar_first=True).as_matrix()
        self._half_length = c.length[order] / 2
        self._half_width = c.width[order]
        self._drag = c.drag[order]
        self._rgba = c.rgba[order]
        self._reach = float(self._half_length.max()) + LENS_RADIUS
        self.reset()

    def reset(self) -> None:
        self.leaf = -1  # sorted entry across the lens (-1: none)
        self.left = 0.0  # m of travel before it slips off
        self.side = 1.0  # which way it slides over the view
        self._used: set[int] = set()
        self._prev: np.ndarray | None = None

    @property
    def active(self) -> bool:
        return self.leaf >= 0

    @property
    def progress(self) -> float:
        """How far the leaf on the lens has slid across the view (0 where it caught, 1 as it slips off)."""
        if not self.active:
            return 0.0
        return float(np.clip(1.0 - self.left / max(self._drag[self.leaf], 1e-9), 0.0, 1.0))

    def run_in(self, cam_pos: np.ndarray, forward: np.ndarray) -> None:
        """Start at a spawn: forget the last episode's leaves, then replay ``RUN_IN`` m of approach along
        ``forward`` (the horizontal travel direction) up to ``cam_pos``."""
        self.reset()
        if not self.enabled:
            return
        f = np.asarray(forward, float).copy()
        f[2] = 0.0
        f /= max(np.linalg.norm(f), 1e-9)
        start = np.asarray(cam_pos, float) - RUN_IN * f
        self._prev = start
        n = int(math.ceil(RUN_IN / 0.045))  # the camera's travel per control step at the field speed
        for k in range(1, n + 1):
            self.move(start + (k / n) * RUN_IN * f)

    def move(self, cam_pos: np.ndarray) -> None:
        """Advance to the camera's new position: a leaf on the lens slides on (and off after its drag); with none
        on it, the first leaf the path since the last position reaches catches."""
        if not self.enabled:
            return
        p = np.asarray(cam_pos, float)
        prev = p if self._prev is None else self._prev
        self._prev = p
        step = float(np.linalg.norm(p - prev))
        if self.active:
            self.left -= step
            if self.left > 0:
                return
            self.leaf = -1
        n = max(1, int(math.ceil(step / SAMPLE)))
        points = prev + (np.arange(1, n + 1)[:, None] / n) * (p - prev)  # [n, 3], ends at p
        lo = np.searchsorted(self._centre[:, 0], min(prev[0], p[0]) - self._reach)
        hi = np.searchsorted(self._centre[:, 0], max(prev[0], p[0]) + self._reach, side="right")
        if hi <= lo:
            return
        cand = np.arange(lo, hi)
        local = np.einsum("cji,ncj->nci", self._axes[cand], points[:, None, :] - self._centre[cand][None])  # [n, c, 3]
        u = local[..., 0] / self._half_length[cand]
        v = local[..., 1] / (self._half_width[cand] + LENS_RADIUS)
        hit = (u * u + v * v <= 1.0) & (np.abs(local[..., 2]) <= LENS_RADIUS)
        for k, c in zip(*np.nonzero(hit), strict=True):  # first along the path
            if int(cand[c]) in self._used:
                continue
            self.leaf = int(cand[c])
            self._used.add(self.leaf)
            self.left = float(self._drag[self.leaf])
            self.side = 1.0 if local[k, c, 2] >= 0 else -1.0
            return

    def placement(self, cam_xpos: np.ndarray, cam_xmat: np.ndarray, fovy_deg: float,
                  aspect: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
        """World position, rotation matrix [3, 3], half-sizes and rgba of the leaf on the lens (None: no leaf).

        ``cam_xmat`` is MuJoCo's camera frame (columns x right, y up, z backwards). The leaf lies in a plane
        ``LENS_DISTANCE`` ahead, its long side along the image direction of the leaf's own axis, and slides across
        the view perpendicular to it: from beyond one edge where it caught to beyond the other as it slips off.
        """
        if not self.active:
            return None
        rot = np.asarray(cam_xmat, float).reshape(3, 3)
        right, up, back = rot[:, 0], rot[:, 1], rot[:, 2]
        axis = self._axes[self.leaf][:, 0]
        d = np.array([axis @ right, axis @ up])
        norm = float(np.linalg.norm(d))
        d = d / norm if norm > 0.3 else np.array([1.0, 0.0])
        e = np.array([-d[1], d[0]])  # across the leaf, in the image plane
        half_h = LENS_DISTANCE * math.tan(math.radians(fovy_deg) / 2)
        half_w = half_h * aspect
        half_width = float(self._half_width[self.leaf])
        extent = abs(e[0]) * half_w + abs(e[1]) * half_h + half_width  # off the view at either end
        s = self.side * extent * (2.0 * self.progress - 1.0)
        centre = np.asarray(cam_xpos, float) - LENS_DISTANCE * back + s * (e[0] * right + e[1] * up)
        x_axis = d[0] * right + d[1] * up
        y_axis = e[0] * right + e[1] * up
        mat = np.stack([x_axis, y_axis, np.cross(x_axis, y_axis)], 1)
        size = np.array([2.0 * math.hypot(half_w, half_h), half_width, 0.001])  # longer than the view is wide
        return centre, mat, size, self._rgba[self.leaf]
