"""Navigation methods by name: each gives a policy (TensorDict -> action) and the perception it needs."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from lecrop_torchrl.baselines.oracle import oracle_policy

# name -> (perception the method reads, factory(**options) -> policy)
METHODS: dict[str, tuple[str, Callable[..., Any]]] = {
    "oracle": ("none", oracle_policy),
}


def make_policy(method: str, **options: Any):
    """The policy of ``method`` and the perception (``make_env(perception=...)``) it needs."""
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; available: {sorted(METHODS)}")
    perception, factory = METHODS[method]
    return factory(**options), perception
