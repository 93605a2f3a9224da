"""What keeps a long field cheap to simulate and render: plant geoms streamed into a fixed pool of slots around
the robot, and the terrain's render tiles culled to the camera's view.

Moving pre-built geoms (``model.geom_pos``) is ~10x cheaper than recompiling the MJCF, and recompiling drops the
GL context; culling the ground tiles removed most of a frame's rendering cost (``docs/performance.md``).
"""

from __future__ import annotations

import math

import numpy as np
from dm_control.mujoco import Physics

from lecrop_torchrl.envs.crop_row_mjcf import HIDDEN_GROUP, PARKED_Z, Slots
from lecrop_torchrl.envs.field import Clutter, Field, leaf_pose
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
    """Keeps the plant, leaf, clutter and fleck geom slots filled with what of the field is near the robot."""

    def __init__(self, physics: Physics, slots: Slots, oriented: bool = True):
        model = physics.model

        def ids(prefix: str, n: int) -> np.ndarray:
            return np.array([model.name2id(f"{prefix}_{i}", "geom") for i in range(n)], dtype=int)

        self.plant_ids = ids("plant", slots.plants)
        self.leaf_ids = ids("leaf", slots.leaves)
        self.canopy_ids = ids("canopy", slots.canopy)
        self.clutter_ids = ids("clutter", slots.clutter)
        self.fleck_ids = ids("fleck", slots.flecks)
        self.plant_range = (int(self.plant_ids.min()), int(self.plant_ids.max()) + 1) if slots.plants else (0, 0)
        # The slots compile with the identity orientation, which MuJoCo marks as "the body's frame" (geom_sameframe):
        # its kinematics would then ignore the orientations written here, and collisions and LiDAR rays would see
        # every leaf and stalk axis-aligned (only the renderer reads geom_quat of world geoms itself).
        if oriented:
            for pool in (self.plant_ids, self.leaf_ids, self.canopy_ids, self.clutter_ids, self.fleck_ids):
                model.geom_sameframe[pool] = 0  # mjSAMEFRAME_NONE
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
        half = f.height[sel] / 2
        if f.lean is None:
            model.geom_pos[ids[:n], 0] = f.x[sel]
            model.geom_pos[ids[:n], 1] = f.y[sel]
            model.geom_pos[ids[:n], 2] = f.ground[sel] + half
        else:  # a leaning stalk: its axis tilted by ``lean`` towards ``lean_dir``, its foot where the plant stands
            lean, heading = f.lean[sel], f.lean_dir[sel]
            axis = np.stack([np.sin(lean) * np.cos(heading), np.sin(lean) * np.sin(heading), np.cos(lean)], 1)
            model.geom_pos[ids[:n]] = np.stack([f.x[sel], f.y[sel], f.ground[sel]], 1) + axis * half[:, None]
            # rotation taking z to ``axis``: about the horizontal direction perpendicular to ``heading``
            model.geom_quat[ids[:n]] = np.stack([np.cos(lean / 2), -np.sin(heading) * np.sin(lean / 2),
                                                 np.cos(heading) * np.sin(lean / 2), np.zeros(n)], 1)
        model.geom_size[ids[:n], 0] = f.radius[sel]
        model.geom_size[ids[:n], 1] = half
        model.geom_rbound[ids[:n]] = np.hypot(f.radius[sel], half)
        model.geom_aabb[ids[:n], 3:] = np.stack([f.radius[sel], f.radius[sel], half], 1)
        model.geom_rgba[ids[:n]] = f.rgba[sel]
        if len(self.leaf_ids):
            leaves = np.nonzero(np.isin(f.leaf_plant, sel))[0][: len(self.leaf_ids)]
            self._place_leaves(model, leaves)
        if f.canopy is not None and len(self.canopy_ids):
            self._place_canopy(model, np.nonzero(np.isin(f.canopy.plant, sel))[0][: len(self.canopy_ids)])
        for pool, ids in ((f.clutter, self.clutter_ids), (f.flecks, self.fleck_ids)):
            if pool is not None and len(ids):
                self._place_clutter(model, pool, ids, window)

    def _place_leaves(self, model, leaves: np.ndarray):
        f, ids, m = self.field, self.leaf_ids, len(leaves)
        model.geom_pos[ids, 2] = PARKED_Z
        plant = f.leaf_plant[leaves]
        yaw, length = f.leaf_yaw[leaves], f.leaf_length[leaves]
        width = np.where(f.leaf_occludes[leaves], 0.06, 0.03)
        self._hang(model, ids[:m], plant, yaw, length, f.leaf_z[leaves], np.full(m, 0.25), np.zeros(m), width)
        model.geom_rgba[ids[:m]] = f.leaf_rgba[leaves]

    def _place_canopy(self, model, leaves: np.ndarray):
        c, ids, m = self.field.canopy, self.canopy_ids, len(leaves)
        model.geom_pos[ids, 2] = PARKED_Z
        self._hang(model, ids[:m], c.plant[leaves], c.yaw[leaves], c.length[leaves], c.z[leaves], c.droop[leaves],
                   c.roll[leaves], c.width[leaves])
        model.geom_rgba[ids[:m]] = c.rgba[leaves]

    def _hang(self, model, ids, plant, yaw, length, z, droop, roll, width):
        """Place leaf geoms: from ``z`` up their plant's (leaning) stalk, pointing ``yaw``, drooping, twisted."""
        model.geom_pos[ids], model.geom_quat[ids] = leaf_pose(self.field, plant, yaw, length, z, droop, roll)
        model.geom_size[ids, 0] = length / 2
        model.geom_size[ids, 1] = width
        model.geom_rbound[ids] = length / 2 + width

    @staticmethod
    def _place_clutter(model, pool: Clutter, ids: np.ndarray, window: tuple[float, float]):
        lo, hi = np.searchsorted(pool.x, window[0]), np.searchsorted(pool.x, window[1], side="right")
        sel = np.arange(lo, min(hi, lo + len(ids)))
        m = len(sel)
        model.geom_pos[ids, 2] = PARKED_Z
        model.geom_pos[ids[:m]] = np.stack([pool.x[sel], pool.y[sel], pool.z[sel]], 1)
        model.geom_size[ids[:m]] = pool.size[sel]
        model.geom_rbound[ids[:m]] = pool.size[sel].max(1)
        yaw = pool.yaw[sel]
        model.geom_quat[ids[:m]] = np.stack([np.cos(yaw / 2), np.zeros(m), np.zeros(m), np.sin(yaw / 2)], 1)
        model.geom_rgba[ids[:m]] = pool.rgba[sel]
