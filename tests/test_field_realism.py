"""Field realism: canopy, irregular planting, ground cover, furrows and ruts, light and exposure.

Physics and geometry facts with known answers: leaves are soft and stalks are not, a drifting row's ground truth is
measured from its local centre line, the LiDAR sees leaves and weeds but not sun flecks, furrows and ruts have
their depths, missing plants come in runs of the asked mean length, the auto-exposure converges to its target.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from conftest import TASKS
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from torchrl.envs.utils import step_mdp

from lecrop_torchrl.envs import ScenarioError, load_scenario, make_env
from lecrop_torchrl.envs.exposure import AutoExposure
from lecrop_torchrl.envs.field import _clustered_keep, generate_field
from lecrop_torchrl.envs.terrain import (
    FWHM_PER_SIGMA,
    RUT_HALF_TRACK,
    RUT_WIDTH,
    ground_height,
    terrain_extent,
    terrain_heights,
    tyre_tracks,
)
from lecrop_torchrl.perception.analytic import spatial_entropy
from lecrop_torchrl.robot import ROBOT

FIELD = TASKS / "field_flowering_clean.yaml"
REALISM = {
    "canopy": {"closure": 1.0},
    "planting": {"drift_amplitude": 0.2, "drift_wavelength": 15.0, "lean_deg": 10.0, "lodged_prob": 0.05,
                 "double_prob": 0.1, "missing_cluster": 4.0},
    "ground_cover": {"weeds_per_m2": 3.0, "residue_per_m2": 2.0},
    "light": {"ambient": 0.25, "diffuse": 0.35, "flecks_per_m2": 2.0, "exposure_target": 0.4},
    "terrain": {"furrow_depth": 0.04, "rut_depth": 0.02},
}


@pytest.mark.parametrize("field,value,message", [
    ("canopy", {"closure": 2.0}, "canopy.closure"),
    ("canopy", {"leaves_per_plant": 0}, "canopy.leaves_per_plant"),
    ("canopy", {"height": [1.5, 0.5]}, "canopy.height"),
    ("canopy", {"leaf_size": 1.0}, "canopy.leaf_size"),
    ("planting", {"drift_amplitude": 0.5}, "planting.drift_amplitude"),
    ("planting", {"drift_wavelength": 1.0}, "planting.drift_wavelength"),
    ("planting", {"lean_deg": 40.0}, "planting.lean_deg"),
    ("planting", {"lodged_prob": -0.1}, "planting.lodged_prob"),
    ("planting", {"missing_cluster": 0.5}, "planting.missing_cluster"),
    ("ground_cover", {"weeds_per_m2": "many"}, "ground_cover.weeds_per_m2"),
    ("ground_cover", {"weed_height": [0.0, 0.2]}, "ground_cover.weed_height"),
    ("terrain", {"furrow_depth": 0.3}, "terrain.furrow_depth"),
    ("terrain", {"rut_depth": -0.01}, "terrain.rut_depth"),
    ("terrain", {"track_width": 0.1}, "terrain.track_width"),
    ("terrain", {"track_offset": 0.5}, "terrain.track_offset"),
    ("light", {"exposure_target": 1.0}, "light.exposure_target"),
    ("light", {"sun_elevation_deg": 0.0}, "light.sun_elevation_deg"),
    ("light", {"fog": 0.3}, "light.fog"),
    ("light", {"gap_sun_per_m2": 50.0}, "light.gap_sun_per_m2"),
])
def test_bad_realism_values_name_the_file_and_field(field, value, message):
    with pytest.raises(ScenarioError, match=rf"field_flowering_clean\.yaml: field '{message}'"):
        load_scenario(FIELD, **{field: value})


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(closure=st.floats(0.0, 1.5), drift=st.floats(0.0, 0.3), wavelength=st.floats(5.0, 100.0),
       lean=st.floats(0.0, 25.0), lodged=st.floats(0.0, 0.3), double=st.floats(0.0, 0.5),
       cluster=st.floats(1.0, 20.0), weeds=st.floats(0.0, 5.0), furrow=st.floats(0.0, 0.1),
       flecks=st.floats(0.0, 5.0), target=st.floats(0.0, 0.9), stage=st.sampled_from(["flowering", "harvested"]),
       gap_sun=st.floats(0.0, 40.0))
def test_valid_random_realism_builds_and_steps(closure, drift, wavelength, lean, lodged, double, cluster, weeds,
                                               furrow, flecks, target, stage, gap_sun):
    env = make_env(FIELD, perception="none", pixels=True, lidar=True, seed=1, row_length=8.0, stage=stage,
                   gaps=[{"row": "left", "start": 1.0, "end": 6.0}],
                   canopy={"closure": closure}, ground_cover={"weeds_per_m2": weeds, "residue_per_m2": weeds / 2},
                   planting={"drift_amplitude": drift, "drift_wavelength": wavelength, "lean_deg": lean,
                             "lodged_prob": lodged, "double_prob": double, "missing_cluster": cluster},
                   terrain={"furrow_depth": furrow},
                   light={"flecks_per_m2": flecks, "exposure_target": target, "gap_sun_per_m2": gap_sun})
    td = env.rollout(3, break_when_any_done=False)
    assert td["pixels"].shape == (3, 224, 320, 3) and torch.isfinite(td["next", "info", "offset"]).all()
    assert torch.isfinite(td["lidar"]).all()


def _env(**overrides):
    return make_env(FIELD, perception="none", pixels=True, seed=0, max_steps=None, row_length=30.0, **overrides)


def test_a_leaf_across_the_robot_is_no_collision_and_a_stalk_is():
    env = _env(canopy={"closure": 1.5})
    td = env.reset(spawn_x=10.0)
    physics, streamer = env.base_env.physics, env.base_env.task._streamer
    model = physics.model
    leaf, plant = streamer.canopy_ids[0], streamer.plant_ids[0]

    def step(td):
        td = env.step(td.set("action", torch.tensor([-1.0, 0.0])))  # crawl straight: 0.1 m/s
        return step_mdp(td, keep_other=True), td["next", "info", "collision_kind"]

    for _ in range(12):  # past the grace steps, a canopy leaf right through the chassis at every step
        model.geom_pos[leaf] = physics.named.data.geom_xpos["chassis"]
        td, kind = step(td)
        contacts = {int(physics.data.contact.geom1[i]) for i in range(physics.data.ncon)} | {
            int(physics.data.contact.geom2[i]) for i in range(physics.data.ncon)}
        assert leaf not in contacts
    assert int(kind) == 0
    model.geom_pos[plant] = physics.named.data.geom_xpos["chassis"] + np.array([0.1, 0.0, 0.2])  # a stalk through it
    _, kind = step(td)
    assert int(kind) == 1  # "plant"


def _project_world(physics, points):
    """Pixels of world points through the front camera's actual pose (MuJoCo: x right, y up, looking along -z)."""
    cam = ROBOT.camera
    pos = physics.named.data.cam_xpos["front"]
    mat = physics.named.data.cam_xmat["front"].reshape(3, 3)
    rel = (np.asarray(points) - pos) @ mat  # camera-frame coordinates
    depth = -rel[:, 2]
    return np.stack([cam.width / 2 + cam.focal * rel[:, 0] / depth, cam.height / 2 - cam.focal * rel[:, 1] / depth], 1)


def _distance_to_line(points, a, b):
    d = (b - a) / np.linalg.norm(b - a)
    rel = points - a
    return np.abs(rel[:, 0] * d[1] - rel[:, 1] * d[0])


@pytest.mark.parametrize("direction", [1, -1])
def test_a_drifting_rows_ground_truth_is_measured_from_its_local_centre_line(direction):
    """Spawned on the local centre line of wandering rows, heading along it, the offset and heading error are zero;
    10 cm to the left the offset is 10 cm. The keypoint labels are lines through where the near rows' stalks
    actually stand in the image (projected with the camera's own pose, not through the lane frame)."""
    env = make_env(FIELD, perception="none", seed=0, max_steps=None, direction=direction, lateral_jitter=0.0,
                   planting={"drift_amplitude": 0.25, "drift_wavelength": 30.0},
                   terrain={"roughness": 0.0, "bump_height": 0.0})
    env.reset()
    task, physics = env.base_env.task, env.base_env.physics
    field = task.field
    assert not field.drift.straight and np.abs(field.drift.slope(np.linspace(0, 74, 400))).max() > 0.03
    for x in (8.0, 19.0, 31.0, 47.0):
        info = env.reset(spawn_x=x)["info"]
        assert abs(float(info["offset"])) < 1e-3 and abs(float(info["heading_error"])) < 1e-3
        kp = info["keypoints"].numpy()
        cam_x = physics.named.data.cam_xpos["front"][0]
        left_row, right_row = (task.lane + 1, task.lane) if direction > 0 else (task.lane, task.lane + 1)
        for row, k in ((left_row, 1), (right_row, 2)):
            ahead = (field.row == row) & ((field.x - cam_x) * direction > 1.0) & ((field.x - cam_x) * direction < 4.0)
            pts = np.stack([field.x[ahead], field.y[ahead], field.ground[ahead]], 1)
            assert _distance_to_line(_project_world(physics, pts), kp[0], kp[k]).max() < 4.0  # pixels
        info = env.reset(spawn_x=x, spawn_offset=0.1)["info"]
        assert float(info["offset"]) == pytest.approx(0.1, abs=2e-3)


def test_lidar_sees_leaves_and_weeds_not_sun_flecks():
    env = make_env(FIELD, perception="none", lidar=True, seed=0, max_steps=None,
                   canopy={"closure": 1.2, "height": [0.3, 0.6]}, ground_cover={"weeds_per_m2": 8.0,
                                                                               "weed_height": [0.4, 0.6]},
                   light={"flecks_per_m2": 8.0})
    env.reset(spawn_x=10.0)
    task, physics = env.base_env.task, env.base_env.physics
    task._lidar.scan(physics)
    hit = set(task._lidar._geomid.tolist())
    s = task._streamer
    assert hit & set(s.canopy_ids.tolist()), "no ray hit a canopy leaf"
    assert hit & set(s.clutter_ids.tolist()), "no ray hit a weed"
    assert not hit & set(s.fleck_ids.tolist()), "a ray hit a sun fleck (light, not matter)"


def test_gap_sunlight_falls_in_the_canopy_opening_and_brightens_the_view_of_the_gap():
    """Sunlit patches lie over the gap's length within half a row spacing of the missing row (following the rows'
    drift), as many as the density asks (Poisson, 4 sigma); the plants are drawn as without them; the camera in the
    gap sees a brighter ground on the gap's side."""
    gap_row = TASKS / "gap_row_clean.yaml"
    planting = {"drift_amplitude": 0.1, "drift_wavelength": 20.0}
    plain = load_scenario(gap_row, planting=planting)
    sunny = load_scenario(gap_row, planting=planting, light={"gap_sun_per_m2": 20.0})
    rows = range(6)
    a, b = generate_field(plain, np.random.default_rng(0), rows), generate_field(sunny, np.random.default_rng(0), rows)
    assert a.flecks is None and np.array_equal(a.x, b.x) and np.array_equal(a.y, b.y)
    (row, x0, x1), = b.gaps
    f = b.flecks
    mean = 20.0 * (x1 - x0) * sunny.row_spacing
    assert abs(len(f.x) - mean) < 4 * np.sqrt(mean)
    assert (f.x >= x0).all() and (f.x <= x1).all() and np.all(np.diff(f.x) >= 0)
    across = f.y - row * sunny.row_spacing - b.drift.offset(f.x)
    assert np.abs(across).max() <= 0.5 * sunny.row_spacing + 1e-9

    def frame(**light):
        env = make_env(gap_row, perception="none", pixels=True, seed=0, max_steps=None, **({"light": light} if light else {}))
        return env.reset(spawn_x=9.0)["pixels"].numpy().astype(float)

    dark, lit = frame(), frame(gap_sun_per_m2=20.0)
    h, w = dark.shape[:2]
    side = lit[h // 2:, : w // 2].mean() - dark[h // 2:, : w // 2].mean()  # the lower left: the gap's ground
    assert side > 5.0, f"gap sunlight brightened the gap's ground by {side:.1f} grey levels only"


def test_same_seed_same_frames_other_seed_other_field():
    def frames(seed):
        torch.manual_seed(0)  # the same random actions
        env = make_env(FIELD, perception="none", pixels=True, seed=seed, row_length=12.0, **REALISM)
        return env.rollout(4, break_when_any_done=False)["pixels"].numpy(), env.base_env.task.field

    (a, fa), (b, fb), (c, fc) = frames(0), frames(0), frames(1)
    assert np.array_equal(a, b) and np.array_equal(fa.x, fb.x)
    assert (a != c).mean() > 0.2 and not np.array_equal(fa.x[:50], fc.x[:50])


def test_furrows_and_ruts_have_their_depths():
    """On otherwise flat ground the height map is the furrow profile (rows on ridges ``furrow_depth`` above the lane
    centre) plus two Gaussian ruts per lane, sampled exactly at the map's nodes."""
    s = load_scenario(FIELD, terrain={"roughness": 0.0, "bump_height": 0.0, "furrow_depth": 0.05, "rut_depth": 0.03})
    h = terrain_heights(s)
    x0, x1, y0, y1 = terrain_extent(s)
    y = np.linspace(y0, y1, h.shape[0])[:, None] * np.ones((1, h.shape[1]))
    across = y / s.row_spacing
    expected = 0.05 * 0.5 * (1 + np.cos(2 * np.pi * across))
    from_centre = (across - np.floor(across) - 0.5) * s.row_spacing
    for side in (-1, 1):
        expected -= 0.03 * np.exp(-0.5 * ((from_centre - side * RUT_HALF_TRACK) / RUT_WIDTH) ** 2)
    np.testing.assert_allclose(h, expected - expected.min(), atol=1e-12)


TRACK = {"roughness": 0.0, "bump_height": 0.0, "track_depth": 0.05, "track_width": 0.3, "track_offset": 0.2}


def test_tyre_tracks_lie_beside_each_lane_centre_at_their_depth():
    """One Gaussian trough per lane, ``track_offset`` from the lane's centre line on the side drawn for that lane,
    ``track_width`` wide at half depth; both sides occur; a field without a track keeps its terrain bit for bit."""
    s = load_scenario(FIELD, terrain=TRACK)
    tracks, h = tyre_tracks(s), terrain_heights(s)
    x0, x1, y0, y1 = terrain_extent(s)
    y = np.linspace(y0, y1, h.shape[0])
    expected = np.zeros_like(y)
    for k, side in enumerate(tracks.sides):
        centre = (tracks.first_lane + k + 0.5) * s.row_spacing + side * 0.2
        expected -= 0.05 * np.exp(-0.5 * ((y - centre) / (0.3 / FWHM_PER_SIGMA)) ** 2)
    np.testing.assert_allclose(h, np.broadcast_to((expected - expected.min())[:, None], h.shape), atol=1e-12)
    assert set(tracks.sides) == {-1.0, 1.0}
    assert FWHM_PER_SIGMA == pytest.approx(2.35482, abs=1e-5)  # half depth at 1.1774 sigma either side
    # Between the map's nodes (10 cm) the surface is bilinear: within a few millimetres of the trough's bottom.
    lane = 2
    c = (lane + 0.5) * s.row_spacing + tracks.centre(lane, 10.0)
    assert float(ground_height(h, (x0, x1, y0, y1), 10.0, c)) == pytest.approx(h.max() - 0.05, abs=0.005)
    plain = {k: v for k, v in TRACK.items() if not k.startswith("track")}
    np.testing.assert_array_equal(terrain_heights(load_scenario(FIELD, terrain={**plain, "track_depth": 0.0,
                                                                               "track_offset": 0.3})),
                                  terrain_heights(load_scenario(FIELD, terrain=plain)))


def test_a_tyre_track_under_one_wheel_rolls_the_robot():
    """Standing in its lane with one wheel in the track, the body rolls by the angle whose tangent is the height
    difference under its wheels over the track width (positive roll: the left side up)."""
    s = load_scenario(FIELD, terrain=TRACK, row_length=8.0)
    env = make_env(s, perception="none", seed=0)
    td = env.reset()
    zero = torch.zeros(env.action_spec.shape)
    for _ in range(15):
        td = step_mdp(env.step(td.set("action", zero)))
    x, y, yaw = (float(v) for v in td["info", "pose"][:3])
    h, ext = terrain_heights(s), terrain_extent(s)
    half = ROBOT.track / 2
    left = float(ground_height(h, ext, x - half * np.sin(yaw), y + half * np.cos(yaw)))
    right = float(ground_height(h, ext, x + half * np.sin(yaw), y - half * np.cos(yaw)))
    roll = float(td["info", "roll_pitch"][0])
    assert abs(left - right) > 0.02  # one wheel in the track
    assert np.degrees(roll) == pytest.approx(np.degrees(np.arctan2(left - right, ROBOT.track)), abs=1.5)
    env.close()


def test_missing_plants_come_in_runs_of_the_asked_length():
    rng = np.random.default_rng(0)
    keep = _clustered_keep(np.full(200_000, 0.1), 5.0, rng)
    missing = ~keep
    runs = np.diff(np.flatnonzero(np.diff(np.r_[0, missing.astype(int), 0])))[::2]
    assert missing.mean() == pytest.approx(0.1, abs=0.01)
    assert runs.mean() == pytest.approx(5.0, rel=0.08)
    one = _clustered_keep(np.full(200_000, 0.1), 1.0, np.random.default_rng(0))
    runs1 = np.diff(np.flatnonzero(np.diff(np.r_[0, (~one).astype(int), 0])))[::2]
    assert runs1.mean() < 1.2  # runs of 1: independent draws


def test_doubles_and_lean_change_the_stand_not_its_rows():
    s = load_scenario(FIELD, planting={"double_prob": 0.3, "lean_deg": 15.0})
    plain = generate_field(load_scenario(FIELD), np.random.default_rng(3), range(6))
    field = generate_field(s, np.random.default_rng(3), range(6))
    assert field.num_plants == pytest.approx(1.3 * plain.num_plants, rel=0.05)
    assert np.all(np.diff(field.row) >= 0) and all(np.all(np.diff(field.x[field.row == r]) >= 0) for r in range(6))
    assert 0 < np.degrees(field.lean).max() <= 15.0
    assert field.leaf_plant.max() < field.num_plants


def test_auto_exposure_converges_to_its_target_and_saturates():
    exposure = AutoExposure(0.5)
    dark = np.full((8, 8, 3), 40, np.uint8)
    first = exposure(dark)  # an episode's first frame: the running camera's gain settled on it already
    assert first.mean() / 255 == pytest.approx(0.5, abs=0.03)
    for _ in range(30):
        out = exposure(dark)
    assert out.mean() / 255 == pytest.approx(0.5, abs=0.01)
    bright = np.full((8, 8, 3), 250, np.uint8)
    bright[0, 0] = 10
    first = exposure(bright)  # the gain of the dark frames still applies: the bright frame saturates
    assert (first == 255).mean() > 0.9
    assert np.array_equal(AutoExposure(0.0)(dark), dark)  # target 0: fixed exposure


@pytest.mark.slow
def test_backbone_heatmap_entropy_rises_with_canopy_closure():
    """On the same poses and plants, closing the canopy over the lane spreads the shipped backbone's heatmaps."""
    totals = []
    for closure in (0.0, 1.0, 1.4):
        env = make_env(FIELD, perception="backbone", seed=3, row_length=30.0, canopy={"closure": closure})
        ents = [spatial_entropy(env.reset(spawn_x=float(x))["heatmap"].numpy()) for x in np.linspace(3, 26, 8)]
        totals.append(float(np.mean(ents, 0).sum()))
    assert totals[0] < totals[1] < totals[2], totals


def _record(experiment, method, collisions, row_length=74.6, failures=(), scenario="s", direction=1):
    return {"experiment": experiment, "method": method, "collisions": collisions, "row_length": row_length,
            "max_dist_without_collision": 1.0, "completed": True, "scenario": scenario, "direction": direction,
            "failures": [{"x": x, "cause": cause} for x, cause in failures]}


def test_calibration_scores_levels_against_the_papers_bands():
    """A level whose baselines match the paper (CF++ 5 collisions per row, 1 / 15 in the gap, failures semantic and
    in the gap; CROW 6.5 per row, 8 / 15) meets every band; the plain world does not; the pick is the former."""
    from lecrop_torchrl.evaluation.field_calibration import pick_level, score_level

    gap = (6.1, 14.8)
    paperlike = ([_record("field", "cfpp", 10, row_length=149.2, failures=[(10.0, "perception")] * 10)]
                 + [_record("field", "crow", c) for c in (6, 7)]
                 + [_record("gap", "cfpp", 1 if i else 0, row_length=22.0, failures=[] if i == 0 else [(14.2, "occlusion")])
                    for i in range(15)]
                 + [_record("gap", "crow", 0 if i < 8 else 1, row_length=22.0,
                            failures=[] if i < 8 else [(12.0, "perception")]) for i in range(15)])
    plain = ([_record("field", m, 0) for m in ("cfpp", "crow")]
             + [_record("gap", m, 0, row_length=22.0) for m in ("cfpp", "crow") for _ in range(15)])
    scores = {"plain": score_level(plain, gap=gap), "paperlike": score_level(paperlike, gap=gap)}
    f = scores["paperlike"]["figures"]
    assert f["field_collisions_per_row/cfpp"] == pytest.approx(5.0) and f["field_collisions_per_row/crow"] == pytest.approx(6.5)
    assert f["gap_successes_of_15/cfpp"] == 1 and f["gap_successes_of_15/crow"] == 8
    assert f["semantic_share/cfpp"] == 1.0 and f["gap_failures_inside_share/cfpp"] == 1.0
    assert scores["paperlike"]["all_in_band"] and not scores["plain"]["all_in_band"]
    assert pick_level(scores) == "paperlike"


@pytest.mark.slow
def test_calibrate_field_runs_end_to_end_on_a_reduced_configuration(tmp_path):
    import json
    import subprocess
    import sys

    from conftest import ROOT

    out = tmp_path / "calib"
    proc = subprocess.run([sys.executable, str(ROOT / "recipes" / "calibrate_field.py"), "methods=[cfpp,crow]",
                           "field_runs=1", "gap_runs=1", "row_length=4", "workers=1", "+perception.cfpp=analytic",
                           "levels=[{name: plain, overrides: {}}, {name: canopy, overrides: {canopy: {closure: 1.0}}}]",
                           f"out={out}"], cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads((out / "calibration.json").read_text())
    assert set(result["levels"]) == {"plain", "canopy"} and result["chosen"] in result["levels"]
    assert result["levels"]["plain"]["runs"] == 6  # flowering, harvested and gap, for each method
    assert result["provenance"]["config"]["levels"][1]["overrides"] == {"canopy": {"closure": 1.0}}
    assert (out / "calibration.png").stat().st_size > 10_000 and "| level | target |" in (out / "calibration.md").read_text()


def test_streamed_geoms_stand_where_and_how_the_field_says_in_the_physics():
    """Collisions and LiDAR rays use the physics' geom frames: a leaning stalk's axis and a leaf's direction there
    are the field's (the slots compile unrotated; MuJoCo must not treat them as fixed to the world's frame)."""
    import mujoco

    env = _env(canopy={"closure": 1.0}, planting={"lean_deg": 20.0})
    env.reset(spawn_x=10.0)
    physics, task = env.base_env.physics, env.base_env.task
    mujoco.mj_forward(physics.model.ptr, physics.data.ptr)
    f, s = task.field, task._streamer
    sel = np.nonzero((f.x >= s.window[0]) & (f.x <= s.window[1]))[0]
    leaning = sel[np.argmax(f.lean[sel])]
    k = int(np.nonzero(sel == leaning)[0][0])
    axis = physics.data.geom_xmat[s.plant_ids[k]].reshape(3, 3)[:, 2]
    lean, heading = f.lean[leaning], f.lean_dir[leaning]
    np.testing.assert_allclose(axis, [np.sin(lean) * np.cos(heading), np.sin(lean) * np.sin(heading), np.cos(lean)],
                               atol=1e-6)
    bottom = physics.data.geom_xpos[s.plant_ids[k]] - axis * f.height[leaning] / 2
    np.testing.assert_allclose(bottom, [f.x[leaning], f.y[leaning], f.ground[leaning]], atol=1e-6)  # foot in the row
    leaf_x_axis = physics.data.geom_xmat[s.canopy_ids[0]].reshape(3, 3)[:, 0]
    c = f.canopy
    first = np.nonzero(np.isin(c.plant, sel))[0][0]
    assert np.degrees(np.arccos(np.clip(leaf_x_axis[:2] @ [np.cos(c.yaw[first]), np.sin(c.yaw[first])]
                                        / np.linalg.norm(leaf_x_axis[:2]), -1, 1))) < 1.0
