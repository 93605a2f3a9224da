"""MJCF builder of the ``crop_row`` domain: ground, a TerraSentia-sized skid-steer robot and plant geom slots.

The robot (0.54 m x 0.32 m, 13 kg) is a free body with two driven wheel hinges (velocity actuators with force
limits, so wheel slip, saturation and terrain act physically) and two frictionless support casters: a
differential-drive layout in the TerraSentia footprint. A four-wheel skid-steer layout was tried first; under
MuJoCo's soft Coulomb contacts its lateral tyre scrub held the yaw rate to 0.03-0.2 rad/s for 0.9 commanded
(docs/simulation.md), so it could not follow the unicycle commands the paper's policy emits. The plants are a fixed pool of static
world geoms ("slots") that :class:`~lecrop_torchrl.envs.streaming.PlantStreamer` moves to the plants near the
robot. Contact bits: ground=1, wheels=2, chassis=4, plants=8; wheels touch only the ground and the chassis
box is what touches plants, so a plant contact is a body contact.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from lecrop_torchrl.envs.field import LEAVES_PER_PLANT, SOIL_RGB
from lecrop_torchrl.envs.scenario import Scenario
from lecrop_torchrl.envs.terrain import FAR_TILE_CELLS, terrain_extent, terrain_tiles
from lecrop_torchrl.robot import ROBOT, RobotSpec

GROUND, WHEEL, CHASSIS, PLANT = 1, 2, 4, 8
PARKED_Z = -20.0  # unused slots wait far below the ground
HIDDEN_GROUP = 3  # geom group MuJoCo's default render options leave out
WHEELS = ("left", "right")


@dataclasses.dataclass(frozen=True)
class WorldPhysics:
    """The simulation settings that, with the :class:`RobotSpec`, set how the robot moves."""

    timestep: float = 0.005  # s per physics step
    integrator: str = "implicitfast"
    cone: str = "pyramidal"
    ground_friction: tuple[float, float, float] = (0.9, 0.02, 0.001)  # sliding, torsional, rolling
    # MuJoCo's midphase culls a body's geoms with a bounding-volume tree built when the model compiles; the plant
    # slots are world-body geoms the streamer moves at run time (they compile parked 20 m below the ground), so with
    # the midphase the chassis never touched a stalk. Without it every pair the broadphase passes is tested on the
    # geoms' current bounding spheres: a stalk touched is a collision.
    midphase: bool = False
    # The streamed slots compile unrotated, which MuJoCo marks as fixed to the world's frame; with this set the
    # streamer clears that mark, so their orientations (leaf directions, leaning stalks) reach collisions and rays.
    oriented_slots: bool = True


WORLD_PHYSICS = WorldPhysics()

#: the ground texture's checker colours: the stage's soil and a darker tone of it
_GROUND_DARK = {"cylinders": (0.5, 0.5, 0.47), "flowering": (0.26, 0.2, 0.13), "harvested": (0.52, 0.42, 0.3)}


@dataclasses.dataclass(frozen=True)
class Slots:
    """How many geom slots of each kind the MJCF holds (the streamer fills them with what is near the robot)."""

    plants: int
    leaves: int
    canopy: int = 0
    clutter: int = 0
    flecks: int = 0
    lens: int = 0  # 1: a leaf across the camera's lens can be drawn (canopy.lens_drag)


def slot_counts(scenario: Scenario, window: float, n_rows: int) -> Slots:
    """How many slots a window of ``window`` metres over ``n_rows`` rows needs (with a margin for the draws)."""
    s = scenario
    per_row = int(math.ceil(window / max(s.plant_spacing - s.plant_spacing_jitter, 1e-3))) + 2
    per_row = int(math.ceil(per_row * (1.0 + s.planting["double_prob"])))
    plants = per_row * n_rows
    canopy_each = int(s.canopy["leaves_per_plant"]) if s.canopy["closure"] > 0 and s.stage != "cylinders" else 0
    area = window * s.row_spacing * max(n_rows - 1, 0)  # the lanes inside the window

    def pool(per_m2: float, extra: float = 0.0) -> int:
        mean = per_m2 * area + extra
        return int(math.ceil(mean + 4.0 * math.sqrt(mean) + 4.0)) if mean > 0 else 0  # Poisson counts, 4 sigma

    g = s.ground_cover
    gap_sun = s.light["gap_sun_per_m2"] * window * s.row_spacing * 2.0  # up to two openings in the window
    lens = int(canopy_each > 0 and s.canopy["lens_drag"][1] > 0)
    return Slots(plants, plants * LEAVES_PER_PLANT[s.stage], plants * canopy_each,
                 pool(g["weeds_per_m2"] + g["residue_per_m2"]), pool(s.light["flecks_per_m2"] * 1.5, gap_sun), lens)


def build_mjcf(scenario: Scenario, heights: np.ndarray, slots: Slots, robot: RobotSpec = ROBOT,
               world: WorldPhysics = WORLD_PHYSICS) -> str:
    """The MJCF XML string for ``scenario`` with the given terrain height map and slot counts."""
    r = robot
    ground_friction, tyre_friction = (" ".join(map(str, f)) for f in (world.ground_friction, r.tyre_friction))
    g1, g2 = (" ".join(f"{c:g}" for c in rgb) for rgb in (SOIL_RGB[scenario.stage], _GROUND_DARK[scenario.stage]))
    x0, x1, y0, y1 = terrain_extent(scenario)
    flat = not np.any(heights)
    hmax = float(heights.max()) if not flat else 0.0
    if flat:
        ground_asset = ""
        ground = (f'<geom name="ground" type="plane" pos="{(x0 + x1) / 2} {(y0 + y1) / 2} 0" '
                  f'size="{(x1 - x0) / 2} {(y1 - y0) / 2} 0.1" material="ground" '
                  f'contype="{GROUND}" conaffinity="{WHEEL | CHASSIS}" friction="{ground_friction}"/>')
    else:
        # One height field for contacts, never drawn, and the same surface cut into render tiles (no contacts),
        # each also in a coarse far version: ``Physics.render_front`` culls tiles outside the camera's view
        # and draws the far version beyond FAR_TILE_DISTANCE. Drawn whole, the ~100 k-cell field is most of a
        # frame's cost on a Mesa CPU thread, mostly in sub-pixel triangles far down the row.
        ny, nx = heights.shape
        dx, dy = (x1 - x0) / (nx - 1), (y1 - y0) / (ny - 1)
        zsize = max(hmax, 1e-3)
        assets = [f'<hfield name="terrain" nrow="{ny}" ncol="{nx}" size="{(x1 - x0) / 2} {(y1 - y0) / 2} {zsize} 0.1"/>']
        geoms = [f'<geom name="ground" type="hfield" hfield="terrain" pos="{(x0 + x1) / 2} {(y0 + y1) / 2} 0" '
                 f'group="{HIDDEN_GROUP}" contype="{GROUND}" conaffinity="{WHEEL | CHASSIS}" friction="{ground_friction}"/>']
        for k, (r0, r1, c0, c1) in enumerate(terrain_tiles(heights.shape)):
            assets.append(f'<hfield name="terrain_tile{k}" nrow="{r1 - r0 + 1}" ncol="{c1 - c0 + 1}" '
                          f'size="{(c1 - c0) * dx / 2} {(r1 - r0) * dy / 2} {zsize} 0.1"/>')
            assets.append(f'<hfield name="terrain_far{k}" nrow="{FAR_TILE_CELLS + 1}" ncol="{FAR_TILE_CELLS + 1}" '
                          f'size="{(c1 - c0) * dx / 2} {(r1 - r0) * dy / 2} {zsize} 0.1"/>')
            for name, group in ((f"tile{k}", 0), (f"far{k}", HIDDEN_GROUP)):
                geoms.append(f'<geom name="ground_{name}" type="hfield" hfield="terrain_{name}" group="{group}" '
                             f'pos="{x0 + (c0 + c1) * dx / 2} {y0 + (r0 + r1) * dy / 2} 0" material="ground" '
                             f'contype="0" conaffinity="0"/>')
        ground_asset, ground = "\n    ".join(assets), "\n    ".join(geoms)

    cam = r.camera
    pitch = math.radians(cam.pitch_deg)
    # MuJoCo cameras look along their -z axis with +y up: x axis = robot right, y axis = up tilted forward.
    cam_x_axis = (0.0, -1.0, 0.0)
    cam_y_axis = (math.sin(pitch), 0.0, math.cos(pitch))
    cam_z = cam.mount_height - r.body_z
    wheels = []
    for name, side in (("left", 1), ("right", -1)):
        wheels.append(f"""
      <body name="wheel_{name}" pos="0 {side * r.track / 2} 0">
        <joint name="wheel_{name}" type="hinge" axis="0 1 0" damping="{r.wheel_damping}" armature="{r.wheel_armature}"/>
        <geom name="wheel_{name}" type="cylinder" size="{r.wheel_radius} {r.wheel_width / 2}" euler="1.5708 0 0"
              mass="{r.wheel_mass}" group="2" contype="{WHEEL}" conaffinity="{GROUND}"
              friction="{tyre_friction}" material="tyre"/>
      </body>""")
    for name, cx in (("front", r.caster_x), ("rear", -r.caster_x)):
        # Support casters: frictionless spheres (condim 1), so only the driven wheels steer the body, on a
        # sprung, preloaded vertical slide: rigid casters 0.2 m from the axle high-centred the body on bumpy
        # ground (the wheels spun in the air in a dip); soft unloaded springs let the wheels' torque reaction tip
        # the body by 13 deg (docs/simulation.md, Robot).
        wheels.append(f"""
      <body name="caster_{name}" pos="{cx} 0 {r.caster_radius - r.body_z + r.caster_lift}">
        <joint name="caster_{name}" type="slide" axis="0 0 1" range="{-r.caster_drop} {r.caster_travel}"
               stiffness="{r.caster_stiffness}" springref="{-r.caster_preload}" damping="{r.caster_damping}"/>
        <geom name="caster_{name}" type="sphere" size="{r.caster_radius}" mass="{r.caster_mass}" condim="1" group="2"
              contype="{WHEEL}" conaffinity="{GROUND}" material="tyre"/>
      </body>""")
    actuators = "\n".join(
        f'<velocity name="wheel_{n}" joint="wheel_{n}" kv="{r.wheel_kv}" ctrlrange="{-r.wheel_speed_limit} {r.wheel_speed_limit}" '
        f'forcerange="{-r.wheel_torque} {r.wheel_torque}" forcelimited="true"/>'
        for n in WHEELS)
    sensors = "\n".join(f'<jointvel name="wheel_{n}" joint="wheel_{n}"/>' for n in WHEELS)
    plants = "\n".join(
        f'<geom name="plant_{i}" type="cylinder" size="0.02 0.5" pos="0 0 {PARKED_Z}" contype="{PLANT}" '
        f'conaffinity="{CHASSIS}" group="1"/>' for i in range(slots.plants))
    # leaves, weeds and residue: seen by the camera and the LiDAR (group 1), soft (no contacts)
    leaves = "\n".join(
        f'<geom name="leaf_{i}" type="box" size="0.2 0.03 0.004" pos="0 0 {PARKED_Z}" contype="0" '
        f'conaffinity="0" group="1"/>' for i in range(slots.leaves))
    leaves += "".join(
        f'\n<geom name="canopy_{i}" type="ellipsoid" size="0.2 0.04 0.003" pos="0 0 {PARKED_Z}" contype="0" '
        f'conaffinity="0" group="1"/>' for i in range(slots.canopy))
    leaves += "".join(
        f'\n<geom name="clutter_{i}" type="ellipsoid" size="0.05 0.05 0.05" pos="0 0 {PARKED_Z}" contype="0" '
        f'conaffinity="0" group="1"/>' for i in range(slots.clutter))
    # sun flecks are light, not matter: group 2 (the camera draws it, the LiDAR's rays skip it)
    leaves += "".join(
        f'\n<geom name="fleck_{i}" type="ellipsoid" size="0.1 0.1 0.001" pos="0 0 {PARKED_Z}" contype="0" '
        f'conaffinity="0" group="2" material="fleck"/>' for i in range(slots.flecks))
    # a leaf across the lens (envs/lens.py places it in front of the camera): drawn by the camera only (group 2,
    # which the LiDAR's rays skip), no matter for contacts
    leaves += "".join(
        f'\n<geom name="lens_leaf" type="ellipsoid" size="0.1 0.04 0.001" pos="0 0 {PARKED_Z}" contype="0" '
        f'conaffinity="0" group="2"/>' for _ in range(slots.lens))
    light = scenario.light
    el, az = math.radians(light["sun_elevation_deg"]), math.radians(light["sun_azimuth_deg"])
    sun_dir = f"{math.cos(el) * math.cos(az):.6f} {math.cos(el) * math.sin(az):.6f} {-math.sin(el):.6f}"
    chassis_z = r.clearance + r.chassis_height / 2 - r.body_z
    return f"""
<mujoco model="crop_row_{scenario.stage}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{world.timestep}" integrator="{world.integrator}" cone="{world.cone}">
    <flag midphase="{'enable' if world.midphase else 'disable'}"/>
  </option>
  <statistic extent="10" center="0 0 0.5"/>  <!-- fixes the clip planes: znear 4 cm, zfar 60 m -->
  <size memory="20M"/>
  <visual>
    <quality shadowsize="0" offsamples="0" numslices="8" numstacks="4"/>
    <global offwidth="{max(cam.width, 640)}" offheight="{max(cam.height, 480)}"/>
    <headlight ambient="{light['ambient']} {light['ambient']} {light['ambient']}" diffuse="{light['diffuse']} {light['diffuse']} {light['diffuse']}" specular="0 0 0"/>
    <map znear="0.004" zfar="6"/>
  </visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.7 0.9" rgb2="0.9 0.93 0.97" width="64" height="64"/>
    <texture name="ground" type="2d" builtin="checker" rgb1="{g1}" rgb2="{g2}" width="256" height="256"
             mark="random" random="0.25" markrgb="{g2}"/>
    <material name="ground" texture="ground" texrepeat="40 40" texuniform="true"/>
    <material name="chassis" rgba="0.2 0.3 0.55 1"/>
    <material name="tyre" rgba="0.08 0.08 0.08 1"/>
    <material name="fleck" emission="0.4" specular="0"/>
    {ground_asset}
  </asset>
  <worldbody>
    <light name="sun" directional="true" pos="0 0 10" dir="{sun_dir}" diffuse="{light['sun']} {light['sun']} {light['sun']}" castshadow="false"/>
    {ground}
    <body name="robot" pos="0 0 {r.body_z + hmax + 0.02}">
      <freejoint name="robot"/>
      <geom name="chassis" type="box" size="{r.length / 2} {r.width / 2} {r.chassis_height / 2}"
            pos="0 0 {chassis_z}" mass="{r.mass}" material="chassis" group="2" contype="{CHASSIS}"
            conaffinity="{GROUND | PLANT}"/>
      <site name="imu" pos="0 0 {chassis_z}"/>
      <camera name="front" pos="{cam.mount_x} 0 {cam_z}" fovy="{cam.fovy_deg}"
              xyaxes="{' '.join(f'{v:.6f}' for v in cam_x_axis + cam_y_axis)}"/>
      {''.join(wheels)}
    </body>
    {plants}
    {leaves}
  </worldbody>
  <actuator>
    {actuators}
  </actuator>
  <sensor>
    <gyro name="gyro" site="imu"/>
    <accelerometer name="accelerometer" site="imu"/>
    <framequat name="orientation" objtype="site" objname="imu"/>
    {sensors}
  </sensor>
</mujoco>
"""
