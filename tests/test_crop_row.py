"""The crop_row domain and its TorchRL env: specs, physics facts, termination, gaps, seeding, batching."""

import numpy as np
import pytest
import torch
from conftest import SCENARIOS, TASKS
from torchrl.envs import ParallelEnv, SerialEnv
from torchrl.envs.utils import check_env_specs

from lecrop_torchrl.envs import make_env
from lecrop_torchrl.envs.crop_row import COLLISION_KINDS, paper_reward
from lecrop_torchrl.robot import unscale_action

STRAIGHT = torch.tensor(unscale_action(np.array([0.9, 0.0])), dtype=torch.float32)


def _clean_cylinders(**kw):
    return make_env(TASKS / "train_cylinders.yaml", random_gaps={"per_100m": 0.0}, missing_plant_prob=0.0,
                    start={"lane": "center", "offset": 0.0, "heading": 0.0}, **kw)


@pytest.mark.parametrize("name", SCENARIOS)
def test_specs_shape_and_reward(name):
    env = make_env(TASKS / f"{name}.yaml")
    check_env_specs(env)
    td = env.rollout(30, break_when_any_done=False)
    assert td["observation"].shape == (30, 13442)
    assert td["heatmap"].shape == (30, 3, 56, 80)
    r = td["next", "reward"]
    assert ((r > 0) & (r <= 1)).all()


def test_pixels_and_lidar_keys():
    env = make_env(TASKS / "gap_row_clean.yaml", pixels=True, lidar=True)
    check_env_specs(env)
    td = env.reset()
    assert td["pixels"].shape == (224, 320, 3) and td["pixels"].dtype == torch.uint8
    assert td["pixels"].float().std() > 10  # a real image, not a blank frame
    assert td["lidar"].shape == (8, 180)
    assert (td["lidar"] < 10).any()  # plants and ground are hit


@pytest.mark.parametrize("spawn_x", [None, 40.0])
def test_cached_front_camera_renders_what_physics_render_does(spawn_x):
    """``render_front`` (cached camera, culled and far terrain tiles) gives ``Physics.render``'s pixels, at the
    row start and mid-row, where the tiles behind the robot are culled; the far tiles' 50 cm cells may move
    the ground's silhouette against the sky by a pixel here and there (8-17 of 71680 pixels in our runs)."""
    env = make_env(TASKS / "field_flowering_clean.yaml", pixels=True, perception="none")
    td = env.reset(spawn_x=spawn_x) if spawn_x else env.reset()
    physics = env.base_env.physics
    for _ in range(3):  # the robot and the streamed plants move between frames
        td = env.step(td.set("action", STRAIGHT))["next"]
        fresh = physics.render(224, 320, camera_id="front")
        assert (td["pixels"].numpy() != fresh).any(-1).mean() < 5e-4
    fine, far = physics._front_culler.groups(physics)
    drawn = (fine == 0) | (far == 0)
    assert not ((fine == 0) & (far == 0)).any()  # never both versions of a tile
    behind = physics._front_culler.centre[:, 0] < physics.robot_pose()[0] - 5.0
    if spawn_x:
        assert behind.any() and not drawn[behind].any()
    assert 0 < (fine == 0).sum() < (far == 0).sum()


def test_straight_at_lane_centre_does_not_collide():
    env = _clean_cylinders()
    td = env.reset()
    for _ in range(200):
        td["action"] = STRAIGHT
        td = env.step(td)["next"]
        assert not td["done"], f"episode ended: collision {COLLISION_KINDS[int(td['info', 'collision_kind'])]}"
    assert abs(float(td["info", "offset"])) < 0.05
    assert float(td["info", "x_along_row"]) > 7.0  # ~0.9 m/s for 10 s
    v = float(td["info", "velocity"][0])
    assert 0.8 < v < 1.0  # the wheels track the commanded speed


def test_full_left_turn_collides_with_a_kind():
    env = _clean_cylinders()
    td = env.reset()
    for step in range(200):  # noqa: B007 - read after the loop
        td["action"] = torch.tensor([0.0, 1.0])
        td = env.step(td)["next"]
        if td["done"]:
            break
    assert bool(td["terminated"]), "a full left turn must end in a collision"
    assert COLLISION_KINDS[int(td["info", "collision_kind"])] in ("plant", "lane")
    assert step > 10  # not before the grace window
    assert float(td["reward"]) < 1e-6  # the collision penalty gates the reward to ~0
    assert td["info", "heading_error"] > 0  # it turned left


def test_collision_reward_is_gated_to_zero():
    assert paper_reward(np.array([0.9, 0.0]), np.array([0.9, 0.0]), False, 0.9) == pytest.approx(0.5)
    assert paper_reward(np.array([0.9, 0.0]), np.array([0.9, 0.0]), True, 0.9) < 1e-12
    slow = paper_reward(np.array([0.3, 0.0]), np.array([0.3, 0.0]), False, 0.9)
    turning = paper_reward(np.array([0.9, 0.5]), np.array([0.9, 0.5]), False, 0.9)
    assert slow == pytest.approx(np.exp(-10 * 0.36) / 2)
    assert turning == pytest.approx(1 / (1 + np.exp(1.2 * 0.25)))


def test_gap_flag_exactly_in_the_gap():
    from lecrop_torchrl.baselines.oracle import oracle_policy

    env = make_env(TASKS / "gap_row_clean.yaml", perception="none", max_steps=None)
    policy = oracle_policy()
    td = env.reset()
    seen = []
    while True:
        td = env.step(policy(td))["next"]
        seen.append((float(td["info", "x_along_row"]), bool(td["info", "in_gap"][0]), bool(td["info", "in_gap"][1])))
        if td["done"]:
            break
    x, left, right = map(np.array, zip(*seen, strict=True))
    inside = (x >= 6.1) & (x <= 14.8)
    away = np.abs(x - 6.1) > 0.01
    away &= np.abs(x - 14.8) > 0.01
    assert np.array_equal(left[away], inside[away])
    assert not right.any()
    assert inside.sum() > 100  # the robot really drove through the gap


def test_same_seed_same_rollout_different_seed_different_field():
    def rollout(seed):
        env = make_env(TASKS / "field_flowering_clean.yaml", seed=seed)
        torch.manual_seed(0)
        return env.rollout(20, break_when_any_done=False), env.base_env.task.field

    a, fa = rollout(3)
    b, fb = rollout(3)
    c, fc = rollout(4)
    assert (a["observation"] == b["observation"]).all()
    assert (a["next", "info", "pose"] == b["next", "info", "pose"]).all()
    assert np.array_equal(fa.x, fb.x)
    assert not (len(fa.x) == len(fc.x) and np.allclose(fa.x, fc.x))
    assert not torch.equal(a["observation"], c["observation"])


def test_randomized_training_world_changes_every_episode():
    env = make_env(TASKS / "train_cylinders.yaml")
    env.reset()
    first = env.base_env.task.field.x.copy()
    env.reset()
    assert not (len(first) == len(env.base_env.task.field.x) and np.allclose(first, env.base_env.task.field.x))


def test_spawn_reset_keeps_field_and_centres_robot():
    env = make_env(TASKS / "train_cylinders.yaml", max_steps=None)
    env.reset()
    field = env.base_env.task.field
    td = env.reset(spawn_x=12.5)
    assert env.base_env.task.field is field
    assert float(td["info", "x_along_row"]) == pytest.approx(12.5, abs=1e-3)
    assert float(td["info", "offset"]) == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("direction", [1, -1])
def test_turn_robot_turns_heading_and_velocity_in_place(direction):
    """A heading kick rotates the body and its velocity about the vertical; position and speed stay; it drives on."""
    env = _clean_cylinders(direction=direction, max_steps=None)
    td = env.reset()
    for _ in range(40):
        td["action"] = STRAIGHT
        td = env.step(td)["next"]
    physics = env.base_env.physics
    pose, speed = physics.robot_pose(), np.hypot(*physics.data.qvel[:2])
    roll_pitch, heading = physics.roll_pitch(), physics.heading_error()
    physics.turn_robot(np.radians(5.0))
    assert physics.robot_pose()[:2] == pytest.approx(pose[:2], abs=1e-9)
    assert physics.heading_error() == pytest.approx(heading + np.radians(5.0), abs=1e-9)
    assert np.hypot(*physics.data.qvel[:2]) == pytest.approx(speed, rel=1e-9)
    assert physics.roll_pitch() == pytest.approx(roll_pitch, abs=2e-3)  # tilt about the body's own axes kept
    offset = float(td["info", "offset"])
    for _ in range(20):  # straight on: it now drifts toward the left (+ offset)
        td["action"] = STRAIGHT
        td = env.step(td)["next"]
    assert float(td["info", "offset"]) - offset > 0.05


def test_terrain_is_physical_robot_and_plants_stand_on_it():
    """The height field holds the scenario's height map: the robot settles on it and tilts while driving
    over it; stalks stand on the local ground."""
    from lecrop_torchrl.envs.crop_row import make_environment
    from lecrop_torchrl.envs.terrain import terrain_heights, terrain_tiles
    from lecrop_torchrl.robot import ROBOT

    env = make_environment(TASKS / "field_flowering_clean.yaml", seed=0)
    env.reset()
    physics, task = env.physics, env.task
    heights = terrain_heights(task.scenario)
    assert heights.max() > 0.05
    m = physics.model
    contact = m.hfield_data[: heights.size] * m.hfield_size[0, 2]  # the contact height field comes first
    np.testing.assert_allclose(contact, heights.ravel(), atol=1e-6)
    tile = m.name2id("terrain_tile7", "hfield")  # a render tile holds its block of the same map
    block = m.hfield_data[m.hfield_adr[tile]:][: m.hfield_nrow[tile] * m.hfield_ncol[tile]] * m.hfield_size[0, 2]
    r0, r1, c0, c1 = terrain_tiles(heights.shape)[7]
    np.testing.assert_allclose(block, heights[r0:r1 + 1, c0:c1 + 1].ravel(), atol=1e-6)
    for _ in range(30):  # settle at rest
        env.step(np.array([-1.0, 0.0]))
    x, y, _ = physics.robot_pose()
    assert abs(physics.named.data.qpos["robot"][2] - ROBOT.body_z - task.ground_height(x, y)) < 0.01
    tilt = []
    for _ in range(100):
        env.step(np.array([0.8, 0.0]))
        tilt.append(np.degrees(physics.roll_pitch()))
    assert np.std(tilt, axis=0).min() > 0.3  # the bumps rock the body (degrees)
    plants = task._streamer.plant_ids[physics.model.geom_pos[task._streamer.plant_ids, 2] > -1]
    base = physics.model.geom_pos[plants, 2] - physics.model.geom_size[plants, 1]
    ground = [task.ground_height(*physics.model.geom_pos[i, :2]) for i in plants]
    np.testing.assert_allclose(base, ground, atol=1e-9)


def test_body_stays_level_when_driving_off_on_flat_ground():
    """The casters hold the body: a full-speed start from rest pitches it by a few degrees, not the 13 deg
    that soft, unloaded caster springs allowed (the wheel torque's reaction tipped the camera)."""
    from lecrop_torchrl.envs.crop_row import make_environment

    env = make_environment(TASKS / "train_cylinders.yaml", seed=0)
    env.reset()
    pitch = []
    for _ in range(45):  # 2.25 s, before the random start heading brings a row within reach
        env.step(np.array([1.0, 0.0]))
        pitch.append(np.degrees(env.physics.roll_pitch()[1]))
    assert np.abs(pitch).max() < 9.0  # 8.3 deg at 0.15 s (unloaded 400 N/m springs: 13 deg)
    assert np.abs(pitch[30:]).max() < 1.0  # cruising: level, the pitch mode damped
    assert env.physics.body_velocity()[0] > 0.85  # and it does drive off


def _heading_change(env, action, steps):
    """Yaw turned (rad) and the filtered command's integral over ``steps`` control steps of ``action``."""
    import math

    from lecrop_torchrl.robot import CONTROL_TIMESTEP

    env.reset()
    yaw0, commanded = env.physics.robot_pose()[2], 0.0
    for _ in range(steps):
        commanded += env.step(np.array(action)).observation["command"][1] * CONTROL_TIMESTEP
    return math.remainder(env.physics.robot_pose()[2] - yaw0, 2 * math.pi), commanded


@pytest.mark.parametrize("name", ["train_cylinders", "gap_row"])
def test_start_from_rest_turns_as_commanded(name):
    """Driving off from rest the body turns by what the wheels are told, within 0.2 rad after 1 s (measured
    max 0.10 rad). Without the motors' reflected inertia on the wheel hinges, the near-massless wheels spun up
    in the air and landed slipping, and the first second turned the body 0.4-0.5 rad off the command."""
    from lecrop_torchrl.envs.crop_row import make_environment

    for direction in (1, -1):
        env = make_environment(TASKS / f"{name}.yaml", seed=0, direction=direction)
        lo, hi = env.task._streamer.plant_range  # a turning start may touch a stalk: plants are ghosts here
        env.physics.model.geom_contype[lo:hi] = env.physics.model.geom_conaffinity[lo:hi] = 0
        for turn in (-0.3, 0.0, 0.3):
            yaw, commanded = _heading_change(env, (1.0, turn), 20)
            assert abs(yaw - commanded) < 0.2, (direction, turn, yaw, commanded)


@pytest.mark.parametrize("command", [(0.5, 0.9), (0.9, 0.5), (0.9, 0.0)])
def test_wheels_follow_unicycle_commands(command):
    """On flat ground the body's speed and yaw rate settle within 10 % (0.05 rad/s) of a held command
    (measured after 1.5 s: (0.49, 0.89), (0.89, 0.50), (0.89, 0.00))."""
    from lecrop_torchrl.envs.crop_row import make_environment
    from lecrop_torchrl.robot import CONTROL_TIMESTEP

    env = make_environment(TASKS / "train_cylinders.yaml", seed=0)
    env.task.grace_steps = 10**6  # circles cross the rows: no collisions, no lane exits ...
    lo, hi = env.task._streamer.plant_range
    env.physics.model.geom_contype[lo:hi] = env.physics.model.geom_conaffinity[lo:hi] = 0  # ... plants are ghosts
    env.reset()
    action = unscale_action(np.array(command))
    poses = []
    for _ in range(60):
        env.step(action)
        poses.append(env.physics.robot_pose())
    p = np.array(poses[30:])
    span = (len(p) - 1) * CONTROL_TIMESTEP
    speed = np.hypot(*np.diff(p[:, :2], axis=0).T).sum() / span
    yaw_rate = (np.unwrap(p[:, 2])[-1] - p[0, 2]) / span
    assert speed == pytest.approx(command[0], rel=0.1)
    assert yaw_rate == pytest.approx(command[1], rel=0.1, abs=0.05)


def test_reverse_direction_frames():
    env = make_env(TASKS / "gap_row_clean.yaml", perception="none", direction=-1)
    td = env.reset()
    assert float(td["info", "x_along_row"]) == pytest.approx(0.3, abs=1e-3)
    assert float(td["info", "pose"][0]) == pytest.approx(22.0 - 0.3, abs=1e-3)
    assert abs(float(td["info", "heading_error"])) < 1e-6


def _make_gap_env():
    return make_env(TASKS / "gap_row_clean.yaml")


def test_serial_env():
    env = SerialEnv(2, _make_gap_env)
    td = env.rollout(5)
    assert td["observation"].shape == (2, 5, 13442)
    env.close()


@pytest.mark.slow
def test_parallel_env():
    env = ParallelEnv(2, _make_gap_env)
    env.set_seed(0)
    td = env.rollout(5)
    assert td["observation"].shape == (2, 5, 13442)
    assert not torch.equal(td["observation"][0], td["observation"][1])  # workers are seeded apart
    env.close()


def test_robot_and_world_physics_come_from_their_specs():
    """The simulated robot reads its numbers from ``RobotSpec`` / ``WorldPhysics`` (so ``dynamics_digest``, the
    evaluation cache's robot key, covers them): a changed spec changes the compiled model and the digest."""
    import dataclasses

    import mujoco

    from lecrop_torchrl.envs.crop_row import dynamics_digest
    from lecrop_torchrl.envs.crop_row_mjcf import WORLD_PHYSICS, Slots, build_mjcf
    from lecrop_torchrl.envs.scenario import load_scenario
    from lecrop_torchrl.envs.terrain import terrain_heights
    from lecrop_torchrl.robot import ROBOT

    robot = dataclasses.replace(ROBOT, wheel_damping=0.03, wheel_speed_limit=18.0, tyre_friction=(0.8, 0.01, 0.002),
                                caster_mass=0.3, caster_drop=0.015)
    world = dataclasses.replace(WORLD_PHYSICS, timestep=0.004, integrator="RK4", cone="elliptic",
                                ground_friction=(0.7, 0.03, 0.002))
    scenario = load_scenario(TASKS / "gap_row_clean.yaml")
    m = mujoco.MjModel.from_xml_string(build_mjcf(scenario, terrain_heights(scenario), Slots(4, 4), robot=robot, world=world))
    wheel = m.joint("wheel_left")
    assert m.dof_damping[wheel.dofadr[0]] == pytest.approx(0.03)
    np.testing.assert_allclose(m.geom("wheel_left").friction, [0.8, 0.01, 0.002])
    np.testing.assert_allclose(m.geom("ground").friction, [0.7, 0.03, 0.002])
    assert m.body("caster_front").mass[0] == pytest.approx(0.3)
    assert m.joint("caster_front").range[0] == pytest.approx(-0.015)
    np.testing.assert_allclose(m.actuator("wheel_left").ctrlrange, [-18.0, 18.0])
    assert m.opt.timestep == pytest.approx(0.004)
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4 and m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_MIDPHASE  # the streamed plant slots must collide
    digests = {dynamics_digest(), dynamics_digest(robot=robot), dynamics_digest(world=world)}
    assert len(digests) == 3


def test_driving_into_a_row_hits_a_stalk_before_the_lane_edge():
    """The chassis (0.32 m wide) touches the row's stalks once its centre is ~0.2 m off the lane centre: a plant
    collision, long before the lane exit at half the row spacing (0.375 m). The stalks are streamed world geoms; a
    midphase tree compiled with them parked would let the chassis pass through them."""
    import math

    from torchrl.envs.utils import step_mdp

    env = make_env(TASKS / "field_flowering_clean.yaml", perception="none", seed=0, max_steps=None, row_length=30.0,
                   lateral_jitter=0.0, missing_plant_prob=0.0, occluders={"density": 0.0, "size": 0.15})
    td = env.reset(spawn_x=10.0, spawn_offset=0.05, spawn_heading=math.radians(15))
    for _ in range(200):
        td = env.step(td.set("action", torch.tensor([-0.6, 0.0])))
        if td["next", "done"]:
            break
        td = step_mdp(td, keep_other=True)
    assert COLLISION_KINDS[int(td["next", "info", "collision_kind"])] == "plant"
    assert 0.12 < float(td["next", "info", "offset"]) < 0.3
