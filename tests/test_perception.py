"""Keypoint geometry (known answers, round trip) and the analytic heatmap's response to gaps."""

import math

import numpy as np
import pytest
from conftest import TASKS

from lecrop_torchrl.envs import make_env
from lecrop_torchrl.geometry.camera import CameraModel
from lecrop_torchrl.geometry.keypoints import keypoints_from_pose, pose_from_keypoints
from lecrop_torchrl.perception.analytic import HEATMAP_SHAPE, heatmap_argmax, render_heatmap, spatial_entropy

CAM = CameraModel()


def test_centred_pose_known_answer():
    kp = keypoints_from_pose(0.0, 0.0, 0.75)
    assert kp[0, 0] == pytest.approx(CAM.width / 2)  # VP on the centre column
    assert kp[0, 1] == pytest.approx(CAM.height / 2 - CAM.focal * math.tan(math.radians(CAM.pitch_deg)))
    assert kp[1, 0] + kp[2, 0] == pytest.approx(CAM.width)  # left and right intercepts mirror each other
    assert kp[1, 1] == kp[2, 1] == CAM.bottom_v


def test_heading_moves_vp_by_the_pinhole_formula():
    psi = math.radians(8)
    kp = keypoints_from_pose(0.0, psi, 0.75)
    expected = CAM.width / 2 + CAM.focal * math.tan(psi) / math.cos(math.radians(CAM.pitch_deg))
    assert kp[0, 0] == pytest.approx(expected, abs=1e-6)


@pytest.mark.parametrize("offset", [-0.15, -0.05, 0.0, 0.08, 0.2])
@pytest.mark.parametrize("heading_deg", [-15.0, -4.0, 0.0, 3.0, 12.0])
def test_round_trip_pose_keypoints_pose(offset, heading_deg):
    kp = keypoints_from_pose(offset, math.radians(heading_deg), 0.75)
    for use in ("both", "left", "right"):
        heading, off = pose_from_keypoints(kp, 0.75, use=use)
        assert math.degrees(heading) == pytest.approx(heading_deg, abs=0.5)
        assert off == pytest.approx(offset, abs=0.01)


@pytest.mark.parametrize("offset", [-0.1, 0.0, 0.1])
def test_intercepts_held_centred_read_a_turn_as_an_opposite_offset(offset):
    """Row intercepts stuck where a centred robot sees them, and a VP that turns: the geometry reads the heading
    right and an offset of -0.71 m per rad of heading, whatever the true offset (CF++ in a gap with no near rows)."""
    for heading_deg in (-10.0, 5.0):
        kp = keypoints_from_pose(0.0, 0.0, 0.75).copy()
        kp[0] = keypoints_from_pose(offset, math.radians(heading_deg), 0.75)[0]  # the VP alone sees the pose
        heading, read = pose_from_keypoints(kp, 0.75)
        assert math.degrees(heading) == pytest.approx(heading_deg, abs=0.1)
        assert read == pytest.approx(-0.71 * math.radians(heading_deg), abs=0.005)


def test_env_keypoints_match_the_geometry_module():
    env = make_env(TASKS / "train_cylinders.yaml", perception="none", terrain={"roughness": 0.0, "bump_height": 0.0})
    td = env.reset(spawn_x=5.0)
    kp = td["info", "keypoints"].numpy()
    expected = keypoints_from_pose(0.0, 0.0, 0.75)
    # the resting body sits a few mm off the nominal mount height: allow a pixel
    assert np.abs(kp - expected).max() < 1.5


def _row_stats(env, along):
    td = env.reset(spawn_x=along)
    h = td["heatmap"].numpy()
    err = np.linalg.norm(heatmap_argmax(h) - td["info", "keypoints"].numpy(), axis=-1)
    return spatial_entropy(h), err, td


def test_heatmap_is_a_distribution():
    rng = np.random.default_rng(0)
    h = render_heatmap(keypoints_from_pose(0, 0, 0.75), np.zeros((2, 2)), np.ones(3), 0.0, rng)
    assert h.shape == HEATMAP_SHAPE and h.dtype == np.float32
    assert np.allclose(h.sum(axis=(1, 2)), 1.0, atol=1e-5)
    assert (h > 0).all()


def test_gap_makes_the_left_channel_diffuse_and_displaced():
    """With the surrogate calibrated to the backbone (docs/perception.md) the gap effect is moderate, as the
    backbone's own: measured +0.29 nats on the left channel, its mode a little farther off."""
    env = make_env(TASKS / "gap_row_clean.yaml", occluders={"density": 0.0, "size": 0.15}, degraded=[])
    full = [_row_stats(env, x) for x in (2.0, 2.5, 3.0, 3.5, 16.5, 17.0, 17.5, 18.0)]
    gap = [_row_stats(env, x) for x in (8.0, 8.5, 9.5, 10.0, 11.0, 11.5, 12.0, 12.5)]
    assert all(bool(td["info", "in_gap"][0]) for *_, td in gap)
    ent_full = np.mean([e for e, _, _ in full], axis=0)
    ent_gap = np.mean([e for e, _, _ in gap], axis=0)
    err_full = np.mean([k for _, k, _ in full], axis=0)
    err_gap = np.mean([k for _, k, _ in gap], axis=0)
    assert ent_gap[1] > ent_full[1] + 0.15  # left channel spreads out in the gap
    assert err_gap[1] > err_full[1]  # ... and its mode moves away from the true keypoint
    assert abs(ent_gap[2] - ent_full[2]) < 0.3  # right channel unchanged
    assert err_gap[2] < 12.0 and err_full[2] < 12.0


def _synthetic_frames(n: int = 72, seed: int = 0) -> dict:
    """Ground truth of ``n`` frames: a third full rows, a third with a gap on the left, a third occluded."""
    rng = np.random.default_rng(seed)
    kp = np.stack([keypoints_from_pose(rng.uniform(-0.1, 0.1), math.radians(rng.uniform(-8, 8)), 0.75)
                   for _ in range(n)])
    vis = np.ones((n, 3))
    occ = np.zeros(n)
    third = n // 3
    vis[third:2 * third, 1] = rng.uniform(0.0, 0.3, third)
    occ[2 * third:] = rng.uniform(0.4, 0.8, n - 2 * third)
    return {"keypoints": kp, "visibility": vis, "occlusion": occ}


def test_calibration_recovers_a_known_surrogate():
    """Known answer: 'backbone' heatmaps drawn from the surrogate itself with other parameters (same noise
    draws, so the target is an exact optimum); one round of grid search + a short Powell refinement must
    bring every condition's median entropy and keypoint error close to it (within 30 %; the recipe's four
    rounds and 600 evaluations aim at 25 %), starting from the defaults that are far off."""
    from lecrop_torchrl.perception.analytic import SurrogateParams
    from lecrop_torchrl.perception.calibration import (
        _log_ratios,
        calibrate,
        condition_stats,
        surrogate_heatmaps,
    )

    data = _synthetic_frames(120)
    target = SurrogateParams(sigma_sharp=2.4, sigma_gain=0.5, jitter=1.0, vp_jitter=0.2, jitter_gain=1.0,
                             vp_jitter_gain=0.0, occlusion_weight=0.4, diffuse_weight=0.0, floor=0.02)
    reference = surrogate_heatmaps(data, target)
    ref = condition_stats(reference, data)
    assert set(ref) == {"full", "gap", "occlusion"}
    start = SurrogateParams()
    before = np.abs(_log_ratios(condition_stats(surrogate_heatmaps(data, start), data), ref)).max()
    params, _ = calibrate(reference, data, rounds=1, start=start, refine_evals=60)
    after = np.abs(_log_ratios(condition_stats(surrogate_heatmaps(data, params), data), ref)).max()
    assert before > 2 * np.log(1.25)  # the defaults are far outside the goal ...
    assert after < np.log(1.3)  # ... the calibrated surrogate close to it
