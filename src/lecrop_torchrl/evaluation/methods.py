"""Navigation methods by name: each gives a policy (TensorDict -> action) and what its env must provide.

A policy may keep state across steps (warm starts, odometry); it must reset that state where the input
carries ``is_init`` = True (``make_env`` appends TorchRL's ``InitTracker``), which is also the case after a
field-protocol reset at a collision. A policy whose resets draw random numbers (odometry and range noise, sampled
actions) also offers ``start_run(seed)``: :func:`start_run` calls it before each run, so that a run's noise depends
on its own seed and not on which runs the same process drove before it.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from typing import Any

from lecrop_torchrl.baselines.common import default_visual_perception
from lecrop_torchrl.baselines.cropfollow import cfpp_policy, cfpp_sampling_policy
from lecrop_torchrl.baselines.crow import crow_policy
from lecrop_torchrl.baselines.oracle import oracle_policy
from lecrop_torchrl.planning.lecropfollow import lecropfollow_policy


@dataclasses.dataclass(frozen=True)
class MethodSpec:
    """What a method needs: ``make_env(perception=..., lidar=...)`` and a policy factory."""

    perception: str  # "analytic" | "backbone" | "none"
    factory: Callable[..., Any]
    lidar: bool = False
    description: str = ""


METHODS: dict[str, MethodSpec] = {
    "oracle": MethodSpec("none", oracle_policy, description="privileged tracking of the true offset and heading"),
    # G1/G2 read the backbone heatmaps as in the paper; until checkpoints/rowfollownet/model.pt exists they
    # default to the analytic surrogate (the factory prints a warning; navigate.py perception=... forces one).
    "cfpp": MethodSpec(default_visual_perception(), cfpp_policy,
                       description="G1 CropFollow++: argmax keypoints -> heading/offset -> unicycle MPC"),
    "cfpp_sampling": MethodSpec(default_visual_perception(), cfpp_sampling_policy,
                                description="G2 CropFollow++ keypoints -> MPPI (Gaussian sampling) on the unicycle"),
    "crow": MethodSpec("none", crow_policy, lidar=True,
                       description="G3 CROW-style LiDAR: 3x3 m odometry window, RANSAC row lines, unicycle MPC"),
    # LeCropFollow and the paper's ablation (L3 full / L2 h1 / L1 prior), on the backbone's heatmaps
    "lecropfollow": MethodSpec("backbone", functools.partial(lecropfollow_policy, mode="full"),
                               description="L3 TD-MPC2 MPPI (H=3) in the world model over the full heatmap"),
    "lecropfollow_h1": MethodSpec("backbone", functools.partial(lecropfollow_policy, mode="h1"),
                                  description="L2 ablation: one-step MPPI (H=1) + terminal value"),
    "lecropfollow_prior": MethodSpec("backbone", functools.partial(lecropfollow_policy, mode="prior"),
                                     description="L1 ablation: the policy prior alone, no planning"),
}


def start_run(policy: Any, seed: int) -> None:
    """Start a new run of ``policy`` (a method's policy, or its module inside a ``TensorDictModule``) from ``seed``:
    its state is reset (``reset()``, where it has one) and its noise streams restart, as in a fresh process.
    Policies without random state need nothing more."""
    if hasattr(policy, "reset"):
        policy.reset()
    for obj in (policy, getattr(policy, "module", None)):
        if hasattr(obj, "start_run"):
            obj.start_run(int(seed))
            return


def make_policy(method: str, **options: Any):
    """The policy of ``method`` and its :class:`MethodSpec`."""
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; available: {sorted(METHODS)}")
    spec = METHODS[method]
    return spec.factory(**options), spec
