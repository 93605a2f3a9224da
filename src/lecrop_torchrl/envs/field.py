"""The plants of a field, drawn from a scenario: positions, sizes, colours, leaves and gaps.

A :class:`Field` is pure data (numpy arrays sorted by position along the row). The MJCF holds a fixed pool of
geom *slots* that :class:`~lecrop_torchrl.envs.streaming.PlantStreamer` fills with the plants near the robot, so rendering and collision cost
stay bounded whatever the row length (moving pre-built geoms is ~10x cheaper than re-compiling the MJCF).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from lecrop_torchrl.envs.rows import RowDrift, row_drift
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
#: the bare soil of each stage (the ground texture's base colour; sun flecks brighten it)
SOIL_RGB = {"cylinders": (0.55, 0.55, 0.52), "flowering": (0.32, 0.24, 0.16), "harvested": (0.62, 0.5, 0.36)}
LEAVES_PER_PLANT = {"cylinders": 0, "flowering": 2, "harvested": 1}
CAMERA_HEIGHT_BAND = (0.15, 0.55)  # heights (m) at which a leaf can cover the camera view


@dataclasses.dataclass
class Clutter:
    """Small things on the ground, one entry each, sorted by ``x``: ellipsoids of half-sizes ``size`` [N, 3]."""

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray  # centre height above the ground under it
    yaw: np.ndarray
    size: np.ndarray
    rgba: np.ndarray


@dataclasses.dataclass
class Canopy:
    """Canopy leaves, one entry each: flat ellipsoids hanging from a plant's stalk into a lane."""

    plant: np.ndarray  # index of the plant each leaf grows on
    yaw: np.ndarray  # direction in the ground plane (rad)
    length: np.ndarray
    z: np.ndarray  # height on the stalk (m)
    droop: np.ndarray  # pitch down from horizontal (rad)
    roll: np.ndarray  # twist about the leaf's own axis (rad)
    width: np.ndarray  # half-width (m)
    rgba: np.ndarray
    occludes: np.ndarray  # bool: grows at a height where it crosses the camera's near view
    drag: np.ndarray | None = None  # m the camera travels with the leaf across its lens once it catches (None: never)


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
    drift: RowDrift = dataclasses.field(default_factory=RowDrift)  # the rows' common sideways drift
    lean: np.ndarray | None = None  # stalk tilt from vertical (rad), None: all upright
    lean_dir: np.ndarray | None = None  # direction of the tilt in the ground plane (rad)
    canopy: Canopy | None = None  # leaves reaching into the lanes (camera and LiDAR see them; soft)
    clutter: Clutter | None = None  # weeds and residue on the ground (seen by camera and LiDAR, soft)
    flecks: Clutter | None = None  # sun flecks on the ground (light: the camera sees them, the LiDAR not)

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
    thin = s.random_gaps["opposite_thinned"]
    thinned = []  # (row, x0, x1, missing probability): the row across a lane from a random gap, thinned over it
    for row in rows:
        for _ in range(rng.poisson(rate) if rate > 0 else 0):
            length = rng.uniform(*s.random_gaps["length"])
            x0 = rng.uniform(0.0, max(s.row_length - length, 0.0))
            gaps.append((row, x0, x0 + length))
            # drawn only when asked for, so that scenarios without them keep their random stream
            if both > 0 and rng.random() < both and row + 1 in rows:
                gaps.append((row + 1, x0, x0 + length))  # the lane between row and row + 1 loses both rows
            elif thin > 0 and rng.random() < thin:
                # one of the two lanes beside the gap sees its other row sparse over the same stretch, as
                # gap_row's opposite row: the heatmap channel of that row goes nearly flat there too
                other = row + (1 if rng.random() < 0.5 else -1)
                p_missing = rng.uniform(*s.random_gaps["opposite_missing"])
                if other in rows:
                    thinned.append((other, x0, x0 + length, p_missing))

    parts = []
    for row in rows:
        n = int(np.floor(s.row_length / s.plant_spacing)) + 1
        x = np.arange(n) * s.plant_spacing + rng.uniform(-1, 1, n) * s.plant_spacing_jitter
        x = np.clip(x, 0.0, s.row_length)
        missing = np.full(n, s.missing_plant_prob)
        for d in s.degraded:  # in file order: a later stretch of the same row overrides an earlier one
            if d.row == row:
                missing[(x >= d.start) & (x <= d.end)] = d.missing_plant_prob
        for r, x0, x1, p_missing in thinned:
            if r == row:
                missing[(x >= x0) & (x <= x1)] = np.maximum(missing[(x >= x0) & (x <= x1)], p_missing)
        keep = rng.random(n) >= missing if s.planting["missing_cluster"] <= 1.0 else _clustered_keep(
            missing, s.planting["missing_cluster"], rng)
        for r, x0, x1 in gaps:
            if r == row:
                keep &= (x < x0) | (x > x1)
        x = np.sort(x[keep])
        parts.append((np.full(len(x), row), x))
    row_idx = np.concatenate([p[0] for p in parts]).astype(np.int64)
    x = np.concatenate([p[1] for p in parts])
    n = len(x)
    drift = row_drift(s)
    y = row_idx * s.row_spacing + rng.uniform(-1, 1, n) * s.lateral_jitter + drift.offset(x)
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

    # Field realism, drawn only where the scenario asks for it (so plain scenarios keep their random stream)
    p = s.planting
    lean = lean_dir = None
    if p["lean_deg"] > 0 or p["lodged_prob"] > 0:
        lean = np.radians(rng.uniform(0.0, p["lean_deg"], n))
        lean_dir = rng.uniform(-np.pi, np.pi, n)
        lodged = rng.random(n) < p["lodged_prob"]
        lean = np.where(lodged, np.radians(rng.uniform(15.0, 25.0, n)), lean)
        lean_dir = np.where(lodged, np.sign(rng.uniform(-1, 1, n)) * np.pi / 2 + rng.uniform(-0.3, 0.3, n), lean_dir)
    if p["double_prob"] > 0:  # a second plant beside some: same row, 3-6 cm along it, its own size
        extra = np.nonzero(rng.random(n) < p["double_prob"])[0]
        k = len(extra)
        dx = np.sign(rng.uniform(-1, 1, k)) * rng.uniform(0.03, 0.06, k)
        row_idx = np.concatenate([row_idx, row_idx[extra]])
        x = np.concatenate([x, np.clip(x[extra] + dx, 0.0, s.row_length)])
        y = np.concatenate([y, y[extra] + rng.uniform(-0.02, 0.02, k)])
        radius = np.concatenate([radius, rng.uniform(*s.plant_radius, k)])
        height = np.concatenate([height, rng.uniform(*s.plant_height, k)])
        rgba = np.concatenate([rgba, rgba[extra]])
        if lean is not None:
            lean, lean_dir = np.concatenate([lean, lean[extra]]), np.concatenate([lean_dir, lean_dir[extra]])
        order = np.lexsort((x, row_idx))  # keep plants sorted by row, then x (leaves refer to plant indices)
        remap = np.empty(len(order), np.int64)
        remap[order] = np.arange(len(order))
        leaf_plant = remap[leaf_plant]
        row_idx, x, y, radius, height, rgba = row_idx[order], x[order], y[order], radius[order], height[order], rgba[order]
        if lean is not None:
            lean, lean_dir = lean[order], lean_dir[order]
        n = len(x)
    canopy = _canopy_leaves(s, rng, height) if s.canopy["closure"] > 0 and s.stage != "cylinders" else None
    clutter = _ground_clutter(s, rng, rows, drift) if (s.ground_cover["weeds_per_m2"] > 0
                                                         or s.ground_cover["residue_per_m2"] > 0) else None
    flecks = _sun_flecks(s, rng, rows) if s.light["flecks_per_m2"] > 0 else None
    if s.light["gap_sun_per_m2"] > 0 and gaps:
        flecks = _merge_clutter(flecks, _gap_sunlight(s, rng, gaps, drift))

    row_x = {int(r): x[row_idx == r] for r in rows}
    heights = terrain_heights(s)
    extent = terrain_extent(s)
    for c in (clutter, flecks):
        if c is not None:
            c.z = c.z + ground_height(heights, extent, c.x, c.y)
    return Field(
        row=row_idx, x=x, y=y, radius=radius, height=height, rgba=rgba,
        leaf_plant=leaf_plant, leaf_yaw=leaf_yaw, leaf_length=leaf_length, leaf_z=leaf_z, leaf_rgba=leaf_rgba,
        leaf_occludes=leaf_occludes, gaps=gaps, heights=heights,
        ground=ground_height(heights, extent, x, y), row_x=row_x, drift=drift, lean=lean, lean_dir=lean_dir,
        canopy=canopy, clutter=clutter, flecks=flecks,
    )


def _clustered_keep(missing: np.ndarray, mean_run: float, rng: np.random.Generator) -> np.ndarray:
    """Which plants stand when missing ones come in runs of ``mean_run`` plants on average.

    A two-state Markov chain along the row: a missing plant is followed by another with probability
    ``1 - 1/mean_run``; a present one by a missing one with ``q / (1 - q) / mean_run`` (``q`` the local missing
    probability), so the share of missing plants stays ``q`` where ``q`` allows (runs shorten as ``q`` nears 1).
    """
    n = len(missing)
    u = rng.random(n)
    keep = np.ones(n, bool)
    stay = 1.0 - 1.0 / mean_run
    gone = u[0] < missing[0]
    for i in range(n):
        q = missing[i]
        if i:
            start = min(q / max(1.0 - q, 1e-9) / mean_run, 1.0)
            gone = u[i] < (stay if gone else start) if q > 0 else False
        keep[i] = not gone
    return keep


def leaf_pose(field: Field, plant: np.ndarray, yaw: np.ndarray, length: np.ndarray, z: np.ndarray,
              droop: np.ndarray, roll: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World centres [m, 3] and orientations [m, 4] (w, x, y, z) of leaves hanging from ``z`` up their plants'
    (leaning) stalks, pointing ``yaw``, drooping by ``droop`` and twisted by ``roll`` about their own axis: the
    leaf's local x runs along it, y across its width, z through its blade."""
    f = field
    base_x, base_y, up = f.x[plant], f.y[plant], z
    if f.lean is not None:  # a leaf grows from its stalk, which leans
        lean, heading = f.lean[plant], f.lean_dir[plant]
        base_x = base_x + np.sin(lean) * np.cos(heading) * z
        base_y = base_y + np.sin(lean) * np.sin(heading) * z
        up = np.cos(lean) * z
    pos = np.stack([base_x + np.cos(yaw) * np.cos(droop) * length / 2,
                    base_y + np.sin(yaw) * np.cos(droop) * length / 2,
                    f.ground[plant] + up - np.sin(droop) * length / 2], 1)
    # yaw about z, then droop (pitch about the leaf's y), then roll about its own x: q = q_yaw q_pitch q_roll
    cy, sy, cp, sp, cr, sr = (np.cos(yaw / 2), np.sin(yaw / 2), np.cos(droop / 2), np.sin(droop / 2),
                              np.cos(roll / 2), np.sin(roll / 2))
    quat = np.stack([cy * cp * cr + sy * sp * sr, cy * cp * sr - sy * sp * cr,
                     cy * sp * cr + sy * cp * sr, sy * cp * cr - cy * sp * sr], 1)
    return pos, quat


def _canopy_leaves(s: Scenario, rng: np.random.Generator, height: np.ndarray) -> Canopy:
    """Leaves reaching into the lanes on both sides of each plant, ``canopy.closure`` of the way to the centre."""
    c = s.canopy
    k = int(c["leaves_per_plant"])
    plant = np.repeat(np.arange(len(height)), k)
    m = len(plant)
    harvested = s.stage == "harvested"
    # each leaf leans into one of the two lanes beside its row (alternating around the stalk, as maize leaves do)
    side = np.where(rng.random(m) < 0.5, 1.0, -1.0)
    yaw = side * np.pi / 2 + rng.uniform(-0.6, 0.6, m)
    reach = c["closure"] * s.row_spacing / 2 * rng.uniform(0.8, 1.25, m) * (0.6 if harvested else 1.0)
    length = reach / np.maximum(np.abs(np.sin(yaw)), 0.5)
    lo, hi = c["height"]
    z = np.minimum(rng.uniform(lo, hi, m), 0.95 * height[plant])
    droop = np.radians(c["droop_deg"] * (2.0 if harvested else 1.0) * rng.uniform(0.5, 1.5, m))
    width = np.full(m, c["width"] / 2) * rng.uniform(0.8, 1.2, m) * (0.6 if harvested else 1.0)
    base = np.array(_LEAF_RGB[s.stage])
    rgba = np.ones((m, 4))
    rgba[:, :3] = base[0] + (base[1] - base[0]) * rng.random((m, 1))
    roll = rng.uniform(-0.8, 0.8, m)  # leaves twist: not all lie flat to the camera
    occludes = (z >= CAMERA_HEIGHT_BAND[0]) & (z <= 1.0)  # crosses the camera's near view when in the lane
    drag = None
    if c["lens_drag"][1] > 0:  # drawn last, and only when asked: canopies without it keep their random stream
        drag = rng.uniform(*c["lens_drag"], m)
    return Canopy(plant, yaw, length, z, droop, roll, width, rgba, occludes, drag)


def _lane_area_points(s: Scenario, rng: np.random.Generator, rows: range, per_m2: float, across: float):
    """Points spread over the lanes between ``rows``: world x, and y as a share of the lane width from its centre."""
    lanes = [r for r in rows if r + 1 in rows]
    count = rng.poisson(per_m2 * s.row_length * s.row_spacing * len(lanes)) if lanes else 0
    x = rng.uniform(0.0, s.row_length, count)
    lane = np.asarray(lanes)[rng.integers(0, len(lanes), count)] if lanes else np.zeros(0, int)
    y = (lane + 0.5 + rng.uniform(-across, across, count)) * s.row_spacing
    return x, y


def _ground_clutter(s: Scenario, rng: np.random.Generator, rows: range, drift: RowDrift) -> Clutter:
    """Weeds (upright green ellipsoids) and crop residue (stalk pieces lying flat) in the lanes."""
    g = s.ground_cover
    wx, wy = _lane_area_points(s, rng, rows, g["weeds_per_m2"], 0.45)
    rx, ry = _lane_area_points(s, rng, rows, g["residue_per_m2"], 0.45)
    nw, nr = len(wx), len(rx)
    weed_h = rng.uniform(*g["weed_height"], nw)
    weed_r = rng.uniform(0.03, 0.08, nw)
    res_len = rng.uniform(0.05, 0.15, nr)
    size = np.concatenate([np.stack([weed_r, weed_r * rng.uniform(0.6, 1.0, nw), weed_h / 2], 1),
                           np.stack([res_len, np.full(nr, 0.012), np.full(nr, 0.012)], 1)])
    x, y = np.concatenate([wx, rx]), np.concatenate([wy, ry])
    y = y + drift.offset(x)
    rgba = np.ones((nw + nr, 4))
    rgba[:nw, :3] = np.array([0.2, 0.5, 0.12]) + rng.uniform(-0.08, 0.08, (nw, 3))
    rgba[nw:, :3] = np.array([0.6, 0.52, 0.36]) + rng.uniform(-0.08, 0.08, (nr, 3))
    z = np.concatenate([weed_h / 2, np.full(nr, 0.012)])
    order = np.argsort(x, kind="stable")
    yaw = rng.uniform(-np.pi, np.pi, nw + nr)
    return Clutter(x[order], y[order], z[order], yaw[order], size[order], np.clip(rgba[order], 0, 1))


def _sun_flecks(s: Scenario, rng: np.random.Generator, rows: range) -> Clutter:
    """Bright patches of sunlight on the ground under the canopy, in the lanes and under the rows."""
    x, y = _lane_area_points(s, rng, rows, s.light["flecks_per_m2"], 0.75)
    return _sunlit_patches(s, rng, x, y, (0.04, 0.15))


def _sunlit_patches(s: Scenario, rng: np.random.Generator, x: np.ndarray, y: np.ndarray,
                    radius: tuple[float, float]) -> Clutter:
    """Flat ellipses of sunlit soil at ``x``, ``y`` (radius drawn over ``radius``), sorted by ``x``."""
    n = len(x)
    r = rng.uniform(*radius, n)
    size = np.stack([r, r * rng.uniform(0.5, 1.0, n), np.full(n, 0.001)], 1)
    rgba = np.ones((n, 4))
    # sunlit soil: the ground's own colour, brightened (the ``fleck`` material adds emission on top)
    rgba[:, :3] = np.clip(np.array(SOIL_RGB[s.stage]) * 2.2 * rng.uniform(0.85, 1.15, (n, 1)), 0, 1)
    order = np.argsort(x, kind="stable")
    return Clutter(x[order], y[order], np.full(n, 0.003), rng.uniform(-np.pi, np.pi, n)[order], size[order],
                   rgba[order])


def _gap_sunlight(s: Scenario, rng: np.random.Generator, gaps: list[tuple[int, float, float]],
                  drift: RowDrift) -> Clutter:
    """Sunlit ground where a gap opens the canopy: patches over each gap's length, one row spacing wide about the
    missing row (where its plants' leaves would have shaded the ground), following the rows' drift."""
    xs, ys = [], []
    for row, x0, x1 in gaps:
        count = rng.poisson(s.light["gap_sun_per_m2"] * (x1 - x0) * s.row_spacing)
        x = rng.uniform(x0, x1, count)
        xs.append(x)
        ys.append((row + rng.uniform(-0.5, 0.5, count)) * s.row_spacing + drift.offset(x))
    # larger than the canopy's flecks: the opening lets the sun through in patches
    return _sunlit_patches(s, rng, np.concatenate(xs), np.concatenate(ys), (0.08, 0.25))


def _merge_clutter(a: Clutter | None, b: Clutter) -> Clutter:
    """``a`` and ``b`` in one pool, sorted by ``x`` (the streamer's window search needs it)."""
    parts = [c for c in (a, b) if c is not None]
    cat = {k: np.concatenate([getattr(c, k) for c in parts]) for k in ("x", "y", "z", "yaw", "size", "rgba")}
    order = np.argsort(cat["x"], kind="stable")
    return Clutter(**{k: v[order] for k, v in cat.items()})


def _plant_colors(s: Scenario, rng: np.random.Generator, n: int) -> np.ndarray:
    if s.stage == "cylinders":
        names = list(_CYLINDER_RGB)
        probs = np.array([s.colors[k] for k in names])
        choice = rng.choice(len(names), size=n, p=probs / probs.sum())
        base = np.array([_CYLINDER_RGB[k] for k in names])[choice]
        return np.clip(base * rng.uniform(0.85, 1.15, (n, 1)), 0, 1)
    lo, hi = (np.array(c) for c in _STALK_RGB[s.stage])
    return lo + (hi - lo) * rng.random((n, 1))
