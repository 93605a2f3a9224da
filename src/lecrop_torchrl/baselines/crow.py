"""CROW-style LiDAR row tracking (G3): accumulated point window, RANSAC row lines, the same MPC.

Pipeline per control step (20 Hz), reading only the LiDAR, the IMU and the wheel encoders:

1. **Returns -> points**: ranges [layers, azimuths] -> body-frame points with the
   :class:`~lecrop_torchrl.envs.lidar.LidarSpec` geometry (mount + range x ray direction), range noise
   added; levelled with the IMU's roll and pitch (observable from gravity on any AHRS; yaw is *not* taken
   from the orientation sensor); only hits higher than ``min_height`` above the ground and short of the
   maximum range are kept as plant returns.
2. **Odometry (a DLIO stand-in)**: planar dead reckoning from the wheel encoders (forward speed) and the
   gyro (yaw rate), with a realistic error model drawn from a seeded generator per episode: a wheel-radius
   scale error, a gyro bias with a random walk, and white noise on both (:class:`OdometryNoise`).
3. **Window**: points are stored in the odometry frame, voxel-downsampled, and kept while they fall in a
   ``window`` (3 x 3 m by default) around the robot; odometry drift therefore smears the window as it
   would smear DLIO's local map.
4. **Row lines**: in the robot frame, points near each *predicted* adjacent row line (left and right,
   from the previous estimate propagated by odometry, gate ``gate``) are fitted by RANSAC
   (:func:`ransac_line`), then refit by least squares with a shared slope when both rows pass.
   With ``outer_rows``, a side whose adjacent row is not found tries the next row out on that side (1.5
   spacings from the lane centre) with the same gate: the 3 x 3 m window spans two rows each side, and the
   paper's CROW "leverages a 3 x 3 m point cloud window to track adjacent rows, succeeding when at least one
   row remains within the LiDAR field of view". The next row out is only a fallback, so where the lane's
   own rows are seen the estimate is the same as without it.
5. **Heading/offset** from the fitted lines (slope -> heading; intercepts and the known row spacing ->
   lateral offset). With one row fitted, that row and the spacing are used; with none, the odometry
   prediction is kept, so tracking continues while at least one row is in view.
6. The same controller family as G1 (:class:`~lecrop_torchrl.baselines.unicycle.TrackingMPC`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import torch
from tensordict.nn import TensorDictModule
from torch import nn

from lecrop_torchrl.baselines.common import load_config
from lecrop_torchrl.baselines.unicycle import TrackingMPC
from lecrop_torchrl.envs.lidar import LidarSpec
from lecrop_torchrl.robot import CONTROL_TIMESTEP, ROBOT

DEFAULT_SPEC = LidarSpec()
OUT_KEYS = ["action", ("baseline", "offset"), ("baseline", "heading"), ("baseline", "rows_fitted")]


def lidar_directions(spec: LidarSpec = DEFAULT_SPEC) -> np.ndarray:
    """Unit ray directions [layers, azimuths, 3] in the body frame (the same pattern the env casts)."""
    el = np.radians(np.linspace(*spec.elevation_deg, spec.layers))
    az = np.linspace(-np.pi, np.pi, spec.azimuths, endpoint=False)
    e, a = np.meshgrid(el, az, indexing="ij")
    return np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], -1)


def quat_roll_pitch(q: np.ndarray) -> tuple[float, float]:
    """Roll and pitch (rad) of a (w, x, y, z) quaternion."""
    w, x, y, z = q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    return roll, pitch


def lidar_points(ranges: np.ndarray, spec: LidarSpec = DEFAULT_SPEC, roll: float = 0.0, pitch: float = 0.0,
                 body_height: float = ROBOT.wheel_radius, min_height: float = 0.1,
                 dirs: np.ndarray | None = None) -> np.ndarray:
    """Plant returns [N, 3] in the levelled body frame (x forward, y left, z up from the body origin).

    ``ranges`` [layers, azimuths]; rays at the maximum range (no hit) are dropped, and so are hits lower
    than ``min_height`` above the ground (the body origin is ``body_height`` above it).
    """
    dirs = lidar_directions(spec) if dirs is None else dirs
    r = np.asarray(ranges, float)
    pts = np.asarray(spec.mount, float) + r[..., None] * dirs
    pts = pts[r < spec.max_range - 1e-3]
    if roll or pitch:
        cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
        rot = np.array([[cp, sp * sr, sp * cr], [0.0, cr, -sr], [-sp, cp * sr, cp * cr]])  # Ry(pitch) Rx(roll)
        pts = pts @ rot.T
    return pts[pts[:, 2] + body_height > min_height]


def ransac_line(points: np.ndarray, rng: np.random.Generator, *, iterations: int = 64, threshold: float = 0.06,
                max_slope: float = 0.6, min_inliers: int = 10) -> tuple[float, float, np.ndarray] | None:
    """Robust fit of ``y = a + b x`` to 2-D points [N, 2]; returns (a, b, inlier mask) or None.

    Hypotheses from random point pairs (all ``iterations`` scored at once, vectorised), slopes beyond
    ``max_slope`` discarded; the hypothesis with most inliers (|residual| < ``threshold``) is refit by least
    squares on its inliers (twice, re-selecting inliers).
    """
    p = np.asarray(points, float)
    n = len(p)
    if n < max(2, min_inliers):
        return None
    i = rng.integers(0, n, (iterations, 2))
    p0, p1 = p[i[:, 0]], p[i[:, 1]]
    dx = p1[:, 0] - p0[:, 0]
    ok = np.abs(dx) > 0.05
    if not ok.any():
        return None
    b = np.where(ok, (p1[:, 1] - p0[:, 1]) / np.where(ok, dx, 1.0), 0.0)
    a = p0[:, 1] - b * p0[:, 0]
    ok &= np.abs(b) <= max_slope
    if not ok.any():
        return None
    resid = np.abs(p[None, :, 1] - (a[:, None] + b[:, None] * p[None, :, 0]))  # [iterations, N]
    counts = np.where(ok, (resid < threshold).sum(1), -1)
    best = int(counts.argmax())
    inl = resid[best] < threshold
    for _ in range(2):
        if inl.sum() < max(2, min_inliers):
            return None
        A = np.stack([np.ones(inl.sum()), p[inl, 0]], 1)
        (a_f, b_f), *_ = np.linalg.lstsq(A, p[inl, 1], rcond=None)
        inl = np.abs(p[:, 1] - (a_f + b_f * p[:, 0])) < threshold
    if inl.sum() < min_inliers or abs(b_f) > max_slope:
        return None
    return float(a_f), float(b_f), inl


@dataclasses.dataclass
class OdometryNoise:
    """Error model of the wheel + IMU odometry (per-episode draws and per-step white noise).

    Defaults: wheel-radius scale error 1 % (1 sigma, per episode), encoder noise 0.05 rad/s per wheel,
    gyro bias 0.003 rad/s (1 sigma, per episode) with a random walk of 1e-4 rad/s/sqrt(s), gyro white
    noise 0.005 rad/s. Over a 3 m window (~3.3 s) this gives centimetre-level and ~0.5 deg drift, of the
    order of a LiDAR-inertial odometry's local drift; the wheels' physical slip adds to it.
    """

    scale_sigma: float = 0.01
    wheel_noise: float = 0.05
    gyro_bias_sigma: float = 0.003
    gyro_bias_walk: float = 1e-4
    gyro_noise: float = 0.005


class Odometry:
    """Planar dead reckoning (x, y, yaw) in an odometry frame fixed at the last reset."""

    def __init__(self, noise: OdometryNoise, rng: np.random.Generator, wheel_radius: float = ROBOT.wheel_radius,
                 dt: float = CONTROL_TIMESTEP):
        self.noise, self.rng, self.r, self.dt = noise, rng, wheel_radius, dt
        self.reset()

    def reset(self):
        n = self.noise
        self.pose = np.zeros(3)
        self.scale = 1.0 + n.scale_sigma * self.rng.standard_normal()
        self.bias = n.gyro_bias_sigma * self.rng.standard_normal()

    def update(self, wheel_speed: np.ndarray, gyro_z: float) -> tuple[float, float]:
        """Integrate one control period; returns (distance, yaw change) of the step."""
        n, dt = self.noise, self.dt
        ws = np.asarray(wheel_speed, float) + n.wheel_noise * self.rng.standard_normal(2)
        v = self.scale * self.r * 0.5 * (ws[0] + ws[1])
        self.bias += n.gyro_bias_walk * math.sqrt(dt) * self.rng.standard_normal()
        w = float(gyro_z) + self.bias + n.gyro_noise * self.rng.standard_normal()
        x, y, yaw = self.pose
        mid = yaw + 0.5 * w * dt
        self.pose = np.array([x + v * dt * math.cos(mid), y + v * dt * math.sin(mid), yaw + w * dt])
        return v * dt, w * dt


class PointWindow:
    """Accumulated plant returns in the odometry frame, cropped to a window around the robot."""

    def __init__(self, x_range: tuple[float, float], y_half: float, voxel: float):
        self.x_range, self.y_half, self.voxel = tuple(x_range), float(y_half), float(voxel)
        self.reset()

    def reset(self):
        self.points = np.zeros((0, 2))

    def to_robot(self, pts: np.ndarray, pose: np.ndarray) -> np.ndarray:
        c, s = math.cos(pose[2]), math.sin(pose[2])
        d = pts - pose[:2]
        return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], 1)

    def add(self, body_xy: np.ndarray, pose: np.ndarray) -> np.ndarray:
        """Add body-frame points [N, 2] seen at odometry ``pose``; returns the window in the robot frame."""
        c, s = math.cos(pose[2]), math.sin(pose[2])
        world = np.stack([pose[0] + c * body_xy[:, 0] - s * body_xy[:, 1],
                          pose[1] + s * body_xy[:, 0] + c * body_xy[:, 1]], 1)
        pts = np.concatenate([world, self.points]) if len(self.points) else world  # newest first
        local = self.to_robot(pts, pose)
        keep = ((local[:, 0] >= self.x_range[0]) & (local[:, 0] <= self.x_range[1])
                & (np.abs(local[:, 1]) <= self.y_half))
        pts, local = pts[keep], local[keep]
        if len(pts):
            _, first = np.unique(np.floor(pts / self.voxel).astype(np.int64), axis=0, return_index=True)
            first.sort()
            pts, local = pts[first], local[first]  # the newest point of each voxel
        self.points = pts
        return local


class RowTracker:
    """Heading and lateral offset from the adjacent row lines in the LiDAR window (see module doc)."""

    def __init__(self, row_spacing: float = 0.75, gate: float = 0.2, ransac: dict[str, Any] | None = None,
                 min_extent: float = 1.0, seed: int = 0, outer_rows: bool = False):
        self.s, self.gate, self.min_extent = float(row_spacing), float(gate), float(min_extent)
        self.outer_rows = bool(outer_rows)
        self.ransac = dict(ransac or {})
        self.rng = np.random.default_rng(seed)
        self.reset()

    def reset(self):
        self.offset, self.heading = 0.0, 0.0  # the protocol (re)starts on the lane centre along the row
        self.fitted = 0

    def predict(self, distance: float, dyaw: float):
        """Propagate the estimate by an odometry increment (lane frame unicycle)."""
        self.offset += distance * math.sin(self.heading + 0.5 * dyaw)
        self.heading += dyaw

    #: lateral position of each row line in the lane frame, in row spacings (y left): the lane's own rows,
    #: then the next ones out
    ROWS = {"left": 0.5, "right": -0.5, "left_outer": 1.5, "right_outer": -1.5}

    def expected_lines(self) -> dict[str, tuple[float, float]]:
        """Predicted (a, b) of ``y = a + b x`` in the robot frame for every row line the tracker may fit."""
        c, b = math.cos(self.heading), -math.tan(self.heading)
        return {k: ((u * self.s - self.offset) / c, b) for k, u in self.ROWS.items()}

    def _fit(self, local: np.ndarray, line: tuple[float, float]) -> np.ndarray | None:
        a0, b0 = line
        near = local[np.abs(local[:, 1] - (a0 + b0 * local[:, 0])) < self.gate]
        fit = ransac_line(near, self.rng, **self.ransac)
        if fit is None:
            return None
        inl = near[fit[2]]
        return inl if np.ptp(inl[:, 0]) >= self.min_extent else None

    def update(self, local: np.ndarray) -> int:
        """Fit the rows in window points [N, 2] (robot frame); updates the estimate; returns rows fitted."""
        lines, fits = self.expected_lines(), {}
        for side in ("left", "right"):
            inl = self._fit(local, lines[side])
            if inl is None and self.outer_rows:
                side = f"{side}_outer"
                inl = self._fit(local, lines[side])
            if inl is not None:
                fits[side] = inl
        self.fitted = len(fits)
        if not fits:
            return 0
        # least squares with one slope shared by the fitted rows, one intercept per row
        sides = list(fits)
        X = np.concatenate([fits[k][:, 0] for k in sides])
        Y = np.concatenate([fits[k][:, 1] for k in sides])
        A = np.zeros((len(X), len(sides) + 1))
        A[:, 0] = X
        start = 0
        for j, k in enumerate(sides):
            A[start:start + len(fits[k]), j + 1] = 1.0
            start += len(fits[k])
        sol, *_ = np.linalg.lstsq(A, Y, rcond=None)
        heading = -math.atan(sol[0])
        c = math.cos(heading)
        offsets = [self.ROWS[k] * self.s - sol[j + 1] * c for j, k in enumerate(sides)]
        self.heading, self.offset = heading, float(np.mean(offsets))
        return self.fitted


class CrowPolicy(nn.Module):
    """lidar, wheel speeds, gyro, orientation (roll/pitch only), prev_action, is_init -> action."""

    def __init__(self, cfg: dict[str, Any], spec: LidarSpec = DEFAULT_SPEC):
        super().__init__()
        self.cfg, self.spec = cfg, spec
        self.dirs = lidar_directions(spec)
        self.seed = int(cfg["seed"])
        self._episodes, self._run = 0, 0
        w = cfg["window"]
        self.window = PointWindow((w["x_min"], w["x_min"] + w["length"]), w["width"] / 2, w["voxel"])
        self.tracker = RowTracker(cfg["row_spacing"], cfg["gate"], cfg["ransac"], cfg["min_extent"], seed=self.seed,
                                  outer_rows=cfg["outer_rows"])
        self.noise = OdometryNoise(**cfg["odometry_noise"])
        self.rng = np.random.default_rng(self.seed)
        self.odom = Odometry(self.noise, self.rng)
        self.controller = TrackingMPC(v_target=cfg["v_target"], **cfg["controller"])

    def start_run(self, seed: int):
        """A new run from ``seed``: the episode count restarts, so the run's noise depends on its seed alone."""
        self._episodes, self._run = 0, int(seed)
        self.reset()

    def reset(self):
        # a fresh, reproducible noise stream per episode of a run (collision resets included)
        self.rng = np.random.default_rng([self.seed, self._run, self._episodes])
        self.tracker.rng = np.random.default_rng([self.seed, self._run, self._episodes, 1])
        self._episodes += 1
        self.odom.rng = self.rng
        self.odom.reset()
        self.window.reset()
        self.tracker.reset()
        self.controller.reset()
        self._first = True

    def forward(self, lidar, wheel_speed, gyro, orientation, prev_action, is_init):
        if lidar.dim() != 2:
            raise ValueError(f"CrowPolicy drives one env (lidar [layers, azimuths]); got {tuple(lidar.shape)}")
        if bool(is_init.reshape(-1)[0]) or not hasattr(self, "_first"):
            self.reset()
        if not self._first:  # integrate the period since the last call
            dist, dyaw = self.odom.update(wheel_speed.cpu().numpy(), float(gyro[2]))
            self.tracker.predict(dist, dyaw)
        self._first = False
        ranges = lidar.cpu().numpy().astype(float)
        ranges = ranges + self.cfg["range_noise"] * self.rng.standard_normal(ranges.shape)
        roll, pitch = quat_roll_pitch(orientation.cpu().numpy().astype(float))
        pts = lidar_points(ranges, self.spec, roll, pitch, min_height=self.cfg["min_height"], dirs=self.dirs)
        local = self.window.add(pts[:, :2], self.odom.pose)
        fitted = self.tracker.update(local)
        action = self.controller(self.tracker.offset, self.tracker.heading, prev_action)
        return (action.to(prev_action.dtype), torch.tensor(self.tracker.offset, dtype=torch.float32),
                torch.tensor(self.tracker.heading, dtype=torch.float32), torch.tensor(fitted))


def crow_policy(**options: Any) -> TensorDictModule:
    """G3 CROW-style LiDAR row tracking (``baselines/config/crow.yaml``)."""
    cfg = load_config("crow", **options)
    return TensorDictModule(CrowPolicy(cfg),
                            in_keys=["lidar", ("sensors", "wheel_speed"), ("sensors", "gyro"),
                                     ("sensors", "orientation"), "prev_action", "is_init"],
                            out_keys=OUT_KEYS)
