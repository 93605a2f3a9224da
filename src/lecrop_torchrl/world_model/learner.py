"""One TD-MPC2 update: model loss → model step, actor loss on imagined latents → actor step, EMA.

The objective is TorchRL's ``TdMpc2Loss`` (verified in ``tests/test_world_model.py``), with
TD-MPC2's termination term added for episodic tasks (``loss.EpisodicTdMpc2Loss``).

**Where the "Dyna-style" learning happens.** TD-MPC2 never trains the policy or the value
on real next states alone: :meth:`TdMpc2Learner.update` first unrolls the latent dynamics
``d`` from ``h(o_0)`` through the sampled action sequence (``TdMpc2Loss._rollout``); the Q
ensemble is regressed on those *imagined* latents ``z_0..z_{H-1}`` toward TD targets
``r + γ · min Q_target(h(o'), π(h(o')))``, and the policy prior is then trained by
``TdMpc2Loss.actor_loss_from_latents`` on the detached imagined latent sequence
``z_0..z_H`` (maximise scaled ``Q(z, π(z))`` + entropy). Both happen in the two steps of
:meth:`TdMpc2Learner.update` below.
"""

from __future__ import annotations

import contextlib
import math
from typing import Any

import torch
from tensordict import TensorDictBase
from torch.autograd.graph import increment_version

from ..cpu import warn_emulated_bf16
from .agent import TdMpc2Agent
from .loss import EpisodicTdMpc2Loss

__all__ = ["NonFiniteLossError", "TdMpc2Learner"]


class NonFiniteLossError(RuntimeError):
    """A loss (or gradient norm) became NaN/inf; parameters were *not* updated."""


class TdMpc2Learner:
    """Optimisers and the update rule for a :class:`TdMpc2Agent`.

    Model optimiser: Adam over encoder (``lr · enc_lr_scale``), dynamics, reward and online
    Q; actor optimiser: Adam (eps 1e-5) over π. Gradients are clipped to
    ``grad_clip_norm``; target Q members are Polyak-averaged with ``tau`` after each update.
    """

    def __init__(self, agent: TdMpc2Agent, *, bf16: bool = False) -> None:
        cfg = agent.cfg
        self.agent = agent
        #: run the forward passes under ``torch.autocast(cpu, bfloat16)`` (losses reduced in fp32)
        self.bf16 = bf16
        if bf16:
            warn_emulated_bf16("the bf16 update")
        self.loss = EpisodicTdMpc2Loss(
            agent.world_model,
            agent.policy_prior,
            agent.q_ensemble,
            horizon=cfg.horizon,
            discount=cfg.discount,
            rho=cfg.rho,
            consistency_coef=cfg.consistency_coef,
            reward_coef=cfg.reward_coef,
            value_coef=cfg.value_coef,
            entropy_coef=cfg.entropy_coef,
            termination=agent.termination,
            termination_coef=cfg.termination_coef,
            termination_pos_weight=cfg.termination_pos_weight,
            value_terminal_weight=cfg.value_terminal_weight,
        )
        # fused Adam (one kernel per parameter instead of torch's default multi-tensor passes): the same
        # update up to float rounding, several times faster on the `paper` model's 7.8 M parameters
        self.optim_model = torch.optim.Adam(
            [
                {"params": agent.encoder_parameters(), "lr": cfg.lr * cfg.enc_lr_scale},
                {"params": agent.model_parameters(), "lr": cfg.lr},
            ],
            lr=cfg.lr,
            fused=True,
        )
        self.optim_actor = torch.optim.Adam(agent.policy_prior.parameters(), lr=cfg.lr, eps=1e-5, fused=True)
        self.num_updates = 0

    def _autocast(self):
        if self.bf16:
            return torch.autocast("cpu", dtype=torch.bfloat16)
        return contextlib.nullcontext()

    def _check(self, name: str, value: torch.Tensor) -> None:
        if not torch.isfinite(value).all():
            raise NonFiniteLossError(
                f"non-finite {name} ({float(value):.4g}) at update {self.num_updates}; "
                "parameters were left at their last finite values"
            )

    def update(self, batch: TensorDictBase) -> dict[str, float]:
        """One update on a ``[B, H]`` batch of transitions (``observation``, ``action``, ``next``...)."""
        cfg = self.agent.cfg
        self.agent.train()
        for key, value in batch.items(True, True):
            # the sum is NaN/inf when an element is (or on overflow, |sum| > 3e38, which would break the
            # loss too): one reduction instead of ``isfinite(...).all()``'s full boolean copy
            if value.is_floating_point() and not torch.isfinite(value.sum()):
                raise NonFiniteLossError(
                    f"non-finite values in the sampled batch entry {key!r} at update {self.num_updates}; "
                    "parameters were left at their last finite values"
                )
        try:
            with self._autocast():
                model_loss, meta = self.loss.model_loss(batch)
            model_loss = model_loss.float()
        except RuntimeError as err:
            # TorchRL's symlog_two_hot casts NaN targets to an out-of-range bin index and
            # scatter_ raises instead of returning NaN: report it as the divergence it is.
            if "out of bounds" in str(err):
                raise NonFiniteLossError(
                    f"non-finite TD/reward target at update {self.num_updates} ({err}); "
                    "parameters were left at their last finite values"
                ) from err
            raise
        self._check("model loss", model_loss)
        self.optim_model.zero_grad(set_to_none=True)
        model_loss.backward()
        params = [p for g in self.optim_model.param_groups for p in g["params"]]
        grad_norm = torch.nn.utils.clip_grad_norm_(params, cfg.grad_clip_norm)
        self._check("model grad norm", grad_norm)
        _step(self.optim_model)

        # Dyna-style policy learning on the imagined latent rollout of the model step.
        with self._autocast():
            actor_loss, actor_meta = self.loss.actor_loss_from_latents(meta["actor_latents"].float())
        actor_loss = actor_loss.float()
        self._check("actor loss", actor_loss)
        self.optim_actor.zero_grad(set_to_none=True)
        actor_loss.backward()
        pi_grad_norm = torch.nn.utils.clip_grad_norm_(self.agent.policy_prior.parameters(), cfg.grad_clip_norm)
        self._check("actor grad norm", pi_grad_norm)
        _step(self.optim_actor)
        self.agent.q_ensemble.soft_update_target(cfg.tau)
        self.num_updates += 1
        extra = {k: float(meta[k]) for k in ("loss_termination", "loss_value_terminal") if k in meta.keys()}
        return {
            **extra,
            "loss_total": float(model_loss.detach()),
            "loss_consistency": float(meta["loss_consistency"].detach()),
            "loss_reward": float(meta["loss_reward"].detach()),
            "loss_value": float(meta["loss_value"].detach()),
            "loss_pi": float(actor_loss.detach()),
            "grad_norm": float(grad_norm),
            "pi_scale": float(actor_meta["pi_scale"].reshape(-1)[0]),
            "pi_entropy": float(actor_meta["pi_entropy"].mean()),
        }

    def state_dict(self) -> dict[str, Any]:
        """Optimiser states, the running value scale and the update count."""
        return {
            "optim_model": self.optim_model.state_dict(),
            "optim_actor": self.optim_actor.state_dict(),
            "scale": self.loss.scale.state_dict(),
            "num_updates": self.num_updates,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Inverse of :meth:`state_dict`."""
        for optim, key in ((self.optim_model, "optim_model"), (self.optim_actor, "optim_actor")):
            optim.load_state_dict(state[key])
            for group in optim.param_groups:  # a state saved by the multi-tensor Adam carries fused=None
                group.update(fused=True, foreach=None)
        self.loss.scale.load_state_dict(state["scale"])
        self.num_updates = int(state["num_updates"])


def _step(optim: torch.optim.Optimizer) -> None:
    """``optim.step()``, then the parameters' version counters bumped as any in-place write would.

    The fused Adam kernel writes the parameters without bumping them (measured: ``_version`` stays put), and
    the planner's weight snapshot (``planning/networks.py``) re-takes itself only when a version changed.
    """
    optim.step()
    increment_version([p for group in optim.param_groups for p in group["params"]])


def is_finite_metrics(metrics: dict[str, float]) -> bool:
    """True when every logged figure is finite."""
    return all(math.isfinite(v) for v in metrics.values())
