"""TorchRL's ``TdMpc2Loss`` extended with TD-MPC2's termination term for episodic tasks.

TorchRL 0.15's loss already cuts the TD target at ``("next", "terminated")``, but it has no
termination *model*: the planner's imagined returns then run straight through a predicted
collision, and the terminal ``Q`` of the post-collision latent (a latent no value target ever
reached) counts as if the robot drove on. In crop_row every failure is such a termination, so
the agent is told about a collision only by the one lost reward of the colliding step.

:class:`EpisodicTdMpc2Loss` adds the official TD-MPC2 remedy: a head ``c(z')`` on each imagined
next latent ``z_1..z_H`` of the model rollout, trained with binary cross-entropy against the
stored ``terminated`` flags and weighted by ``termination_coef``. The planner
(:mod:`lecrop_torchrl.planning.mppi`) stops accumulating reward and terminal value after the
first step whose ``c`` exceeds one half.

``value_terminal_weight`` weighs the value loss's terminal transitions (those whose TD target is the reward alone)
``w`` times: ``(w - 1) · value_coef`` times the stock value term restricted to them is added. In crop_row they
are under 1 % of the transitions, and TD-MPC2's slices draw an episode's last transition only as a slice's last,
which ``rho`` weighs least: a ``Q`` that ignores collisions, flat at the value of never colliding, costs the stock
loss almost nothing (``docs/results/lecropfollow_training/``, "Is the return in what the agent sees?").
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from torchrl.objectives import TdMpc2Loss
from torchrl.objectives.tdmpc2 import symlog_two_hot_cross_entropy

__all__ = ["EpisodicTdMpc2Loss"]


class EpisodicTdMpc2Loss(TdMpc2Loss):
    """``TdMpc2Loss`` + ``termination_coef · BCE(c(z_{1..H}), terminated)`` when ``termination`` is given, and
    the terminal transitions weighted ``value_terminal_weight`` times in the value term.

    Args:
        termination: the head ``c`` (``("next", "latent")`` → logits), or ``None`` for the
            stock loss.
        termination_coef: weight of the termination term (TD-MPC2: 1).
        termination_pos_weight: weight of the terminal transitions in the BCE (TD-MPC2: 1); they are
            rare (about one in a hundred crop_row transitions), so a plain BCE learns "never ends".
        value_terminal_weight: weight of the terminal transitions in the value loss (TD-MPC2: 1).
        *args, **kwargs: forwarded to ``TdMpc2Loss``.
    """

    def __init__(self, *args, termination: TensorDictModule | None = None, termination_coef: float = 1.0,
                 termination_pos_weight: float = 1.0, value_terminal_weight: float = 1.0, **kwargs):
        super().__init__(*args, **kwargs)
        if value_terminal_weight < 1.0:
            raise ValueError(f"value_terminal_weight={value_terminal_weight}: expected >= 1 (1: TD-MPC2's loss)")
        self.termination = termination
        self.termination_coef = float(termination_coef)
        self.termination_pos_weight = float(termination_pos_weight)
        self.value_terminal_weight = float(value_terminal_weight)
        self._latents: torch.Tensor | None = None
        self._rollout_q: torch.Tensor | None = None

    def _rollout(self, observation: torch.Tensor, action: torch.Tensor):
        latents, rewards, q_logits = super()._rollout(observation, action)
        self._latents = latents  # z_0..z_H with their graph, read once by model_loss
        self._rollout_q = q_logits  # [B, H, num_q, bins], with their graph, read once by model_loss
        return latents, rewards, q_logits

    def model_loss(self, sample: TensorDictBase) -> tuple[torch.Tensor, TensorDictBase]:
        """The stock model loss, plus the termination term (``loss_termination`` in the metadata)."""
        total, meta = super().model_loss(sample)
        latents, self._latents = self._latents, None
        q_logits, self._rollout_q = self._rollout_q, None
        if self.value_terminal_weight != 1.0:
            extra = self._terminal_value_loss(sample, q_logits)
            meta.set("loss_value_terminal", extra.detach())
            total = total + (self.value_terminal_weight - 1.0) * self.value_coef * extra
        if self.termination is None:
            return total, meta
        logits = self.termination.module(latents[..., 1:, :]).float()  # [B, H, 1]
        terminated = sample.get(("next", self.tensor_keys.terminated)).reshape(logits.shape).to(logits.dtype)
        pos_weight = logits.new_tensor(self.termination_pos_weight)
        loss = F.binary_cross_entropy_with_logits(logits, terminated, pos_weight=pos_weight)
        meta.set("loss_termination", loss.detach())
        return total + self.termination_coef * loss, meta

    def _terminal_value_loss(self, sample: TensorDictBase, q_logits: torch.Tensor) -> torch.Tensor:
        """The stock value term (rho-weighted over the horizon, ensemble-averaged, batch mean) over the terminal
        transitions only, the others counting zero; a terminal transition's TD target is its reward."""
        keys = self.tensor_keys
        terminated = sample.get(("next", keys.terminated)).reshape(q_logits.shape[:2]).to(q_logits.dtype)
        reward = sample.get(("next", keys.reward)).reshape(*q_logits.shape[:2], 1).to(q_logits.dtype)
        total = q_logits.new_zeros(())
        for t in range(self.horizon):
            target = reward[:, t].unsqueeze(-2).expand(*q_logits.shape[:1], q_logits.shape[2], 1)  # [B, num_q, 1]
            ce = symlog_two_hot_cross_entropy(q_logits[:, t], target, self.q_ensemble.vmin, self.q_ensemble.vmax,
                                              self.q_ensemble.num_bins).squeeze(-1).mean(-1)  # [B]
            total = total + (ce * terminated[:, t]).mean() * self.rho**t
        return total / self.horizon
