"""The robot-side LeCropFollow controller (camera frame in, command out), its ONNX export and runtime, ROS 2 bags.

Nothing here imports the simulator (``lecrop_torchrl.envs``, dm_control, MuJoCo): a robot runs
:class:`Controller` with torch (or onnxruntime for the networks), numpy and the checkpoints alone.
"""

from .controller import RUNTIMES, Controller, ControlStep

__all__ = ["RUNTIMES", "ControlStep", "Controller"]
