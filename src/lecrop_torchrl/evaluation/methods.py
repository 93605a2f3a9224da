"""Navigation methods by name: each gives a policy (TensorDict -> action) and what its env must provide.

A policy may keep state across steps (warm starts, odometry); it must reset that state where the input
carries ``is_init`` = True (``make_env`` appends TorchRL's ``InitTracker``), which is also the case after a
field-protocol reset at a collision.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

from lecrop_torchrl.baselines.oracle import oracle_policy


@dataclasses.dataclass(frozen=True)
class MethodSpec:
    """What a method needs: ``make_env(perception=..., lidar=...)`` and a policy factory."""

    perception: str  # "analytic" | "backbone" | "none"
    factory: Callable[..., Any]
    lidar: bool = False
    description: str = ""


METHODS: dict[str, MethodSpec] = {
    "oracle": MethodSpec("none", oracle_policy, description="privileged tracking of the true offset and heading"),
}


def make_policy(method: str, **options: Any):
    """The policy of ``method`` and its :class:`MethodSpec`."""
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; available: {sorted(METHODS)}")
    spec = METHODS[method]
    return spec.factory(**options), spec
