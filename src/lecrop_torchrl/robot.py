"""The robot: its spec (TerraSentia-sized body, wheels, camera mount) and the paper's command interface.

Shared by the simulator (which builds and drives the body), the controllers (which plan in its command space)
and the robot-side controller (which must not import the simulator), so it sits below all of them.

Control runs at 20 Hz. Actions ``a`` in [-1, 1]^2 map to ``v`` in [0.1, 1.0] m/s and ``omega`` in
[-0.9, 0.9] rad/s and are smoothed by the paper's filter ``a~_t = 0.3 a_t + 0.7 a~_{t-1}``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from lecrop_torchrl.geometry.camera import CameraModel

CONTROL_TIMESTEP = 0.05  # 20 Hz
V_RANGE = (0.1, 1.0)  # m/s
OMEGA_RANGE = (-0.9, 0.9)  # rad/s
FILTER_NEW = 0.3  # a~_t = 0.3 a_t + 0.7 a~_{t-1}
REST_COMMAND = (V_RANGE[0], 0.0)  # the filter's state after a reset: slowest speed, no turn


@dataclasses.dataclass(frozen=True)
class RobotSpec:
    """Geometry of the skid-steer robot and its sensors (TerraSentia-like)."""

    length: float = 0.54
    width: float = 0.32
    chassis_height: float = 0.2
    clearance: float = 0.06
    mass: float = 12.0
    wheel_radius: float = 0.09
    wheel_mass: float = 0.6
    track: float = 0.26
    wheel_width: float = 0.05
    caster_x: float = 0.2
    caster_radius: float = 0.04
    caster_stiffness: float = 2000.0  # N/m, the casters' vertical springs
    caster_preload: float = 0.01  # m the springs' rest lengths reach below the ground: they press the casters down
    caster_travel: float = 0.04  # m a caster can rise (the slide's upper stop)
    caster_damping: float = 40.0  # N s/m
    wheel_torque: float = 12.0  # N m per wheel (actuator force limit)
    wheel_kv: float = 20.0  # velocity-actuator gain (N m per rad/s)
    wheel_armature: float = 0.02  # kg m^2: the gear motor's rotor inertia reflected onto each wheel hinge
    wheel_damping: float = 0.02  # N m s/rad, the wheel hinges' viscous friction
    wheel_speed_limit: float = 20.0  # rad/s, the velocity actuators' control range
    tyre_friction: tuple[float, float, float] = (1.0, 0.02, 0.001)  # sliding, torsional, rolling
    caster_mass: float = 0.2
    caster_lift: float = 0.008  # m the casters' bodies are built above ground contact (the springs push them down)
    caster_drop: float = 0.02  # m a caster can fall (the slide's lower stop)
    camera: CameraModel = CameraModel()

    @property
    def body_z(self) -> float:
        """Height of the body frame above the ground when resting on its wheels."""
        return self.wheel_radius


ROBOT = RobotSpec()


def scale_action(a: np.ndarray) -> np.ndarray:
    """Normalised [-1, 1]^2 action -> physical (v, omega)."""
    a = np.clip(np.asarray(a, float), -1.0, 1.0)
    v = V_RANGE[0] + (a[..., 0] + 1.0) * 0.5 * (V_RANGE[1] - V_RANGE[0])
    w = OMEGA_RANGE[0] + (a[..., 1] + 1.0) * 0.5 * (OMEGA_RANGE[1] - OMEGA_RANGE[0])
    return np.stack([v, w], axis=-1)


def unscale_action(cmd: np.ndarray) -> np.ndarray:
    """Physical (v, omega) -> normalised [-1, 1]^2 action (inverse of :func:`scale_action`)."""
    cmd = np.asarray(cmd, float)
    a0 = 2.0 * (cmd[..., 0] - V_RANGE[0]) / (V_RANGE[1] - V_RANGE[0]) - 1.0
    a1 = 2.0 * (cmd[..., 1] - OMEGA_RANGE[0]) / (OMEGA_RANGE[1] - OMEGA_RANGE[0]) - 1.0
    return np.clip(np.stack([a0, a1], axis=-1), -1.0, 1.0)


def filter_command(command: np.ndarray, action: np.ndarray) -> np.ndarray:
    """The paper's command filter: ``c_t = 0.3 scale(a_t) + 0.7 c_{t-1}`` in physical units (v, omega).

    ``command`` is the filter's state (start from :data:`REST_COMMAND`), ``action`` the normalised action;
    the simulator applies it before every physics step and the robot-side controller before every command.
    """
    return FILTER_NEW * scale_action(action) + (1.0 - FILTER_NEW) * np.asarray(command, float)
