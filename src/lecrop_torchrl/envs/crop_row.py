"""The ``crop_row`` dm_control domain: a skid-steer-sized robot driving between rows of plants.

Written like ``dm_control.suite`` domains: a ``SUITE`` of task factories, a :class:`Physics` with named
quantities, and a small :class:`CropRow` task (reward, termination, observations). The MJCF comes from
:func:`~lecrop_torchrl.envs.crop_row_mjcf.build_mjcf` for the scenario's stage and terrain.

Control runs at 20 Hz. Actions ``a`` in [-1, 1]^2 map to ``v`` in [0.1, 1.0] m/s and ``omega`` in
[-0.9, 0.9] rad/s and are smoothed by the paper's filter ``a~_t = 0.3 a_t + 0.7 a~_{t-1}`` before the wheel
velocity actuators receive them.
"""

from __future__ import annotations

import collections
import dataclasses
import hashlib
import math
from pathlib import Path

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control
from dm_control.suite import base
from dm_control.utils import containers
from dm_env import specs

from lecrop_torchrl.envs.crop_row_mjcf import (
    PARKED_Z,
    WORLD_PHYSICS,
    Slots,
    WorldPhysics,
    build_mjcf,
    slot_counts,
)
from lecrop_torchrl.envs.exposure import AutoExposure
from lecrop_torchrl.envs.field import Field, generate_field
from lecrop_torchrl.envs.lens import LensLeaves
from lecrop_torchrl.envs.lidar import Lidar
from lecrop_torchrl.envs.rows import STRAIGHT, RowDrift
from lecrop_torchrl.envs.scenario import Scenario, load_scenario
from lecrop_torchrl.envs.streaming import STREAM_AHEAD, STREAM_BEHIND, PlantStreamer, TileCuller
from lecrop_torchrl.envs.terrain import ground_height, terrain_extent, terrain_heights, write_terrain
from lecrop_torchrl.geometry.keypoints import row_keypoints
from lecrop_torchrl.paths import TASKS_DIR
from lecrop_torchrl.robot import (
    CONTROL_TIMESTEP,
    FILTER_NEW,
    OMEGA_RANGE,
    REST_COMMAND,
    ROBOT,
    V_RANGE,
    RobotSpec,
    filter_command,
    unscale_action,
)

SUITE = containers.TaggedTasks()

COLLISION_KINDS = ("none", "plant", "lane")
SLIP_COMPENSATION = 1.1  # wheel-speed gain for the measured yaw-rate loss of the tyres (docs/simulation.md)
# m above its resting height that a (re)spawned body is released from, level. On rough ground the restart from rest
# turns the robot by ~2 deg in its first metre whatever this is (0-5 mm, or the body tilted to the ground under its
# wheels): the wheels' traction differs while they spin up (docs/results/gap_mechanism/).
SPAWN_CLEARANCE = 0.005
NEAR_FIELD = (0.5, 4.0)  # m ahead of the camera: where the row keypoints' lines are fitted on drifting rows


@dataclasses.dataclass(frozen=True)
class RewardWeights:
    """The paper's logistic-gated reward: lambda, alpha, beta, gamma (CARL protocol)."""

    lam: float = 10.0
    alpha: float = 1.2
    beta: float = 0.6
    gamma: float = 30.0


def dynamics_digest(robot: RobotSpec = ROBOT, world: WorldPhysics = WORLD_PHYSICS) -> str:
    """A short digest of what sets the robot's motion: its spec, the world's physics settings, the command
    range, filter and wheel-speed gain. Evaluation caches key their runs on it, so a changed robot never
    re-uses runs driven by the old one. The robot's physical parameters and the ``<option>`` that
    :func:`build_mjcf` writes come from ``robot`` and ``world``
    (``test_robot_and_world_physics_come_from_their_specs``), so a change to one changes the digest."""
    spec = repr((robot, world, V_RANGE, OMEGA_RANGE, FILTER_NEW, SLIP_COMPENSATION, CONTROL_TIMESTEP))
    return hashlib.sha256(spec.encode()).hexdigest()[:12]


def paper_reward(cmd: np.ndarray, prev_cmd: np.ndarray, collided: bool, v_target: float,
                 w: RewardWeights = RewardWeights()) -> float:
    """r = exp(r_task) / (1 + exp(p_stab + p_col)) on the filtered commands (v, omega)."""
    v, om = cmd
    r_task = -w.lam * (v - v_target) ** 2
    p_stab = w.alpha * om**2 + w.beta * (abs(v - prev_cmd[0]) + abs(om - prev_cmd[1]))
    p_col = w.gamma * float(collided)
    return float(math.exp(r_task) / (1.0 + math.exp(p_stab + p_col)))


class Physics(dm_mujoco.Physics):
    """Crop-row physics with named quantities relative to the lane being driven.

    Offsets and headings are measured from the lane's *local* centre line, ``lane_y + drift(x)``, and its local
    direction (``drift``: the rows' common wander, :class:`~lecrop_torchrl.envs.rows.RowDrift`; straight rows by
    default).
    """

    lane_y: float = 0.0
    direction: float = 1.0  # +1 drives along +x, -1 along -x
    row_length: float = 1.0
    drift: RowDrift = STRAIGHT

    def render_front(self, height: int, width: int) -> np.ndarray:
        """The front camera's RGB image [height, width, 3] (uint8).

        What ``self.render(height, width, camera_id="front")`` draws, but the ``dm_control``
        ``Camera`` (and its ``MjvScene``, costly to allocate for this model) is built once per size and
        model and re-used, where ``Physics.render`` builds a new one on every call; and of the terrain's render
        tiles it draws only those in the camera's view, beyond FAR_TILE_DISTANCE in their coarse version (the
        ground is most of a frame's cost otherwise). Up to FAR_TILE_DISTANCE the pixels are the same as
        ``Physics.render``'s; beyond, the 50 cm far cells smooth bumps that span about a pixel.
        """
        key = (id(self.model.ptr), id(self.data.ptr), height, width)
        if getattr(self, "_front_camera_key", None) != key:
            self._front_camera = dm_mujoco.Camera(self, height, width, camera_id="front")
            self._front_culler = TileCuller(self, "front", height, width)
            self._front_camera_key = key
        culler = self._front_culler
        self.model.geom_group[culler.fine], self.model.geom_group[culler.coarse] = culler.groups(self)
        try:
            return self._front_camera.render()
        finally:
            culler.restore(self)

    def set_lane(self, lane_y: float, direction: float, row_length: float, drift: RowDrift = STRAIGHT):
        self.lane_y, self.direction, self.row_length = float(lane_y), float(direction), float(row_length)
        self.drift = drift

    def centre_line(self, x: float) -> tuple[float, float]:
        """World ``y`` of the lane's centre line at world ``x`` and its direction there (rad, for travel along +x)."""
        return self.lane_y + float(self.drift.offset(x)), math.atan(float(self.drift.slope(x)))

    def robot_pose(self) -> np.ndarray:
        """World (x, y, yaw) of the robot body."""
        q = self.data.qpos  # the robot's free joint is the first joint (qpos[0:7], qvel[0:6])
        x, y, w, qx, qy, qz = q[0], q[1], q[3], q[4], q[5], q[6]
        return np.array([x, y, math.atan2(2 * (w * qz + qx * qy), 1 - 2 * (qy**2 + qz**2))])

    def turn_robot(self, angle: float) -> None:
        """Rotate the robot about the vertical through its body origin by ``angle`` (rad, + counter-clockwise).

        A heading disturbance for recovery tests: the body velocity turns with the body, so the robot keeps
        driving, now in the new direction.
        """
        half = 0.5 * angle
        w, x, y, z = self.data.qpos[3:7]
        c, s = math.cos(half), math.sin(half)  # (c, 0, 0, s) * q: a world-frame yaw applied to the orientation
        self.data.qpos[3:7] = [c * w - s * z, c * x - s * y, c * y + s * x, c * z + s * w]
        vx, vy = self.data.qvel[0], self.data.qvel[1]  # the free joint's linear velocity is in the world frame
        ca, sa = math.cos(angle), math.sin(angle)
        self.data.qvel[0], self.data.qvel[1] = ca * vx - sa * vy, sa * vx + ca * vy
        self.forward()

    def roll_pitch(self) -> np.ndarray:
        """Body roll and pitch (rad)."""
        w, x, y, z = self.data.qpos[3:7]
        roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x**2 + y**2))
        pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
        return np.array([roll, pitch])

    def lateral_offset(self) -> float:
        """Signed distance of the body centre from the local lane centre line, + to the robot's left."""
        x, y, _ = self.robot_pose()
        centre, angle = self.centre_line(x)
        return self.direction * (y - centre) * math.cos(angle)

    def heading_error(self) -> float:
        """Yaw relative to the local travel direction of the lane, + counter-clockwise, wrapped to (-pi, pi]."""
        x, _, yaw = self.robot_pose()
        yaw = yaw - self.centre_line(x)[1] - (0.0 if self.direction > 0 else math.pi)
        return math.atan2(math.sin(yaw), math.cos(yaw))

    def along_row(self) -> float:
        """Distance along the row from the start end in the travel direction (m)."""
        x = self.robot_pose()[0]
        return x if self.direction > 0 else self.row_length - x

    def body_velocity(self) -> np.ndarray:
        """Forward speed (m/s) and yaw rate (rad/s) of the body."""
        vel = self.data.qvel
        yaw = self.robot_pose()[2]
        return np.array([vel[0] * math.cos(yaw) + vel[1] * math.sin(yaw), vel[5]])

    def set_wheel_command(self, v: float, omega: float, robot: RobotSpec = ROBOT):
        """Differential-drive wheel speeds (rad/s) for a unicycle command."""
        half = SLIP_COMPENSATION * omega * robot.track / 2
        self.data.ctrl[:] = [(v - half) / robot.wheel_radius, (v + half) / robot.wheel_radius]

    def wheel_saturation(self) -> np.ndarray:
        """|actuator force| / force limit per wheel, in [0, 1]."""
        lim = np.abs(self.model.actuator_forcerange[:, 1])
        return np.abs(self.data.actuator_force) / lim

    def plant_contact(self, plant_geoms: tuple[int, int]) -> bool:
        """Whether any active contact involves a plant slot geom (ids in [lo, hi))."""
        n = self.data.ncon
        if n == 0:
            return False
        g = np.stack([self.data.contact.geom1[:n], self.data.contact.geom2[:n]])
        lo, hi = plant_geoms
        return bool(np.any((g >= lo) & (g < hi)))

    def camera_pose_lane(self) -> tuple[np.ndarray, np.ndarray]:
        """Front-camera centre and rotation (columns: right, down, forward) in the *lane* frame."""
        pos = self.named.data.cam_xpos["front"].copy()
        mat = self.named.data.cam_xmat["front"].reshape(3, 3)
        # MuJoCo camera axes: x right, y up, -z forward -> right, down, forward.
        rot_w = np.stack([mat[:, 0], -mat[:, 1], -mat[:, 2]], axis=1)
        d = self.direction
        to_lane = np.diag([d, d, 1.0])  # reverse driving mirrors x and y
        # The lane frame at the camera: straight along the centre line's chord over the near field the row keypoints
        # describe (0.5-4 m ahead; the rows' whole line where they are straight).
        near, far = pos[0] + d * NEAR_FIELD[0], pos[0] + d * NEAR_FIELD[1]
        y_near, y_far = (self.centre_line(x)[0] for x in (near, far))
        slope = (y_far - y_near) / (far - near)
        angle = math.atan(slope)
        c, s = math.cos(angle), math.sin(angle)
        centre = y_near + slope * (pos[0] - near)
        local = np.array([pos[0] - (0.0 if d > 0 else self.row_length), (pos[1] - centre) * c, pos[2]])
        unrotate = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        return to_lane @ local, to_lane @ unrotate @ rot_w


class CropRow(base.Task):
    """Drive along the lane at ``v_target`` without touching plants or leaving the lane.

    ``spawn_x`` (metres along the row, set before a reset) restarts the robot at the lane centre there,
    heading along the row, keeping the field: the paper's reset after a collision. ``spawn_offset`` and
    ``spawn_heading`` (rad) place it off the centre line instead (used to render backbone training data).
    """

    def __init__(self, scenario: Scenario, *, lane: int | None = None, direction: int = 1, v_target: float = 0.9,
                 reward_weights: RewardWeights = RewardWeights(), grace_steps: int = 10,
                 max_distance: float = 120.0, lidar: bool = False, random=None):
        super().__init__(random=random)
        if direction not in (1, -1):
            raise ValueError(f"direction must be +1 or -1, got {direction!r}")
        self.scenario = scenario
        self.lane = scenario.start_lane if lane is None else int(lane)
        if not 0 <= self.lane < scenario.num_rows - 1:
            raise ValueError(f"lane {self.lane} outside [0, {scenario.num_rows - 2}] for {scenario.source}")
        self.direction = direction
        self.v_target = v_target
        self.weights = reward_weights
        self.grace_steps = grace_steps
        self.max_distance = max_distance
        self.use_lidar = lidar
        lo, hi = self.lane - 1, self.lane + 2  # the lane's rows and the next row out on each side
        self.rows = range(max(lo, 0), min(hi, scenario.num_rows - 1) + 1)
        self.field: Field | None = None
        self.spawn_x: float | None = None
        self.spawn_offset, self.spawn_heading = 0.0, 0.0  # pose at spawn_x (m, rad); the lane centre by default
        self._streamer: PlantStreamer | None = None
        self._lidar: Lidar | None = None
        self._lens: LensLeaves | None = None  # the leaf across the camera's lens (canopy.lens_drag)
        self._lens_geom = -1
        self._lens_run_in = False
        self.exposure = AutoExposure(scenario.light["exposure_target"])

    # -- episode ---------------------------------------------------------------------------------------------
    def attach(self, physics: Physics, slots: Slots):
        """Bind the geom slots of ``physics`` (called once by :func:`make_environment`)."""
        self._streamer = PlantStreamer(physics, slots, oriented=WORLD_PHYSICS.oriented_slots)
        self._lidar = Lidar(physics) if self.use_lidar else None
        if slots.lens:
            self._lens_geom = physics.model.name2id("lens_leaf", "geom")
            physics.model.geom_sameframe[self._lens_geom] = 0  # placed with an orientation (see PlantStreamer)
        s = self.scenario
        self._heights = terrain_heights(s)
        self._extent = terrain_extent(s)
        if self._heights.any():
            write_terrain(physics.model, self._heights, self._extent)

    def initialize_episode(self, physics: Physics):
        s = self.scenario
        if self.field is None or (s.randomize and self.spawn_x is None):
            seed = int(self.random.randint(0, 2**31 - 1))
            self.field = generate_field(s, np.random.default_rng(seed), self.rows)
            self._streamer.set_field(self.field)
            self._lens = LensLeaves(self.field) if self._lens_geom >= 0 else None
        physics.set_lane(s.lane_center(self.lane), self.direction, s.row_length, self.field.drift)
        if self.spawn_x is None:
            along = 0.3
            offset = self.random.uniform(*s.start["offset"])
            heading = math.radians(self.random.uniform(*s.start["heading"]))
        else:
            along = float(np.clip(self.spawn_x, 0.0, s.row_length))
            offset, heading = self.spawn_offset, self.spawn_heading
        self.spawn_x, self.spawn_offset, self.spawn_heading = None, 0.0, 0.0
        d = self.direction
        x = along if d > 0 else s.row_length - along
        centre, angle = physics.centre_line(x)
        y = centre + d * offset / math.cos(angle)
        yaw = heading + angle + (0.0 if d > 0 else math.pi)
        z = self.ground_height(x, y) + ROBOT.body_z + SPAWN_CLEARANCE
        physics.named.data.qpos["robot"] = [x, y, z, math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]
        physics.named.data.qvel["robot"] = 0.0
        self._streamer.update(physics, x, d, force=True)
        self.start_along = along
        self.steps = 0
        self.cmd = np.array(REST_COMMAND)  # filtered command: at rest, no turn
        self.prev_cmd = self.cmd.copy()
        self.collision_kind = 0
        self.exposure.reset()
        self._lens_run_in = True  # the camera's pose is known once the reset's kinematics have run

    def _update_lens(self, physics: Physics) -> None:
        """Move the leaf on the lens with the camera (after a spawn, replay the approach first) and place its
        geom, in the model and in this frame's kinematics (the renderer draws ``geom_xpos`` as it is now)."""
        if self._lens is None:
            return
        cam_pos = physics.named.data.cam_xpos["front"].copy()
        cam_mat = physics.named.data.cam_xmat["front"].reshape(3, 3)
        if self._lens_run_in:
            self._lens.run_in(cam_pos, -cam_mat[:, 2])
            self._lens_run_in = False
        else:
            self._lens.move(cam_pos)
        cam = ROBOT.camera
        placed = self._lens.placement(cam_pos, cam_mat, cam.fovy_deg, cam.width / cam.height)
        m, d, g = physics.model, physics.data, self._lens_geom
        if placed is None:
            m.geom_pos[g] = d.geom_xpos[g] = (0.0, 0.0, PARKED_Z)
            return
        pos, mat, size, rgba = placed
        m.geom_pos[g] = d.geom_xpos[g] = pos
        d.geom_xmat[g] = mat.reshape(-1)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, mat.reshape(-1))
        m.geom_quat[g] = quat
        m.geom_size[g] = size
        m.geom_rbound[g] = float(np.linalg.norm(size))
        m.geom_rgba[g] = rgba

    def ground_height(self, x: float, y: float) -> float:
        """Terrain height (m) under world (x, y), bilinear in the height map."""
        return float(ground_height(self._heights, self._extent, x, y))

    def front_frame(self, physics: Physics, height: int, width: int) -> np.ndarray:
        """The front camera's frame as the robot's camera delivers it: rendered, then auto-exposed."""
        return self.exposure(physics.render_front(height, width))

    # -- control ---------------------------------------------------------------------------------------------
    def action_spec(self, physics):
        return specs.BoundedArray((2,), np.float64, -1.0, 1.0, name="action")

    def before_step(self, action, physics: Physics):
        self.prev_cmd = self.cmd
        self.cmd = filter_command(self.cmd, action)
        physics.set_wheel_command(*self.cmd)

    def after_step(self, physics: Physics):
        self.steps += 1
        x = physics.robot_pose()[0]
        self._streamer.update(physics, x, self.direction)
        self.collision_kind = 0
        if self.steps > self.grace_steps:
            if physics.plant_contact(self._streamer.plant_range):
                self.collision_kind = 1
            elif abs(physics.lateral_offset()) > self.scenario.row_spacing / 2:
                self.collision_kind = 2

    def get_reward(self, physics):
        return paper_reward(self.cmd, self.prev_cmd, self.collision_kind > 0, self.v_target, self.weights)

    def get_termination(self, physics: Physics):
        if self.collision_kind:
            return 0.0
        along = physics.along_row()
        if along >= self.scenario.row_length - 0.3 or along - self.start_along >= self.max_distance:
            return 1.0
        return None

    # -- observations ----------------------------------------------------------------------------------------
    def get_observation(self, physics: Physics):
        s, d = self.scenario, self.direction
        pose = physics.robot_pose()
        along = pose[0] if d > 0 else s.row_length - pose[0]
        left_row, right_row = (self.lane + 1, self.lane) if d > 0 else (self.lane, self.lane + 1)
        cam_pos, cam_rot = physics.camera_pose_lane()
        half = s.row_spacing / 2
        kps = row_keypoints(cam_pos, cam_rot, np.array([half, -half, 3 * half, -3 * half]), ROBOT.camera)
        cam_along = along + ROBOT.camera.mount_x
        vel = physics.data.qvel
        obs = collections.OrderedDict()
        obs["prev_action"] = unscale_action(self.cmd)
        obs["offset"] = physics.lateral_offset()
        obs["heading_error"] = physics.heading_error()
        obs["x_along_row"] = along
        obs["roll_pitch"] = physics.roll_pitch()
        obs["pose"] = pose
        obs["velocity"] = np.array([vel[0] * math.cos(pose[2]) + vel[1] * math.sin(pose[2]), vel[5]])
        obs["command"] = self.cmd.copy()
        obs["keypoints"] = kps[:3]
        obs["outer_keypoints"] = kps[3:]
        obs["visibility"] = self._visibility(cam_along, left_row, right_row)
        obs["occlusion"] = self._occlusion(cam_along, left_row, right_row)
        obs["in_gap"] = np.array([self.field.in_gap(r, self._world_x(along)) for r in (left_row, right_row)])
        obs["collision_kind"] = self.collision_kind
        obs["wheel_saturation"] = physics.wheel_saturation()
        sensors = physics.data.sensordata  # gyro(3), accelerometer(3), orientation(4), wheel speeds(2)
        obs["gyro"] = sensors[0:3].copy()
        obs["accelerometer"] = sensors[3:6].copy()
        obs["orientation"] = sensors[6:10].copy()
        obs["wheel_speed"] = sensors[10:12].copy()
        obs["noise_seed"] = int(self.random.randint(0, 2**31 - 1))
        if self._lidar is not None:
            obs["lidar"] = self._lidar.scan(physics)
        self._update_lens(physics)
        return obs

    def _world_x(self, along: float) -> float:
        return along if self.direction > 0 else self.scenario.row_length - along

    def _visibility(self, cam_along: float, left_row: int, right_row: int) -> np.ndarray:
        """Fraction of expected plants present: rows in the near field (0.3-3 m), VP in the far field (3-10 m)."""
        s, f = self.scenario, self.field

        def frac(row, a0, a1):
            lo, hi = sorted((self._world_x(cam_along + a0), self._world_x(cam_along + a1)))
            a1c = min(cam_along + a1, s.row_length) - max(cam_along + a0, 0.0)
            expected = max(a1c, 0.0) / s.plant_spacing
            return min(f.plants_present(row, lo, hi) / expected, 1.0) if expected > 0.5 else 0.0

        left, right = frac(left_row, 0.3, 3.0), frac(right_row, 0.3, 3.0)
        vp = 0.5 * (frac(left_row, 3.0, 10.0) + frac(right_row, 3.0, 10.0))
        return np.array([max(vp, 0.5 * (left + right)), left, right])

    def _occlusion(self, cam_along: float, left_row: int, right_row: int) -> float:
        """How much leaves cover the camera's near view: 1 - exp(-covered length / 0.4 m)."""
        f = self.field
        if not f.leaf_occludes.any():
            return 0.0
        lo, hi = sorted((self._world_x(cam_along), self._world_x(cam_along + 1.2)))
        plant = f.leaf_plant
        lane_y = self.scenario.lane_center(self.lane)
        into_lane = np.sign(np.sin(f.leaf_yaw)) == np.sign(lane_y - f.y[plant])
        near = (f.leaf_occludes & into_lane & (f.x[plant] >= lo) & (f.x[plant] <= hi)
                & np.isin(f.row[plant], (left_row, right_row)))
        return float(1.0 - math.exp(-f.leaf_length[near].sum() / 0.4))


def make_environment(scenario: Scenario | str | Path, *, lane: int | None = None, direction: int = 1,
                     max_steps: int | None = 500, v_target: float = 0.9, grace_steps: int = 10,
                     max_distance: float = 120.0, lidar: bool = False, seed: int | None = None,
                     reward_weights: RewardWeights = RewardWeights()) -> control.Environment:
    """A dm_control ``Environment`` for a scenario (a :class:`Scenario` or a YAML path)."""
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    task = CropRow(scenario, lane=lane, direction=direction, v_target=v_target, reward_weights=reward_weights,
                   grace_steps=grace_steps, max_distance=max_distance, lidar=lidar,
                   random=np.random.RandomState(scenario.seed if seed is None else seed))
    slots = slot_counts(scenario, STREAM_BEHIND + STREAM_AHEAD + 2.0, len(task.rows))
    physics = Physics.from_xml_string(build_mjcf(scenario, terrain_heights(scenario), slots))
    task.attach(physics, slots)
    time_limit = float("inf") if max_steps is None else max_steps * CONTROL_TIMESTEP
    return control.Environment(physics, task, time_limit=time_limit, control_timestep=CONTROL_TIMESTEP)


def _suite_task(name: str):
    def factory(time_limit=None, random=None, environment_kwargs=None):
        kwargs = dict(environment_kwargs or {})
        if time_limit is not None:
            kwargs["max_steps"] = int(round(time_limit / CONTROL_TIMESTEP))
        if isinstance(random, int):
            kwargs["seed"] = random
        return make_environment(TASKS_DIR / f"{name}.yaml", **kwargs)

    factory.__name__ = name
    factory.__doc__ = f"The ``{name}`` scenario of ``tasks/{name}.yaml``."
    return factory


#: The training world is the benchmarking task; every other scenario file is a task of its own.
BENCHMARKING = ("train_cylinders",)

for _path in sorted(TASKS_DIR.glob("*.yaml")):
    SUITE.add(*(("benchmarking",) if _path.stem in BENCHMARKING else ()))(_suite_task(_path.stem))
