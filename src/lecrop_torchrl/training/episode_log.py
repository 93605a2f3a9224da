"""The replay buffer as a recipe to re-make it: each finished episode's env generator states and actions.

A crop-row training run's buffer is gigabytes (a 13 442-float observation per step), so a checkpoint that holds it
stays on the machine that wrote it. The buffer is a function of far less: the simulator is deterministic, so an
episode is fixed by the env's random generators before its reset (the field, the spawn pose, the perception's
noise seeds: :mod:`~lecrop_torchrl.training.resume`) and the actions taken in it. :class:`EpisodeLog` keeps those
(about 8 bytes per step and a few kB per episode); :func:`regenerate` re-drives them in a fresh env and writes the
same transitions in the same order, so that a checkpoint without its buffer (``save_buffer=replay``) can travel
with the weights and still resume the run where it stopped. On the machine that wrote it the re-made buffer is
identical to the saved one; on another CPU the renderer and the backbone may round differently in the last bits,
as any rerun there would.

TorchRL's replay buffers store what they are given and have no such notion, hence this module.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import step_mdp

from .replay import EpisodeWriter
from .resume import find_rngs, set_rng_states

__all__ = ["EpisodeLog", "regenerate"]


class EpisodeLog:
    """Per finished episode of one env: the generator states before its reset and its actions, in buffer order.

    :meth:`begin` is called with the states before an episode's reset, :meth:`step` with each action, and
    :meth:`end` when the episode is written to the buffer. ``complete`` turns false when the buffer holds
    transitions the log did not see (a buffer handed in from an earlier phase): such a log re-makes nothing.
    """

    def __init__(self) -> None:
        self.episodes: list[dict[str, Any]] = []
        self.complete = True
        self._rng: dict[str, Any] | None = None
        self._actions: list[torch.Tensor] = []

    def begin(self, rng_states: dict[str, Any] | None) -> None:
        self._rng, self._actions = rng_states, []

    def step(self, action: torch.Tensor) -> None:
        self._actions.append(action.detach().reshape(-1).clone())

    def end(self) -> None:
        if self._rng is None:  # an episode whose start was not seen (a resume from inside an episode)
            self.complete = False
        else:
            self.episodes.append({"rng": self._rng, "actions": torch.stack(self._actions)})
        self._rng, self._actions = None, []

    @property
    def steps(self) -> int:
        return sum(len(e["actions"]) for e in self.episodes)

    def state_dict(self) -> dict[str, Any]:
        return {"episodes": self.episodes, "complete": self.complete}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.episodes = list(state["episodes"])
        self.complete = bool(state["complete"])


def regenerate(log: EpisodeLog, env: EnvBase, writer: EpisodeWriter, *, where: str = "checkpoint",
               progress: Callable[[int], None] | None = None) -> None:
    """Re-drive every episode of ``log`` in ``env`` (a fresh env of the run's factory and seed, as the collector
    stepped it) and write its transitions through ``writer``, as the run wrote them.

    One reset first, as :meth:`~lecrop_torchrl.training.loop.AgentTraining._restore_env_rng` does: state an env
    draws once and keeps is drawn by a fresh env's first reset from its seed. ``progress`` is called with the
    number of steps of each episode re-driven.
    """
    if not log.complete:
        raise ValueError(f"{where}: its episode log does not cover the whole replay buffer (a buffer handed in "
                         "from another phase, or a resume from inside an episode): the buffer cannot be re-made")
    rngs = find_rngs(env)
    env.reset()
    for k, episode in enumerate(log.episodes):
        set_rng_states(rngs, episode["rng"], where=f"{where}, episode {k}")
        td: TensorDictBase = env.reset()
        actions = episode["actions"]
        for t in range(len(actions)):
            td.set("action", actions[t].reshape(env.action_spec.shape).to(env.action_spec.dtype))
            td = env.step(td)
            ended = writer.add(td)
            if bool(td["next", "done"].any()) != (t == len(actions) - 1):
                raise ValueError(f"{where}: episode {k} re-driven ended at step {t + 1} of the {len(actions)} "
                                 "logged (another env, scenario or simulator than the run's?)")
            td = step_mdp(td)
        if not ended:
            raise ValueError(f"{where}: episode {k} re-driven did not end where the log says")
        if progress is not None:
            progress(len(actions))
