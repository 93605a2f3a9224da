"""What an exact resume needs beyond the weights and the buffer: the env's own random generators.

A checkpoint of the training loop is taken at an episode boundary (:class:`~.loop.AgentTraining`), so the
simulator's state need not be saved: the next episode starts from a reset, and a reset is a function of the
env's random generators (the field, the spawn pose, the per-step perception noise seeds of crop_row; the
initial state of a dm_control task). :class:`EnvRngSnapshot` records those generators' states just *before*
every reset; a resumed run puts them back before its collector resets the env, and that reset then draws the
episode the uninterrupted run drew.

TorchRL has no notion of "the env's RNG state" (``set_seed`` reseeds, it does not restore), so the
generators are found by walking the env's attributes: :func:`find_rngs`.
"""

from __future__ import annotations

import collections
import random
from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase, Transform

RngLike = np.random.RandomState | np.random.Generator | torch.Generator | random.Random

__all__ = ["EnvRngSnapshot", "find_rngs", "get_rng_states", "set_rng_states"]


def find_rngs(env: EnvBase, depth: int = 4) -> dict[str, RngLike]:
    """Every random generator reachable from ``env``'s base env through at most ``depth`` attributes.

    ``{"_dm_env._task._random": RandomState, ...}`` for crop_row, ``{"_env._task._random": ...}`` for a
    TorchRL ``DMControlEnv``; tensors, arrays and modules other than envs are not entered.
    """
    base = env
    while isinstance(getattr(base, "base_env", None), EnvBase):  # TransformedEnv of TransformedEnv of ...
        base = base.base_env
    found: dict[str, RngLike] = {}
    seen: set[int] = set()

    def walk(obj: Any, path: str, left: int) -> None:
        if id(obj) in seen:
            return
        seen.add(id(obj))
        if isinstance(obj, (np.random.RandomState, np.random.Generator, torch.Generator, random.Random)):
            found[path] = obj
            return
        if left == 0 or isinstance(obj, (torch.Tensor, np.ndarray, TensorDictBase, type)):
            return
        if isinstance(obj, torch.nn.Module) and not isinstance(obj, EnvBase):  # TorchRL envs are modules
            return
        attrs = getattr(obj, "__dict__", None)
        if not isinstance(attrs, dict):
            return
        for name in sorted(attrs):
            walk(attrs[name], f"{path}.{name}" if path else name, left - 1)

    walk(base, "", depth)
    return found


def get_rng_states(rngs: dict[str, RngLike]) -> dict[str, Any]:
    """The states of ``rngs`` (picklable copies)."""
    out: dict[str, Any] = {}
    for name, rng in rngs.items():
        if isinstance(rng, np.random.RandomState):
            out[name] = rng.get_state()
        elif isinstance(rng, np.random.Generator):
            out[name] = rng.bit_generator.state
        elif isinstance(rng, torch.Generator):
            out[name] = rng.get_state().clone()
        else:
            out[name] = rng.getstate()
    return out


def set_rng_states(rngs: dict[str, RngLike], states: dict[str, Any], *, where: str = "checkpoint") -> None:
    """Inverse of :func:`get_rng_states`; the two sets of names must match (a clear error if they do not)."""
    if sorted(rngs) != sorted(states):
        raise ValueError(f"{where}: the env's random generators {sorted(rngs)} are not the saved ones "
                         f"{sorted(states)} (another env?)")
    for name, rng in rngs.items():
        state = states[name]
        if isinstance(rng, np.random.RandomState):
            rng.set_state(state)
        elif isinstance(rng, np.random.Generator):
            rng.bit_generator.state = state
        elif isinstance(rng, torch.Generator):
            rng.set_state(state)
        else:
            rng.setstate(state)


class EnvRngSnapshot(Transform):
    """Records the states of ``env``'s random generators before every reset (:attr:`before_reset`).

    Append it to the env whose generators :func:`find_rngs` found; it changes no data.
    """

    def __init__(self, rngs: dict[str, RngLike]) -> None:
        super().__init__(in_keys=[], out_keys=[])
        self.rngs = rngs
        self.before_reset: dict[str, Any] | None = None
        #: the states before each reset not yet claimed by an episode (:meth:`claim`), oldest first: a collector
        #: may reset after an episode's last step before or after handing that step out
        self.unclaimed: collections.deque[dict[str, Any]] = collections.deque()

    def _reset_env_preprocess(self, tensordict: TensorDictBase | None) -> TensorDictBase | None:
        self.before_reset = get_rng_states(self.rngs)
        self.unclaimed.append(self.before_reset)
        return tensordict

    def claim(self) -> dict[str, Any] | None:
        """The states before the oldest reset no episode has claimed yet (``None``: none left)."""
        return self.unclaimed.popleft() if self.unclaimed else None
