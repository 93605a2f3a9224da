"""Leaves across the lens (``canopy.lens_drag``): when a leaf catches, how long it stays, what the camera and the
LiDAR see of it, and that worlds without it are unchanged."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
import torch
from conftest import TASKS

from lecrop_torchrl.envs import load_scenario, make_env
from lecrop_torchrl.envs.crop_row_mjcf import build_mjcf, slot_counts
from lecrop_torchrl.envs.field import Canopy, generate_field, leaf_pose
from lecrop_torchrl.envs.lens import LENS_RADIUS, LensLeaves
from lecrop_torchrl.envs.terrain import terrain_heights

FIELD = TASKS / "field_flowering_clean.yaml"
DENSE = {"closure": 1.4, "leaves_per_plant": 4, "height": [0.3, 0.9], "droop_deg": 25.0}


def test_the_lens_sees_each_leaf_in_the_orientation_mujoco_draws_it():
    s = load_scenario(FIELD, canopy={**DENSE, "lens_drag": [0.1, 0.3]}, planting={"lean_deg": 10.0})
    f = generate_field(s, np.random.default_rng(0), range(0, 4))
    c = f.canopy
    _, quat = leaf_pose(f, c.plant, c.yaw, c.length, c.z, c.droop, c.roll)
    lens = LensLeaves(f)
    for entry in range(0, len(quat), max(1, len(quat) // 7)):
        ref = np.zeros(9)
        mujoco.mju_quat2Mat(ref, quat[lens._index[entry]])
        np.testing.assert_allclose(lens._axes[entry], ref.reshape(3, 3), atol=1e-12)


def _one_leaf_field(z: float, drag: float = 0.2, yaw: float = np.pi / 2, droop: float = 0.0):
    """A field whose only canopy leaf grows from the first plant of row 0 straight into the lane at height ``z``."""
    s = load_scenario(FIELD, canopy={"closure": 1.0, "lens_drag": [drag, drag]})
    f = generate_field(s, np.random.default_rng(0), range(0, 3))
    one = lambda v: np.array([v], float)  # noqa: E731
    canopy = Canopy(plant=np.array([0]), yaw=one(yaw), length=one(0.5), z=one(z), droop=one(droop), roll=one(0.0),
                    width=one(0.04), rgba=np.array([[0.2, 0.5, 0.1, 1.0]]), occludes=np.array([True]), drag=one(drag))
    return dataclasses.replace(f, canopy=canopy, lean=None)


def _drive(lens: LensLeaves, start: np.ndarray, end: np.ndarray, step: float = 0.045) -> list[bool]:
    n = int(np.ceil(np.linalg.norm(end - start) / step))
    return [(lens.move(start + (k / n) * (end - start)), lens.active)[1] for k in range(n + 1)]


def test_a_leaf_across_the_cameras_path_catches_stays_for_its_drag_and_never_twice():
    f = _one_leaf_field(z=0.5, drag=0.2)
    (centre,), _ = leaf_pose(f, f.canopy.plant, f.canopy.yaw, f.canopy.length, f.canopy.z, f.canopy.droop,
                             f.canopy.roll)
    y, z = centre[1], centre[2]  # the leaf lies flat across the lane; the camera drives along x through its middle
    lens = LensLeaves(f)
    start, end = np.array([centre[0] - 1.0, y, z]), np.array([centre[0] + 1.0, y, z])
    active = _drive(lens, start, end)
    step = 2.0 / (len(active) - 1)
    assert sum(active) * step == pytest.approx(0.2, abs=step)  # on the lens for its 20 cm of drag
    caught_at = start[0] + step * active.index(True)
    # it catches where the housing reaches the blade: half the leaf's width plus the lens radius before its middle
    assert caught_at - centre[0] == pytest.approx(-(0.04 + LENS_RADIUS), abs=step)
    assert not any(_drive(lens, end, start))  # driven back through it: it slipped off once, it does not catch again


@pytest.mark.parametrize("dz", [LENS_RADIUS + 0.02, -(LENS_RADIUS + 0.02)])
def test_a_camera_passing_above_or_below_a_flat_leaf_does_not_catch_it(dz):
    f = _one_leaf_field(z=0.5)
    (centre,), _ = leaf_pose(f, f.canopy.plant, f.canopy.yaw, f.canopy.length, f.canopy.z, f.canopy.droop,
                             f.canopy.roll)
    lens = LensLeaves(f)
    assert not any(_drive(lens, centre + [-1.0, 0.0, dz], centre + [1.0, 0.0, dz]))


def test_the_leaf_slides_across_the_view_from_edge_to_edge():
    f = _one_leaf_field(z=0.5, drag=0.3)
    (centre,), _ = leaf_pose(f, f.canopy.plant, f.canopy.yaw, f.canopy.length, f.canopy.z, f.canopy.droop,
                             f.canopy.roll)
    lens = LensLeaves(f)
    cam_mat = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # looking along +x, level
    offsets = []
    p = centre - [1.0, 0.0, 0.0]
    while p[0] < centre[0] + 1.0:
        p = p + [0.01, 0.0, 0.0]
        lens.move(p)
        placed = lens.placement(p, cam_mat, 70.0, 320 / 224)
        if placed is not None:
            rel = placed[0] - p
            assert rel[0] == pytest.approx(0.05, abs=1e-9)  # in the plane 5 cm ahead, beyond the near clip (4 cm)
            offsets.append(rel[2])  # the leaf lies across the view (along y): it slides up or down
    assert len(offsets) >= 25
    half_h = 0.05 * np.tan(np.radians(35.0))
    assert abs(offsets[0]) > half_h and abs(offsets[-1]) > half_h * 0.8  # starts and ends (nearly) off the view
    assert np.sign(offsets[0]) != np.sign(offsets[-1]) and min(np.abs(offsets)) < 0.01  # crosses its middle


def test_worlds_without_lens_drag_build_the_same_model():
    plain = load_scenario(FIELD, canopy=DENSE)
    off = load_scenario(FIELD, canopy={**DENSE, "lens_drag": [0.0, 0.0]})
    on = load_scenario(FIELD, canopy={**DENSE, "lens_drag": [0.05, 0.3]})
    xml = [build_mjcf(s, terrain_heights(s), slot_counts(s, 12.0, 4)) for s in (plain, off, on)]
    assert xml[0] == xml[1] and "lens_leaf" not in xml[0] and "lens_leaf" in xml[2]
    fields = [generate_field(s, np.random.default_rng(3), range(0, 4)) for s in (plain, off)]
    np.testing.assert_array_equal(fields[0].canopy.yaw, fields[1].canopy.yaw)
    assert fields[0].canopy.drag is None


def test_a_leaf_on_the_lens_fills_the_frame_and_the_lidar_does_not_see_it():
    env = make_env(FIELD, perception="none", pixels=True, lidar=True, seed=0, max_steps=None,
                   canopy={**DENSE, "lens_drag": [0.2, 0.3]})
    td = env.reset(spawn_x=6.0)
    task, physics = env.base_env.task, env.base_env.physics
    seen = []
    for _ in range(80):  # a few metres through the dense canopy
        td = env.step(td.set("action", torch.tensor([0.5, 0.0])))["next"]
        if bool(td["done"]):
            td = env.reset(spawn_x=float(td["info", "x_along_row"]) + 0.2)
        if task._lens.active and 0.4 < task._lens.progress < 0.6:
            seen.append((td["pixels"].numpy(), task._lens, td["lidar"].numpy()))
            break
    assert seen, "no leaf caught on the lens over 80 steps of the dense canopy"
    pixels, lens, scan = seen[0]
    rgba = lens._rgba[lens.leaf]
    # mid-slide the leaf covers the view's middle: most pixels there are its (lit) green, hue-wise: G dominates
    centre = pixels[60:164, 80:240].astype(float)
    assert (centre[..., 1] > centre[..., 0] * 1.2).mean() > 0.95 and rgba[1] > rgba[0]
    # the LiDAR's rays skip it: the same scan with the leaf parked
    g = task._lens_geom
    physics.model.geom_pos[g] = physics.data.geom_xpos[g] = (0.0, 0.0, -20.0)
    np.testing.assert_array_equal(task._lidar.scan(physics), scan)
