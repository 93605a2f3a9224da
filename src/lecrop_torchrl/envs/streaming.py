"""What keeps a long field cheap to simulate and render: plant geoms streamed into a fixed pool of slots around
the robot, and the terrain's render tiles culled to the camera's view.

Moving pre-built geoms (``model.geom_pos``) is ~10x cheaper than recompiling the MJCF, and recompiling drops the
GL context; culling the ground tiles removed most of a frame's rendering cost (``docs/performance.md``).
"""

from __future__ import annotations

import math

import numpy as np
from dm_control.mujoco import Physics

from lecrop_torchrl.envs.crop_row_mjcf import HIDDEN_GROUP, PARKED_Z
from lecrop_torchrl.envs.field import Field
from lecrop_torchrl.envs.terrain import FAR_TILE_DISTANCE

STREAM_BEHIND, STREAM_AHEAD = 3.0, 15.0  # metres of field kept in geom slots around the robot


class TileCuller:
    """Which terrain render tiles a camera draws: those its view frustum can reach, each as its fine version
    (``ground_tile*``) within FAR_TILE_DISTANCE of the camera and as its coarse far version (``ground_far*``)
    beyond.

    A tile is left out only when all eight corners of its box lie outside one of the frustum's six planes
    (near, far, left, right, top, bottom), so nothing in view is dropped; the planes are widened by 2 %.
    """

    def __init__(self, physics: Physics, camera: str, height: int, width: int) -> None:
        m = physics.model
        self.cam = m.name2id(camera, "camera")
        names = [m.id2name(i, "geom") or "" for i in range(m.ngeom)]
        self.fine = np.array([i for i, n in enumerate(names) if n.startswith("ground_tile")], dtype=int)
        self.coarse = np.array([i for i, n in enumerate(names) if n.startswith("ground_far")], dtype=int)
        size = m.hfield_size[m.geom_dataid[self.fine]]  # [T, 4]: half x, half y, top, base depth
        sign = np.array([[sx, sy] for sx in (-1, 1) for sy in (-1, 1)] * 2, dtype=float)  # [8, 2]
        top = np.repeat([False, True], 4)  # bottom, then top corners
        self.centre, self.half = m.geom_pos[self.fine, :2], size[:, :2]
        self.corners = np.empty((len(self.fine), 8, 3))
        self.corners[..., :2] = self.centre[:, None] + sign * self.half[:, None]
        self.corners[..., 2] = m.geom_pos[self.fine, None, 2] + np.where(top, size[:, None, 2], -size[:, None, 3])
        self.tan_v = 1.02 * math.tan(math.radians(float(m.cam_fovy[self.cam])) / 2)
        self.tan_h = self.tan_v * width / height
        self.near = float(m.vis.map.znear * m.stat.extent)
        self.far = float(m.vis.map.zfar * m.stat.extent)

    def groups(self, physics: Physics) -> tuple[np.ndarray, np.ndarray]:
        """Geom groups [T] of the fine and the far tiles for the camera's current pose (0 drawn, else hidden)."""
        pos, axes = physics.data.cam_xpos[self.cam], physics.data.cam_xmat[self.cam].reshape(3, 3)
        c = (self.corners - pos) @ axes  # camera frame: x right, y up, looking along -z
        depth = -c[..., 2]
        outside = (depth < self.near, depth > self.far, c[..., 0] < -self.tan_h * depth,
                   c[..., 0] > self.tan_h * depth, c[..., 1] < -self.tan_v * depth, c[..., 1] > self.tan_v * depth)
        seen = ~np.any([o.all(-1) for o in outside], axis=0)
        gap = np.maximum(np.abs(pos[:2] - self.centre) - self.half, 0.0)  # to the tile's nearest point
        near = np.hypot(gap[:, 0], gap[:, 1]) < FAR_TILE_DISTANCE
        return np.where(seen & near, 0, HIDDEN_GROUP), np.where(seen & ~near, 0, HIDDEN_GROUP)

    def restore(self, physics: Physics) -> None:
        """The whole ground in its fine version, as every other camera draws it."""
        physics.model.geom_group[self.fine] = 0
        physics.model.geom_group[self.coarse] = HIDDEN_GROUP


class PlantStreamer:
    """Keeps the plant and leaf geom slots filled with the field's plants near the robot."""

    def __init__(self, physics: Physics, n_plants: int, n_leaves: int):
        model = physics.model
        self.plant_ids = np.array([model.name2id(f"plant_{i}", "geom") for i in range(n_plants)])
        self.leaf_ids = np.array([model.name2id(f"leaf_{i}", "geom") for i in range(n_leaves)], dtype=int)
        self.plant_range = (int(self.plant_ids.min()), int(self.plant_ids.max()) + 1) if n_plants else (0, 0)
        self.field: Field | None = None
        self.window: tuple[float, float] | None = None

    def set_field(self, field: Field):
        self.field, self.window = field, None

    def update(self, physics: Physics, x: float, direction: float, force: bool = False):
        """Fill the slots with plants whose x lies in the window around world ``x`` (quantised to 1 m)."""
        ahead, behind = (STREAM_AHEAD, STREAM_BEHIND) if direction > 0 else (STREAM_BEHIND, STREAM_AHEAD)
        x0 = math.floor(x) - behind
        window = (x0, x0 + behind + ahead + 1.0)
        if window == self.window and not force:
            return
        self.window = window
        f, model = self.field, physics.model
        sel = np.nonzero((f.x >= window[0]) & (f.x <= window[1]))[0][: len(self.plant_ids)]
        n = len(sel)
        ids = self.plant_ids
        model.geom_pos[ids, 2] = PARKED_Z
        model.geom_pos[ids[:n], 0] = f.x[sel]
        model.geom_pos[ids[:n], 1] = f.y[sel]
        model.geom_pos[ids[:n], 2] = f.ground[sel] + f.height[sel] / 2
        model.geom_size[ids[:n], 0] = f.radius[sel]
        model.geom_size[ids[:n], 1] = f.height[sel] / 2
        model.geom_rbound[ids[:n]] = np.hypot(f.radius[sel], f.height[sel] / 2)
        model.geom_aabb[ids[:n], 3:] = np.stack([f.radius[sel], f.radius[sel], f.height[sel] / 2], 1)
        model.geom_rgba[ids[:n]] = f.rgba[sel]
        if len(self.leaf_ids):
            leaves = np.nonzero(np.isin(f.leaf_plant, sel))[0][: len(self.leaf_ids)]
            self._place_leaves(model, leaves)

    def _place_leaves(self, model, leaves: np.ndarray):
        f, ids, m = self.field, self.leaf_ids, len(leaves)
        model.geom_pos[ids, 2] = PARKED_Z
        plant = f.leaf_plant[leaves]
        yaw, length = f.leaf_yaw[leaves], f.leaf_length[leaves]
        model.geom_pos[ids[:m], 0] = f.x[plant] + np.cos(yaw) * length / 2
        model.geom_pos[ids[:m], 1] = f.y[plant] + np.sin(yaw) * length / 2
        model.geom_pos[ids[:m], 2] = f.ground[plant] + f.leaf_z[leaves]
        model.geom_size[ids[:m], 0] = length / 2
        model.geom_size[ids[:m], 1] = np.where(f.leaf_occludes[leaves], 0.06, 0.03)
        model.geom_rbound[ids[:m]] = length / 2 + 0.06
        droop = 0.25  # leaves bend down a little
        quat = np.stack([np.cos(yaw / 2) * np.cos(droop / 2), -np.sin(yaw / 2) * np.sin(droop / 2),
                         np.cos(yaw / 2) * np.sin(droop / 2), np.sin(yaw / 2) * np.cos(droop / 2)], 1)
        model.geom_quat[ids[:m]] = quat
        model.geom_rgba[ids[:m]] = f.leaf_rgba[leaves]
