"""Batched TD-MPC2 MPPI planner (a ``TensorDictModule`` policy) with the paper's ablation modes.

Built on ``torchrl.modules.TdMpc2Planner`` (same keys, same warm-start primer, same
scoring rule: H-step imagined return with a terminal ``Q(z_H, π(z_H))`` averaged over two
random ensemble members, elite refit with ``exp(temperature · (v − max v))`` weights,
Gumbel choice among elites, exploration noise ``σ₀ · ε`` only when exploring). It is
extended here because the stock planner falls short for this project:

* **batch of envs in one call** — the stock ``forward`` loops over envs in Python
  (``_plan_single``); here every tensor carries a leading env dimension ``E`` so 16 envs
  cost one set of matmuls;
* **modes** ``full`` (horizon H), ``h1`` (horizon 1) and ``prior`` (policy prior only, no
  planning) for the paper's ablation (L3 / L2 / L1);
* **plan outputs** for visualisation: elite sequences, their predicted returns and
  weights, and the chosen sequence, under ``("planner", ...)``;
* only the **two sampled Q members** are evaluated (the stock reduce evaluates all five
  and discards three), and the inner loop calls the plain networks instead of building a
  TensorDict per call (fewer allocations);
* **episodic agents** (``agent.cfg.episodic``): imagined returns stop after the first step the
  termination head predicts as terminal (TD-MPC2's episodic planning; the stock planner has
  no termination model, so it plans through collisions);
* the network calls run on a **weight snapshot** (:mod:`.snapshot`: plain functional calls, ``W_z z``
  once per env in the first imagined step); in fp32 (the default) the same function as the modules up to
  float rounding, in bf16 (``bf16=True``) the fast path for CPUs with AMX / AVX512-BF16; scoring and
  refitting stay in fp32; ``fused=False`` calls the modules themselves (the reference);
  ``recipes/bench.py section=agent`` times all three and checks how far each moves the actions;
* ``prior_coef`` (Table I "policy prior coef", not defined further in the paper; our
  reading): the initial Gaussian mean is ``(1 − c) · warm_start + c · mean(π-trajectories)``;
* ``choice``: which elite sequence is executed. ``"gumbel"`` is TD-MPC2's (one elite drawn with
  probability ∝ its MPPI weight); ``"mean"`` is the paper's ("the executed action is the
  reward-weighted average of the top-K elite sequences", section "Planning with World Models"),
  i.e. the last refit mean, which is also the warm start of the next step.

Warm start: the fitted mean is written to ``("next", "_tdmpc2_prev_mean")`` and read back
from ``"_tdmpc2_prev_mean"`` on the next step (use :meth:`make_tensordict_primer` on the
env); it is ignored where ``is_init`` is true, i.e. right after a reset of that env.
"""

from __future__ import annotations

import contextlib

import torch
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, exploration_type
from torchrl.modules import TdMpc2Planner

from ..world_model.agent import TdMpc2Agent
from ..world_model.config import PLANNER_MODES, AgentConfig
from .snapshot import ModuleNetworks, SnapshotNetworks, UnsupportedNetworksError

__all__ = ["CHOICES", "PLAN_KEYS", "BatchedTdMpc2Planner"]

#: How the executed sequence is picked from the elites: TD-MPC2's Gumbel draw, or the paper's weighted mean.
CHOICES = ("gumbel", "mean")

#: Output keys written besides ``action`` and ``("next", "_tdmpc2_prev_mean")``.
PLAN_KEYS = {
    "elite_actions": ("planner", "elite_actions"),  # [*B, K, H, A]
    "elite_returns": ("planner", "elite_returns"),  # [*B, K] predicted H-step return + terminal value
    "elite_weights": ("planner", "elite_weights"),  # [*B, K] MPPI weights (sum to 1)
    "chosen_actions": ("planner", "chosen_actions"),  # [*B, H, A] sequence whose first action is executed
    "latent": ("planner", "latent"),  # [*B, L] h(observation), the latent planned from
}


class BatchedTdMpc2Planner(TdMpc2Planner):
    """MPPI over the TD-MPC2 latent model for a batch of envs.

    Args:
        agent: the TD-MPC2 components (borrowed live, not copied).
        cfg: MPPI settings (defaults to ``agent.cfg``).
        mode: ``"full"``, ``"h1"`` or ``"prior"`` (defaults to ``cfg.planner_mode``).
        expose_plan: write the ``("planner", ...)`` keys (turn off inside training
            collection to keep the buffer small).
        bf16: plan with a bf16 snapshot of the networks (:class:`~.snapshot.SnapshotNetworks`).
        fused: ``True``: plan with the fp32 weight snapshot (the same function as the modules up to float
            rounding, and faster: ``recipes/bench.py section=agent`` checks and times both). ``False``: through the
            modules themselves,
            the reference. ``None`` (default): the snapshot where every network is a ``make_mlp`` stack, else
            the modules. With ``bf16`` the networks are always a snapshot.
        choice: ``"gumbel"`` (TD-MPC2: execute one elite drawn by its weight) or ``"mean"`` (the paper:
            execute the weighted mean of the elites).
    """

    def __init__(
        self,
        agent: TdMpc2Agent,
        cfg: AgentConfig | None = None,
        *,
        mode: str | None = None,
        expose_plan: bool = True,
        bf16: bool = False,
        fused: bool | None = None,
        choice: str = "gumbel",
    ) -> None:
        cfg = cfg or agent.cfg
        mode = mode or cfg.planner_mode
        if mode not in PLANNER_MODES:
            raise ValueError(f"planner mode must be one of {PLANNER_MODES}, got {mode!r}")
        if choice not in CHOICES:
            raise ValueError(f"planner choice must be one of {CHOICES}, got {choice!r}")
        horizon = 1 if mode == "h1" else cfg.horizon
        super().__init__(
            agent.world_model,
            agent.policy_prior,
            agent.q_ensemble,
            horizon=horizon,
            discount=cfg.discount,
            num_samples=cfg.num_samples,
            num_elites=cfg.num_elites,
            num_pi_trajs=cfg.num_pi_trajs,
            iterations=cfg.iterations,
            min_std=cfg.min_std,
            max_std=cfg.max_std,
            temperature=cfg.temperature,
            action_dim=agent.action_dim,
        )
        self.mode = mode
        self.choice = choice
        self.prior_coef = float(cfg.prior_coef)
        self.expose_plan = expose_plan
        if expose_plan:
            self.out_keys = self.out_keys + list(PLAN_KEYS.values())
        #: the network calls of the inner loop: a weight snapshot (fp32 or bf16), or the modules themselves
        self.nets: SnapshotNetworks | ModuleNetworks
        if bf16 or fused:
            self.nets = SnapshotNetworks(agent, torch.bfloat16 if bf16 else torch.float32)
        elif fused is None:
            try:
                self.nets = SnapshotNetworks(agent)
            except UnsupportedNetworksError:  # e.g. a hand-written world model: plan through its modules
                self.nets = ModuleNetworks(agent)
        else:
            self.nets = ModuleNetworks(agent)

    @contextlib.contextmanager
    def _inference_components(self):
        """Eval mode for the networks while planning, as the stock planner does; free when they already are.

        The stock context walks every submodule and calls ``train()`` on each twice per plan: needless where
        nothing is training (evaluation, navigation).
        """
        if any(m.training for m in (self.world_model, self.policy_prior, self.q_ensemble)):
            with super()._inference_components():
                yield
        else:
            yield

    # ------------------------------------------------------------ network calls
    def _imagined_return(self, z: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Discounted H-step reward + terminal value for ``actions`` [..., H, A] from ``z`` [..., L].

        ``z`` may broadcast against the samples (``[E, 1, L]`` for ``[E, N, H, A]``).
        Episodic agents stop counting after the first step the termination head says
        "ended" (probability > 0.5): that step's reward counts, later ones and the terminal
        value do not (TD-MPC2's episodic planning).
        """
        return self._terminal_return(*self._rollout(z, actions))

    def _rollout(self, z: torch.Tensor, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, float]:
        """The H imagined steps of :meth:`_imagined_return`: the last latent, the discounted reward sum, the alive
        flag and the discount after H steps."""
        value = torch.zeros(actions.shape[:-2], dtype=torch.float32, device=z.device)
        alive = torch.ones_like(value)
        discount = 1.0
        for t in range(actions.shape[-2]):
            z, reward = self.nets.step(z, actions[..., t, :])
            value = value + discount * alive * reward
            discount *= self.discount
            alive = alive * (1.0 - self.nets.ended(z))
        return z, value, alive, discount

    def _terminal_return(self, z: torch.Tensor, value: torch.Tensor, alive: torch.Tensor, discount: float) -> torch.Tensor:
        """:meth:`_rollout`'s reward sum plus the discounted terminal value ``Q(z_H, π(z_H))`` where still alive."""
        terminal = self.nets.q_avg_two(z, self.nets.policy(z))
        return value + discount * alive * terminal

    def _policy_rollout(self, z: torch.Tensor, horizon: int, sample: bool = True) -> torch.Tensor:
        """Actions of π unrolled through d for ``horizon`` steps: [..., horizon, A]."""
        out = []
        for t in range(horizon):
            a = self.nets.policy(z, sample)
            out.append(a)
            if t < horizon - 1:
                z = self.nets.step(z, a)[0]
        return torch.stack(out, dim=-2)

    # ----------------------------------------------------------------- planning
    def _exploring(self) -> bool:
        interaction = exploration_type()
        if interaction is None:
            return self.training
        return interaction is ExplorationType.RANDOM

    def plan(
        self, z: torch.Tensor, prev_mean: torch.Tensor | None, is_init: torch.Tensor
    ) -> dict[str, torch.Tensor]:
        """Plan for latents ``z`` [E, L]; returns action [E, A], fitted mean [E, H, A] and plan tensors."""
        E, H, A = z.shape[0], self.horizon, self.action_dim
        explore = self._exploring()
        if self.mode == "prior":
            seq = self._policy_rollout(z, H, sample=explore)  # [E, H, A]
            ret = self._imagined_return(z, seq)[:, None]  # [E, 1]
            return {
                "action": seq[:, 0].clamp(-1, 1),
                "mean": seq,
                "elite_actions": seq[:, None],
                "elite_returns": ret,
                "elite_weights": torch.ones_like(ret),
                "chosen_actions": seq,
            }
        N, P, K = self.num_samples, self.num_pi_trajs, self.num_elites
        mean = torch.zeros(E, H, A, device=z.device)
        if prev_mean is not None:
            warm = torch.zeros_like(mean)
            warm[:, :-1] = prev_mean[:, 1:].float()
            mean = torch.where(is_init.view(E, 1, 1), mean, warm)
        std = torch.full((E, H, A), self.max_std, device=z.device)
        pi_actions = None
        if P:
            pi_actions = self._policy_rollout(z[:, None].expand(E, P, z.shape[-1]), H)  # [E, P, H, A]
            if self.prior_coef:
                mean = (1 - self.prior_coef) * mean + self.prior_coef * pi_actions.mean(1)
        for _ in range(self.iterations):
            noise = torch.randn(E, N - P, H, A, device=z.device)
            sampled = (mean[:, None] + std[:, None] * noise).clamp(-1, 1)
            actions = sampled if pi_actions is None else torch.cat([pi_actions, sampled], dim=1)
            value = self._imagined_return(z[:, None], actions).nan_to_num(0.0)  # [E, N]
            elite_value, elite_idx = torch.topk(value, K, dim=1)  # [E, K]
            elite_actions = torch.gather(actions, 1, elite_idx[..., None, None].expand(E, K, H, A))
            score = torch.exp(self.temperature * (elite_value - elite_value.max(1, keepdim=True).values))
            score = score / score.sum(1, keepdim=True)
            w = score[..., None, None]
            mean = (w * elite_actions).sum(1) / (score.sum(1)[:, None, None] + 1e-9)
            std = ((w * (elite_actions - mean[:, None]).pow(2)).sum(1) / (score.sum(1)[:, None, None] + 1e-9)).sqrt()
            std = std.clamp(self.min_std, self.max_std)
        if self.choice == "mean":
            chosen = mean
        else:
            gumbel = -torch.empty_like(score).exponential_().log()
            pick = (score.log() + gumbel).argmax(1)  # [E]
            chosen = elite_actions[torch.arange(E), pick]  # [E, H, A]
        action = chosen[:, 0]
        if explore:
            action = action + std[:, 0] * torch.randn_like(action)
        return {
            "action": action.clamp(-1, 1),
            "mean": mean,
            "elite_actions": elite_actions,
            "elite_returns": elite_value,
            "elite_weights": score,
            "chosen_actions": chosen,
        }

    @torch.no_grad()
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Read ``observation`` (+ ``is_init``, previous mean), write ``action`` and the plan."""
        obs = tensordict.get(self.observation_key)
        batch = obs.shape[:-1]
        flat = obs.reshape(-1, obs.shape[-1]).float()
        E = flat.shape[0]
        prev = tensordict.get(self.prev_mean_key, None)
        if prev is not None:
            prev = prev.reshape(E, self.horizon, self.action_dim)
        is_init = tensordict.get(self.is_init_key, None)
        is_init = (
            torch.zeros(E, dtype=torch.bool, device=obs.device)
            if is_init is None
            else is_init.reshape(E).to(torch.bool)
        )
        with self._inference_components():
            self.nets.refresh()
            z = self.nets.encode(flat)
            out = self.plan(z, prev, is_init)
        out["latent"] = z
        tensordict.set(self.action_key, out["action"].reshape(*batch, self.action_dim).to(obs.dtype))
        tensordict.set(self.next_prev_mean_key, out["mean"].reshape(*batch, self.horizon, self.action_dim))
        if self.expose_plan:
            for name, key in PLAN_KEYS.items():
                value = out[name]
                tensordict.set(key, value.reshape(*batch, *value.shape[1:]).float())
        return tensordict
