"""LeCropFollow as a navigation policy: the trained TD-MPC2 agent planning over heatmap observations.

``LeCropFollowPolicy(checkpoint, mode)`` loads the shipped (or any) agent checkpoint and wraps a
:class:`~lecrop_torchrl.planning.BatchedTdMpc2Planner` in the paper's ablation mode: ``full`` (L3,
H-step MPPI), ``h1`` (L2, one-step MPPI) or ``prior`` (L1, the policy prior alone). Unlike inside the
training collector, the field protocol has no TorchRL primer carrying the warm start from step to
step, so the policy keeps the fitted mean itself and drops it where ``is_init`` is true (env reset,
including the field protocol's reset after a collision). It executes the paper's reward-weighted mean of
the elite sequences (``choice="mean"``), not TD-MPC2's Gumbel draw among them, which training keeps.

Besides ``action`` and the planner's ``("planner", ...)`` keys it writes ``("planner",
"pred_reward")`` and ``("planner", "pred_value")``: the world model's predicted reward
``r(z, a)`` and value ``Q(z, a)`` of the executed action, for the rerun view.
"""

from __future__ import annotations

import os
from pathlib import Path

import torch
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ..paths import AGENT_CHECKPOINT
from ..world_model.checkpoint import CheckpointError, agent_from_checkpoint
from ..world_model.math import two_hot_decode
from .mppi import BatchedTdMpc2Planner

__all__ = ["DEFAULT_CHOICE", "LeCropFollowPolicy", "lecropfollow_policy"]

#: The executed sequence when navigating: the paper's reward-weighted mean of the elites (fewer field collisions
#: than TD-MPC2's Gumbel draw: docs/results/paper_protocol_elite_mean/)
DEFAULT_CHOICE = "mean"


class LeCropFollowPolicy:
    """TensorDict -> TensorDict policy: encode the heatmap observation, plan, write ``action``.

    Args:
        checkpoint: an agent checkpoint written by ``recipes/train_agent.py`` (``agent.pt`` or
            ``checkpoint.pt``).
        mode: ``"full"``, ``"h1"`` or ``"prior"``.
        bf16: plan with the bf16 weight snapshot (:class:`~lecrop_torchrl.planning.snapshot.SnapshotNetworks`).
        deterministic: plan without exploration noise (the evaluation setting).
        choice: which elite sequence is executed: ``"mean"`` (the paper's weighted mean of the elites) or
            ``"gumbel"`` (TD-MPC2's draw, what training uses); see :class:`~lecrop_torchrl.planning.BatchedTdMpc2Planner`.
    """

    def __init__(self, checkpoint: str | os.PathLike = AGENT_CHECKPOINT, *, mode: str = "full",
                 bf16: bool = False, deterministic: bool = True, choice: str = DEFAULT_CHOICE) -> None:
        path = Path(checkpoint)
        if not path.is_file():
            raise CheckpointError(
                f"LeCropFollow checkpoint {path} does not exist; train one with recipes/train_lecropfollow.py "
                f"or pass +method_options.checkpoint=<path to agent.pt> to navigate.py"
            )
        self.checkpoint = path
        self.agent = agent_from_checkpoint(path)
        self.planner = BatchedTdMpc2Planner(self.agent, mode=mode, expose_plan=True, bf16=bf16, choice=choice)
        self.planner.eval()
        self.mode = mode
        self.deterministic = deterministic
        self._prev_mean: torch.Tensor | None = None

    def reset(self) -> None:
        """Forget the warm start (done automatically on ``is_init``)."""
        self._prev_mean = None

    @torch.no_grad()
    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        if self._prev_mean is not None:
            td.set(self.planner.prev_mean_key, self._prev_mean.reshape(*td.batch_size, *self._prev_mean.shape[-2:]))
        kind = ExplorationType.DETERMINISTIC if self.deterministic else ExplorationType.RANDOM
        with set_exploration_type(kind):
            td = self.planner(td)
        self._prev_mean = td.get(self.planner.next_prev_mean_key).clone()
        self._predictions(td)
        return td

    def _predictions(self, td: TensorDictBase) -> None:
        """Predicted reward and value of the executed action, written under ``("planner", ...)``."""
        agent = self.agent
        z = td.get(("planner", "latent")).reshape(-1, agent.cfg.latent_dim)  # the planner's h(o): no second encoding
        action = td.get("action").float().reshape(-1, agent.action_dim)
        za = torch.cat([z, action], -1)
        q = agent.q_ensemble
        reward = two_hot_decode(agent.world_model.reward_head.module(za), q.vmin, q.vmax, q.num_bins)
        value = q.reduce_values(z, action, reduction="avg", source="detached")
        td.set(("planner", "pred_reward"), reward.reshape(*td.batch_size, 1))
        td.set(("planner", "pred_value"), value.reshape(*td.batch_size, 1).float())


def lecropfollow_policy(mode: str = "full", checkpoint: str | os.PathLike | None = None,
                        bf16: bool = False, deterministic: bool = True,
                        choice: str = DEFAULT_CHOICE) -> LeCropFollowPolicy:
    """Factory for :data:`lecrop_torchrl.evaluation.methods.METHODS`."""
    return LeCropFollowPolicy(checkpoint or AGENT_CHECKPOINT, mode=mode, bf16=bf16, deterministic=deterministic,
                              choice=choice)
