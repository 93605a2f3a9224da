"""The plants of a field, drawn from a scenario: positions, sizes, colours, leaves and gaps.

A :class:`Field` is pure data (numpy arrays sorted by position along the row). The MJCF holds a fixed pool of
geom *slots* that :class:`~lecrop_torchrl.envs.streaming.PlantStreamer` fills with the plants near the robot, so rendering and collision cost
stay bounded whatever the row length (moving pre-built geoms is ~10x cheaper than re-compiling the MJCF).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from lecrop_torchrl.envs.scenario import Scenario
from lecrop_torchrl.envs.terrain import ground_height, terrain_extent, terrain_heights

# RGB palettes per stage (linear 0..1). Cylinders follow the paper: untextured green / red / blue.
_CYLINDER_RGB = {
    "green": (0.15, 0.65, 0.2),
    "red": (0.8, 0.15, 0.12),
    "blue": (0.15, 0.25, 0.85),
}
_STALK_RGB = {"flowering": ((0.25, 0.45, 0.12), (0.45, 0.6, 0.2)), "harvested": ((0.55, 0.48, 0.3), (0.7, 0.62, 0.42))}
_LEAF_RGB = {"flowering": ((0.12, 0.42, 0.1), (0.35, 0.65, 0.2)), "harvested": ((0.5, 0.42, 0.25), (0.65, 0.55, 0.35))}
LEAVES_PER_PLANT = {"cylinders": 0, "flowering": 2, "harvested": 1}
CAMERA_HEIGHT_BAND = (0.15, 0.55)  # heights (m) at which a leaf can cover the camera view


@dataclasses.dataclass
class Field:
    """Plants and leaves of one field. Plant arrays have one entry per plant, sorted by ``row`` then ``x``."""

    row: np.ndarray  # int, plant row index
    x: np.ndarray  # along-row world x (m)
    y: np.ndarray  # world y (m)
    radius: np.ndarray
    height: np.ndarray
    rgba: np.ndarray  # [N, 4]
    leaf_plant: np.ndarray  # index of the plant each leaf hangs on
    leaf_yaw: np.ndarray  # leaf direction in the ground plane (rad)
    leaf_length: np.ndarray
    leaf_z: np.ndarray
    leaf_rgba: np.ndarray
    leaf_occludes: np.ndarray  # bool: the leaf sticks into the lane at camera height
    gaps: list[tuple[int, float, float]]  # (row, x0, x1) in world x, scenario and random gaps
    heights: np.ndarray  # terrain height map [ny, nx] (m), zeros when flat
    ground: np.ndarray  # terrain height (m) under each plant: stalks stand on the ground
    row_x: dict[int, np.ndarray]  # row -> sorted x of its present plants

    @property
    def num_plants(self) -> int:
        return len(self.x)

    def plants_present(self, row: int, x0: float, x1: float) -> int:
        """Number of plants of ``row`` with world x in ``[x0, x1]``."""
        xs = self.row_x.get(row)
        if xs is None:
            return 0
        return int(np.searchsorted(xs, x1, side="right") - np.searchsorted(xs, x0, side="left"))

    def in_gap(self, row: int, x: float) -> bool:
        """Whether world ``x`` lies inside a gap of ``row`` (scenario or random gap)."""
        return any(r == row and x0 <= x <= x1 for r, x0, x1 in self.gaps)


def generate_field(scenario: Scenario, rng: np.random.Generator, rows: range) -> Field:
    """Draw the plants of ``rows`` (row indices) for ``scenario`` with the generator ``rng``."""
    s = scenario
    gaps = [(g.row, g.start, g.end) for g in s.gaps]
    rate = s.random_gaps["per_100m"] * s.row_length / 100.0
    both = s.random_gaps["both_rows"]
    for row in rows:
        for _ in range(rng.poisson(rate) if rate > 0 else 0):
            length = rng.uniform(*s.random_gaps["length"])
            x0 = rng.uniform(0.0, max(s.row_length - length, 0.0))
            gaps.append((row, x0, x0 + length))
            # drawn only when asked for, so that scenarios without it keep their random stream
            if both > 0 and rng.random() < both and row + 1 in rows:
                gaps.append((row + 1, x0, x0 + length))  # the lane between row and row + 1 loses both rows

    parts = []
    for row in rows:
        n = int(np.floor(s.row_length / s.plant_spacing)) + 1
        x = np.arange(n) * s.plant_spacing + rng.uniform(-1, 1, n) * s.plant_spacing_jitter
        x = np.clip(x, 0.0, s.row_length)
        missing = np.full(n, s.missing_plant_prob)
        for d in s.degraded:  # in file order: a later stretch of the same row overrides an earlier one
            if d.row == row:
                missing[(x >= d.start) & (x <= d.end)] = d.missing_plant_prob
        keep = rng.random(n) >= missing
        for r, x0, x1 in gaps:
            if r == row:
                keep &= (x < x0) | (x > x1)
        x = np.sort(x[keep])
        parts.append((np.full(len(x), row), x))
    row_idx = np.concatenate([p[0] for p in parts]).astype(np.int64)
    x = np.concatenate([p[1] for p in parts])
    n = len(x)
    y = row_idx * s.row_spacing + rng.uniform(-1, 1, n) * s.lateral_jitter
    radius = rng.uniform(*s.plant_radius, n)
    height = rng.uniform(*s.plant_height, n)
    rgba = np.ones((n, 4))
    rgba[:, :3] = _plant_colors(s, rng, n)

    n_leaves = LEAVES_PER_PLANT[s.stage]
    leaf_plant = np.repeat(np.arange(n), n_leaves)
    m = len(leaf_plant)
    leaf_yaw = rng.uniform(-np.pi, np.pi, m)
    leaf_length = rng.uniform(0.2, 0.45, m) * (0.5 if s.stage == "harvested" else 1.0)
    leaf_z = rng.uniform(0.5, 1.0, m) * height[leaf_plant]
    leaf_occludes = np.zeros(m, bool)
    if m and s.occluders["density"] > 0:
        # Occluders: some leaves droop into the lane at camera height, across the line of sight.
        occ = rng.random(m) < s.occluders["density"] / max(n_leaves, 1)
        leaf_occludes = occ
        side = np.sign(rng.uniform(-1, 1, m))
        leaf_yaw = np.where(occ, side * np.pi / 2 + rng.uniform(-0.4, 0.4, m), leaf_yaw)
        leaf_length = np.where(occ, s.occluders["size"] * rng.uniform(1.5, 2.5, m), leaf_length)
        leaf_z = np.where(occ, rng.uniform(*CAMERA_HEIGHT_BAND, m), leaf_z)
    leaf_rgba = np.ones((m, 4))
    if m:
        lo, hi = (np.array(c) for c in _LEAF_RGB[s.stage])
        leaf_rgba[:, :3] = lo + (hi - lo) * rng.random((m, 1))

    row_x = {int(r): x[row_idx == r] for r in rows}
    heights = terrain_heights(s)
    return Field(
        row=row_idx, x=x, y=y, radius=radius, height=height, rgba=rgba,
        leaf_plant=leaf_plant, leaf_yaw=leaf_yaw, leaf_length=leaf_length, leaf_z=leaf_z, leaf_rgba=leaf_rgba,
        leaf_occludes=leaf_occludes, gaps=gaps, heights=heights,
        ground=ground_height(heights, terrain_extent(s), x, y), row_x=row_x,
    )


def _plant_colors(s: Scenario, rng: np.random.Generator, n: int) -> np.ndarray:
    if s.stage == "cylinders":
        names = list(_CYLINDER_RGB)
        probs = np.array([s.colors[k] for k in names])
        choice = rng.choice(len(names), size=n, p=probs / probs.sum())
        base = np.array([_CYLINDER_RGB[k] for k in names])[choice]
        return np.clip(base * rng.uniform(0.85, 1.15, (n, 1)), 0, 1)
    lo, hi = (np.array(c) for c in _STALK_RGB[s.stage])
    return lo + (hi - lo) * rng.random((n, 1))
