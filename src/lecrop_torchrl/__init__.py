"""LeCropFollow on TorchRL: latent-space planning (TD-MPC2) over row-keypoint heatmaps.

Importing the package sets the offscreen OpenGL backend once for every entry point (recipes, tests,
notebooks): dm_control and PyOpenGL read ``MUJOCO_GL`` / ``PYOPENGL_PLATFORM`` when they are first imported,
and only EGL renders offscreen on a machine without a display. A value already set in the environment wins.
"""

import os as _os
import sys as _sys

_os.environ.setdefault("MUJOCO_GL", "egl")
_os.environ.setdefault("PYOPENGL_PLATFORM", _os.environ["MUJOCO_GL"] if _os.environ["MUJOCO_GL"] in ("egl", "osmesa") else "egl")
if "dm_control._render" in _sys.modules and _sys.modules["dm_control._render"].BACKEND != _os.environ["MUJOCO_GL"]:
    import warnings as _warnings

    _warnings.warn(
        "dm_control was imported before lecrop_torchrl with MUJOCO_GL unset or different: offscreen rendering may "
        "fail. Import lecrop_torchrl first or set MUJOCO_GL=egl in the environment.",
        RuntimeWarning,
        stacklevel=2,
    )

__version__ = "0.1.0"
