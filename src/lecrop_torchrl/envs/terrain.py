"""The ground: a height map per scenario (smooth roughness and bumps), its bilinear height, and its render tiles.

One map serves contact (a MuJoCo height field) and rendering (tiles in a fine and a coarse far version, so the
camera draws only the ground it can see; :class:`~lecrop_torchrl.envs.streaming.TileCuller` picks them).
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from lecrop_torchrl.envs.rows import STRAIGHT, RowDrift, row_drift, smooth_wander
from lecrop_torchrl.envs.scenario import Scenario

TERRAIN_TILE = 25  # height-map cells per side of a render tile (2.5 m)
FAR_TILE_CELLS = 5  # cells per side of a tile's far version (50 cm cells), drawn beyond FAR_TILE_DISTANCE
FAR_TILE_DISTANCE = 6.0  # m from the camera; there a 50 cm cell spans about a pixel row of the 224x320 frame
RUT_HALF_TRACK, RUT_WIDTH = 0.13, 0.05  # m: ruts under the wheels (track 0.26 m), Gaussian sigma (resolvable on the 10 cm map)
FWHM_PER_SIGMA = 2.0 * math.sqrt(2.0 * math.log(2.0))  # a Gaussian's full width at half depth, in sigmas
TERRAIN_RESOLUTION = 0.1  # m per height-map cell
TERRAIN_MARGIN = 5.0  # m of ground beyond the rows on each side


def terrain_extent(s: Scenario) -> tuple[float, float, float, float]:
    """World rectangle (x0, x1, y0, y1) covered by the ground."""
    return (-TERRAIN_MARGIN, s.row_length + TERRAIN_MARGIN, -TERRAIN_MARGIN,
            (s.num_rows - 1) * s.row_spacing + TERRAIN_MARGIN)


def terrain_heights(s: Scenario) -> np.ndarray:
    """A height map [ny, nx] for the scenario's terrain (fixed per scenario seed), zeros when flat.

    Roughness and bumps, and where asked furrows (the rows on ridges, a lane's centre ``furrow_depth`` lower) and
    two wheel ruts along each lane (``rut_depth`` deep, Gaussian sigma 5 cm, at the robot's track), both following the rows'
    drift, and where asked one tractor tyre track per lane (:func:`tyre_tracks`). Computed once per terrain and
    cached; the array returned is read-only.
    """
    t = s.terrain
    return _terrain_heights(terrain_extent(s), float(t["roughness"]), float(t["bump_height"]), int(s.seed),
                            float(t["furrow_depth"]), float(t["rut_depth"]), float(s.row_spacing), row_drift(s),
                            tyre_tracks(s))


@dataclasses.dataclass(frozen=True)
class TyreTracks:
    """One tractor tyre track per lane: a Gaussian trough ``depth`` deep and ``width`` wide at half depth, its centre
    ``offset`` from the lane's centre line towards the row on the side drawn for that lane, wandering about that by
    ``wander`` (a lane's own :class:`RowDrift`). Unlike the ruts at the robot's track, a track beside the lane centre
    takes one wheel and not the other, and so rolls the robot as long as it drives along it."""

    depth: float = 0.0
    width: float = 0.3
    offset: float = 0.2
    sides: tuple[float, ...] = ()  # per lane index from the map's first lane: +1 left of the centre line, -1 right
    wanders: tuple[RowDrift, ...] = ()
    first_lane: int = 0

    def centre(self, lane: int, x) -> np.ndarray:
        """The track's lateral position (m) in lane ``lane`` (from the lane centre line, + left) at world ``x``."""
        k = lane - self.first_lane
        return self.sides[k] * self.offset + self.wanders[k].offset(x)


NO_TRACKS = TyreTracks()


def tyre_tracks(s: Scenario) -> TyreTracks:
    """The scenario's tyre tracks (fixed per scenario seed, drawn apart from everything else so that a field without
    them keeps its terrain): every lane of the map has one, on a side drawn per lane."""
    t = s.terrain
    depth = float(t["track_depth"])
    if depth == 0.0:
        return NO_TRACKS
    _, _, y0, y1 = terrain_extent(s)
    first, last = math.floor(y0 / s.row_spacing) - 1, math.ceil(y1 / s.row_spacing) + 1
    rng = np.random.default_rng(int(s.seed) + 15485863)
    sides = tuple(float(v) for v in rng.choice((-1.0, 1.0), last - first + 1))
    seeds = rng.integers(0, 2**31 - 1, last - first + 1)
    wanders = tuple(smooth_wander(float(t["track_wander"]), float(t["track_wavelength"]), float(s.row_length), int(k))
                    for k in seeds)
    return TyreTracks(depth, float(t["track_width"]), float(t["track_offset"]), sides, wanders, first)


def ground_height(heights: np.ndarray, extent: tuple[float, float, float, float], x, y) -> np.ndarray:
    """Terrain height (m) under world ``(x, y)`` (arrays or floats), bilinear in the height map.

    MuJoCo's height field splits each 10 cm cell into two triangles instead; on this smooth terrain the two
    surfaces differ by a few millimetres at most.
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    if not heights.any():
        return np.zeros(np.broadcast(x, y).shape)
    x0, _, y0, _ = extent
    fx, fy = (x - x0) / TERRAIN_RESOLUTION, (y - y0) / TERRAIN_RESOLUTION
    i = np.clip(np.floor(fy), 0, heights.shape[0] - 2).astype(int)
    j = np.clip(np.floor(fx), 0, heights.shape[1] - 2).astype(int)
    ty, tx = np.clip(fy - i, 0, 1), np.clip(fx - j, 0, 1)
    h = heights
    return (1 - ty) * ((1 - tx) * h[i, j] + tx * h[i, j + 1]) + ty * ((1 - tx) * h[i + 1, j] + tx * h[i + 1, j + 1])


@functools.lru_cache(maxsize=8)
def _terrain_heights(extent: tuple[float, float, float, float], rough: float, bump: float, seed: int,
                     furrow: float = 0.0, rut: float = 0.0, spacing: float = 0.75,
                     drift: RowDrift = STRAIGHT, tracks: TyreTracks = NO_TRACKS) -> np.ndarray:
    x0, x1, y0, y1 = extent
    nx = int(round((x1 - x0) / TERRAIN_RESOLUTION)) + 1
    ny = int(round((y1 - y0) / TERRAIN_RESOLUTION)) + 1
    h = np.zeros((ny, nx))  # flat: stays zeros
    rng = np.random.default_rng(seed + 7919)
    if rough > 0:
        # Smooth noise: white noise blurred with a separable box filter (~0.5 m correlation length).
        noise = rng.normal(0, 1, (ny, nx))
        k = np.ones(5) / 5
        for axis in (0, 1):
            noise = np.apply_along_axis(lambda v: np.convolve(v, k, mode="same"), axis, noise)
        h += rough * noise / max(noise.std(), 1e-9)
    if bump > 0:
        n_bumps = int((x1 - x0) * (y1 - y0) / 4.0)  # about one bump every 4 m^2
        gx, gy = np.meshgrid(np.linspace(x0, x1, nx), np.linspace(y0, y1, ny))
        for cx, cy, amp, w in zip(rng.uniform(x0, x1, n_bumps), rng.uniform(y0, y1, n_bumps),
                                  rng.uniform(0.3, 1.0, n_bumps) * bump, rng.uniform(0.1, 0.3, n_bumps),
                                  strict=True):
            h += amp * np.exp(-((gx - cx) ** 2 + (gy - cy) ** 2) / (2 * w**2))
    if furrow > 0 or rut > 0:
        gx, gy = np.meshgrid(np.linspace(x0, x1, nx), np.linspace(y0, y1, ny))
        across = (gy - drift.offset(gx)) / spacing  # rows at integers, lane centres at halves
        if furrow > 0:
            h += furrow * 0.5 * (1.0 + np.cos(2 * np.pi * across))
        if rut > 0:
            from_centre = (across - np.floor(across) - 0.5) * spacing  # m from the nearest lane centre
            for side in (-1.0, 1.0):
                h -= rut * np.exp(-0.5 * ((from_centre - side * RUT_HALF_TRACK) / RUT_WIDTH) ** 2)
    if tracks.depth > 0:
        xs, ys = np.linspace(x0, x1, nx), np.linspace(y0, y1, ny)
        sigma = tracks.width / FWHM_PER_SIGMA
        for k in range(len(tracks.sides)):
            lane = tracks.first_lane + k
            centre = (lane + 0.5) * spacing + drift.offset(xs) + tracks.centre(lane, xs)  # [nx]
            h -= tracks.depth * np.exp(-0.5 * ((ys[:, None] - centre[None, :]) / sigma) ** 2)
    h = h - h.min()
    h.flags.writeable = False  # shared by every caller of the cache
    return h


def terrain_tiles(shape: tuple[int, int], cells: int = TERRAIN_TILE) -> list[tuple[int, int, int, int]]:
    """Render tiles of a height map of ``shape`` [ny, nx]: ``(r0, r1, c0, c1)`` sample ranges, inclusive, with
    neighbouring tiles sharing their border samples so that together they draw the same surface."""
    ny, nx = shape
    rows = [(r, min(r + cells, ny - 1)) for r in range(0, ny - 1, cells)]
    cols = [(c, min(c + cells, nx - 1)) for c in range(0, nx - 1, cells)]
    return [(r0, r1, c0, c1) for r0, r1 in rows for c0, c1 in cols]


def write_terrain(model, heights: np.ndarray, extent: tuple[float, float, float, float]) -> None:
    """The height map into the contact height field and its render tiles, fine and far (``build_mjcf``
    declares their sizes only). Samples are 0..1 of the elevation size, which is the map's maximum; MuJoCo's
    rows run along +y from the field's -y edge, as the map's do. The far version of a tile samples the map
    (bilinear) on its coarser grid. Called before any render context uploads the height fields."""
    x0, x1, y0, y1 = extent
    dx, dy = (x1 - x0) / (heights.shape[1] - 1), (y1 - y0) / (heights.shape[0] - 1)
    pieces = [heights]
    for r0, r1, c0, c1 in terrain_tiles(heights.shape):
        pieces.append(heights[r0:r1 + 1, c0:c1 + 1])
        gx, gy = np.meshgrid(np.linspace(x0 + c0 * dx, x0 + c1 * dx, FAR_TILE_CELLS + 1),
                             np.linspace(y0 + r0 * dy, y0 + r1 * dy, FAR_TILE_CELLS + 1))
        pieces.append(ground_height(heights, extent, gx, gy))
    if model.nhfield != len(pieces):
        raise ValueError(f"model has {model.nhfield} height fields, the map makes {len(pieces)}")
    for adr, piece in zip(model.hfield_adr, pieces, strict=True):
        model.hfield_data[adr:adr + piece.size] = piece.ravel() / model.hfield_size[0, 2]
