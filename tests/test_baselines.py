"""Baselines G1-G3: known answers for the geometry, the line fits, the controllers, and straight-row drives."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from lecrop_torchrl.baselines.common import load_config
from lecrop_torchrl.baselines.cropfollow import KeypointReference, cfpp_policy, cfpp_sampling_policy
from lecrop_torchrl.baselines.crow import (
    Odometry,
    OdometryNoise,
    PointWindow,
    RowTracker,
    crow_policy,
    lidar_directions,
    lidar_points,
    ransac_line,
)
from lecrop_torchrl.baselines.unicycle import MPPITracker, TrackingMPC, rollout
from lecrop_torchrl.envs.lidar import LidarSpec
from lecrop_torchrl.geometry.keypoints import keypoints_from_pose
from lecrop_torchrl.perception.analytic import HEATMAP_SHAPE, IMAGE_TO_HEATMAP

torch.set_num_threads(1)
SPACING = 0.75


def synthetic_heatmap(keypoints: np.ndarray, sigma: float = 1.2, floor: float = 0.02) -> np.ndarray:
    """Heatmap [3,56,80] with one Gaussian per channel at the image-pixel keypoints, plus a uniform floor."""
    rows = np.arange(HEATMAP_SHAPE[1]) + 0.5
    cols = np.arange(HEATMAP_SHAPE[2]) + 0.5
    out = np.zeros(HEATMAP_SHAPE, np.float32)
    for c, (u, v) in enumerate(np.asarray(keypoints) / IMAGE_TO_HEATMAP):
        g = np.exp(-((rows[:, None] - v) ** 2 + (cols[None, :] - u) ** 2) / (2 * sigma**2))
        g = (1 - floor) * g / g.sum() + floor / g.size
        out[c] = g / g.sum()
    return out


# -- G1/G2 reference: keypoints -> heading/offset ---------------------------------------------------------
@pytest.mark.parametrize("offset,heading_deg", [(0.0, 0.0), (0.08, 0.0), (-0.1, 3.0), (0.05, -5.0), (-0.03, 6.0)])
def test_keypoint_reference_recovers_pose(offset, heading_deg):
    kp = keypoints_from_pose(offset, math.radians(heading_deg), SPACING)
    heading, est, ok = KeypointReference(row_spacing=SPACING).measure(synthetic_heatmap(kp))
    assert ok
    # argmax quantises to 4 image pixels: ~1 cm and ~1 deg here
    assert est == pytest.approx(offset, abs=0.025)
    assert math.degrees(heading) == pytest.approx(heading_deg, abs=1.2)


def test_keypoint_reference_follows_a_displaced_left_mode():
    """A left channel whose mode moved outward (toward the row beyond, as in a gap) biases the averaged estimate."""
    from lecrop_torchrl.geometry.camera import CameraModel
    from lecrop_torchrl.geometry.keypoints import row_keypoints

    cam = CameraModel()
    kp = row_keypoints(cam.position(0.0, 0.0), cam.rotation(0.0), np.array([SPACING / 2, -SPACING / 2, 0.5]), cam)
    assert 0 <= kp[3, 0] < cam.width
    shifted = np.stack([kp[0], kp[3], kp[2]])  # left mode on a line 0.125 m further left
    _, est, ok = KeypointReference(row_spacing=SPACING).measure(synthetic_heatmap(shifted))
    _, left_only, _ = KeypointReference(row_spacing=SPACING, use="left").measure(synthetic_heatmap(shifted))
    assert ok
    assert left_only == pytest.approx(-0.125, abs=0.02)  # the robot believes it is 0.125 m right
    assert est == pytest.approx(-0.0625, abs=0.015)  # averaged with the (correct) right row


def test_keypoint_reference_smoothing_and_rejection():
    ref = KeypointReference(row_spacing=SPACING, smoothing=0.5, max_offset=0.3, max_heading_deg=20.0)
    hm = synthetic_heatmap(keypoints_from_pose(0.1, 0.0, SPACING))
    _, o1, _ = ref(hm)
    assert o1 == pytest.approx(0.05, abs=0.015)  # half way from the reset value 0
    _, o2, _ = ref(hm)
    assert o2 == pytest.approx(0.075, abs=0.015)
    kp = keypoints_from_pose(0.1, 0.0, SPACING)
    kp[0, 0] = 310.0  # the VP at the right edge: a ~43 deg heading, beyond max_heading_deg
    bad = synthetic_heatmap(kp)
    _, o3, ok = ref(bad)
    assert not ok and o3 == o2  # rejected: previous reference kept


# -- model and controllers ---------------------------------------------------------------------------------
def test_rollout_matches_the_env_filter_and_unicycle():
    acts = torch.tensor([[1.0, 1.0]] * 40)
    traj = rollout(torch.tensor(0.0), torch.tensor(0.0), torch.tensor([-1.0, 0.0]), acts)
    # the filter converges to the command: v -> 1.0 m/s, omega -> 0.9 rad/s; first step 0.3 of the way
    assert traj["v"][0].item() == pytest.approx(0.1 + 0.3 * 0.9, abs=1e-6)
    assert traj["w"][0].item() == pytest.approx(0.3 * 0.9, abs=1e-6)
    assert traj["w"][-1].item() == pytest.approx(0.9, abs=1e-4)
    assert traj["psi"][-1].item() == pytest.approx(0.05 * traj["w"].sum().item(), abs=1e-5)


def test_mpc_jacobian_is_exact():
    m = TrackingMPC(horizon=12)
    u = (torch.randn(12, generator=torch.Generator().manual_seed(0)) * 0.5).clamp(-0.9, 0.9)
    args = torch.tensor(0.1), torch.tensor(0.2), torch.tensor([0.7, 0.3])
    r, J = m._residuals(u, *args)
    J_auto = torch.func.jacrev(lambda x: m._residuals(x, *args)[0])(u)
    torch.testing.assert_close(J, J_auto, atol=1e-6, rtol=1e-5)


@pytest.mark.parametrize("ctrl", [TrackingMPC, MPPITracker])
def test_controllers_converge_on_the_model(ctrl):
    """Closed loop on the unicycle model: from 0.2 m left and 10 deg off, back to the centre line."""
    c = ctrl()
    y, psi, af = torch.tensor(0.2), torch.tensor(math.radians(10)), torch.tensor([0.78, 0.0])
    first = None
    for _ in range(120):
        a = c(float(y), float(psi), af)
        first = a if first is None else first
        t = rollout(y, psi, af, a[None])
        y, psi, af = t["y"][0], t["psi"][0], t["af"][0]
    assert first[1] < 0  # turns right first
    assert abs(float(y)) < 0.03 and abs(float(psi)) < math.radians(2)
    v = 0.1 + (float(af[0]) + 1) * 0.45
    assert v == pytest.approx(0.9, abs=0.05)


def test_mppi_is_seeded():
    a = [MPPITracker(seed=3)(0.1, 0.05, torch.tensor([0.78, 0.0])) for _ in range(2)]
    torch.testing.assert_close(a[0], a[1])


# -- G3: LiDAR geometry, RANSAC, odometry, row tracker --------------------------------------------------
def test_lidar_points_geometry_and_ground_filter():
    spec = LidarSpec()
    dirs = lidar_directions(spec)
    assert dirs.shape == (spec.layers, spec.azimuths, 3)
    ranges = np.full((spec.layers, spec.azimuths), spec.max_range, np.float32)
    top, az0 = spec.layers - 1, spec.azimuths // 2  # azimuth 0 (straight ahead) is the middle column
    ranges[top, az0] = 2.0  # an upward ray: a plant return
    ranges[0, az0] = 1.0  # the lowest ray at 1 m: 0.36 - sin(7 deg) = 0.24 m above the body origin
    pts = lidar_points(ranges, spec, body_height=0.09, min_height=0.1)
    el = math.radians(spec.elevation_deg[1])
    expect = np.array(spec.mount) + 2.0 * np.array([math.cos(el), 0.0, math.sin(el)])
    assert len(pts) == 2
    np.testing.assert_allclose(pts[np.argmax(pts[:, 2])], expect, atol=1e-6)
    ranges[0, az0] = 3.2  # now it reaches the ground (z ~ -0.03 in the body frame): dropped
    assert len(lidar_points(ranges, spec, body_height=0.09, min_height=0.1)) == 1


def test_lidar_directions_match_the_env():
    from lecrop_torchrl.envs.crop_row import make_environment

    env = make_environment("tasks/train_cylinders.yaml", lidar=True, seed=0, max_steps=5)
    np.testing.assert_allclose(env.task._lidar.local_dirs, lidar_directions(env.task._lidar.spec).reshape(-1, 3),
                               atol=1e-12)


def test_ransac_line_with_outliers():
    rng = np.random.default_rng(0)
    x = rng.uniform(-1.5, 1.5, 200)
    line = np.stack([x, 0.4 - 0.1 * x + rng.normal(0, 0.01, 200)], 1)
    outliers = rng.uniform([-1.5, -1.5], [1.5, 1.5], (120, 2))
    pts = rng.permutation(np.concatenate([line, outliers]))
    a, b, inl = ransac_line(pts, np.random.default_rng(1), threshold=0.04)
    assert a == pytest.approx(0.4, abs=0.01) and b == pytest.approx(-0.1, abs=0.01)
    resid = np.abs(pts[:, 1] - (0.4 - 0.1 * pts[:, 0]))
    assert inl.sum() >= 195 and (resid[inl] < 0.05).all()
    # no line: too few points, or slopes beyond max_slope
    assert ransac_line(pts[:5], np.random.default_rng(1)) is None
    steep = np.stack([0.01 * np.arange(50), 0.05 * np.arange(50)], 1)
    assert ransac_line(steep, np.random.default_rng(1), max_slope=0.6) is None


def _row_points(offset, heading, rows=(0.375, -0.375, 1.125, -1.125), gap_left=False, rng=None, n=60):
    """Plant returns in the robot frame for a robot at (offset, heading) in the lane."""
    rng = rng or np.random.default_rng(0)
    pts = []
    for y in rows:
        if gap_left and y == 0.375:
            continue
        X = rng.uniform(-2.0, 2.0, n)
        pts.append(np.stack([X, y + rng.normal(0, 0.015, n)], 1))
    p = np.concatenate(pts) - [0.0, offset]
    c, s = math.cos(heading), math.sin(heading)
    local = np.stack([c * p[:, 0] + s * p[:, 1], -s * p[:, 0] + c * p[:, 1]], 1)
    return local[(np.abs(local[:, 0]) <= 1.5) & (np.abs(local[:, 1]) <= 1.5)]


@pytest.mark.parametrize("gap_left", [False, True])
@pytest.mark.parametrize("offset,heading_deg", [(0.0, 0.0), (0.1, -4.0), (-0.12, 6.0)])
def test_row_tracker_recovers_pose(offset, heading_deg, gap_left):
    tr = RowTracker(SPACING, gate=0.2, ransac={"threshold": 0.05}, min_extent=1.0, seed=0)
    tr.offset, tr.heading = offset * 0.5, math.radians(heading_deg) * 0.5  # a rough prior
    fitted = tr.update(_row_points(offset, math.radians(heading_deg), gap_left=gap_left))
    assert fitted == (1 if gap_left else 2)  # the outer left row is not taken for the missing left row
    assert tr.offset == pytest.approx(offset, abs=0.015)
    assert math.degrees(tr.heading) == pytest.approx(heading_deg, abs=0.6)


@pytest.mark.parametrize("offset,heading_deg", [(0.0, 0.0), (0.1, -4.0), (-0.12, 6.0)])
def test_row_tracker_falls_back_to_the_next_rows_out(offset, heading_deg):
    # both of the lane's own rows gone (a one-sided gap with the opposite row thinned away): only the rows 1.125 m
    # out remain in the 3 x 3 m window
    pts = _row_points(offset, math.radians(heading_deg), rows=(1.125, -1.125))
    trackers = {}
    for outer in (False, True):
        tr = RowTracker(SPACING, gate=0.2, ransac={"threshold": 0.05}, min_extent=1.0, seed=0, outer_rows=outer)
        tr.offset, tr.heading = offset * 0.5, math.radians(heading_deg) * 0.5
        trackers[outer] = (tr, tr.update(pts))
    (plain, n_plain), (tr, n) = trackers[False], trackers[True]
    assert n_plain == 0 and plain.offset == pytest.approx(offset * 0.5)  # the prediction kept
    assert n == 2
    assert tr.offset == pytest.approx(offset, abs=0.015)
    assert math.degrees(tr.heading) == pytest.approx(heading_deg, abs=0.6)


@pytest.mark.parametrize("gap_left", [False, True])
def test_row_tracker_outer_rows_change_nothing_where_the_lane_rows_are_seen(gap_left):
    # a one-sided gap: the left side falls back to the row beyond the gap, which agrees with the right row
    pts = _row_points(0.08, math.radians(3.0), gap_left=gap_left)
    est = []
    for outer in (False, True):
        tr = RowTracker(SPACING, gate=0.2, ransac={"threshold": 0.05}, seed=0, outer_rows=outer)
        tr.offset, tr.heading = 0.04, math.radians(1.5)
        est.append((tr.update(pts), tr.offset, tr.heading))
    if not gap_left:
        assert est[0] == est[1]  # bit for bit: the next rows out are never looked at
    else:
        assert (est[0][0], est[1][0]) == (1, 2)
        assert est[1][1] == pytest.approx(0.08, abs=0.015) and math.degrees(est[1][2]) == pytest.approx(3.0, abs=0.6)


def test_row_tracker_keeps_the_prediction_without_rows():
    tr = RowTracker(SPACING)
    tr.offset, tr.heading = 0.05, 0.1
    tr.predict(1.0, 0.0)
    assert tr.update(np.zeros((0, 2))) == 0
    assert tr.offset == pytest.approx(0.05 + math.sin(0.1)) and tr.heading == pytest.approx(0.1)


def test_odometry_integrates_an_arc_and_drifts_reproducibly():
    zero = OdometryNoise(0, 0, 0, 0, 0)
    odo = Odometry(zero, np.random.default_rng(0), wheel_radius=0.1, dt=0.05)
    for _ in range(100):  # 5 s at v = 0.5 m/s, yaw rate 0.2 rad/s: a 2.5 m radius arc through 1 rad
        odo.update(np.array([5.0, 5.0]), 0.2)
    R = 2.5
    np.testing.assert_allclose(odo.pose, [R * math.sin(1.0), R * (1 - math.cos(1.0)), 1.0], atol=1e-4)
    poses = []
    for _ in range(2):
        o = Odometry(OdometryNoise(), np.random.default_rng(7))
        for _ in range(200):
            o.update(np.array([10.0, 10.0]), 0.0)
        poses.append(o.pose)
    np.testing.assert_array_equal(poses[0], poses[1])
    assert 0.0 < abs(poses[0][2]) < 0.1 and abs(poses[0][0] - 9.0) < 0.5  # drifted, but not wildly


def test_point_window_crops_and_downsamples():
    w = PointWindow((-1.5, 1.5), 1.5, voxel=0.05)
    pts = np.array([[1.0, 0.4], [1.01, 0.41], [2.0, 0.4], [0.0, -1.6]])
    local = w.add(pts, np.zeros(3))
    assert len(local) == 1  # duplicate voxel merged, out-of-window points dropped
    local = w.add(np.zeros((0, 2)), np.array([1.0, 0.0, 0.0]))  # robot moved 1 m forward
    np.testing.assert_allclose(local, [[0.0, 0.4]], atol=1e-12)


# -- configs and registry ----------------------------------------------------------------------------------
def test_configs_load_and_reject_unknown_keys():
    cfg = load_config("cfpp", controller={"horizon": 10})
    assert cfg["controller"]["horizon"] == 10 and cfg["v_target"] == 0.9
    with pytest.raises(KeyError, match="cfpp.yaml.*horizn"):
        load_config("cfpp", controller={"horizn": 10})
    for name in ("cfpp_sampling", "crow"):
        load_config(name)


def test_registry_and_no_ground_truth_inputs():
    from lecrop_torchrl.baselines.common import default_visual_perception
    from lecrop_torchrl.evaluation.methods import METHODS, make_policy

    for name in ("cfpp", "cfpp_sampling", "crow"):
        policy, spec = make_policy(name)
        assert not any(isinstance(k, tuple) and k[0] == "info" for k in policy.in_keys), name
        assert "action" in policy.out_keys
    assert METHODS["cfpp"].perception == default_visual_perception()
    assert METHODS["crow"].lidar and METHODS["crow"].perception == "none"


# -- each controller drives a centred straight row ---------------------------------------------------------
STRAIGHT = dict(random_gaps={"per_100m": 0}, missing_plant_prob=0.0,
                start={"lane": "center", "offset": 0.0, "heading": 0.0}, row_length=12.0)


@pytest.mark.slow
@pytest.mark.parametrize("factory,perception,lidar", [(cfpp_policy, "analytic", False),
                                                      (cfpp_sampling_policy, "analytic", False),
                                                      (crow_policy, "none", True)])
def test_drives_a_centred_straight_row(factory, perception, lidar):
    from lecrop_torchrl.envs import make_env
    from lecrop_torchrl.evaluation.field_protocol import run_field_protocol

    env = make_env("tasks/train_cylinders.yaml", perception=perception, lidar=lidar, seed=0, max_steps=None, **STRAIGHT)
    policy = factory()
    trace = []
    r = run_field_protocol(env, policy, on_step=lambda td: trace.append(
        (float(td["next", "info", "offset"]), float(td["baseline", "offset"]))))
    assert r.completed and r.collisions == 0
    assert r.distance > 11.0
    off = np.array(trace)
    assert np.abs(off[:, 0]).max() < 0.15
    assert np.sqrt(np.mean((off[:, 1] - off[:, 0]) ** 2)) < 0.05  # the estimate tracks the truth
