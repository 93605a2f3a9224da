"""The TD-MPC2 network calls the planner makes: a snapshot of the weights (the default), or the modules themselves.

Both classes offer ``encode``, ``step`` (dynamics + decoded reward), ``ended`` (termination
head), ``policy`` (π sample or mean) and ``q_avg_two`` (TD-MPC2's planning value: the mean
of two random Q members); :class:`~lecrop_torchrl.planning.BatchedTdMpc2Planner` plans
with either.

:class:`ModuleNetworks` calls the agent's modules as they are (the reference, ``fused=False``).
:class:`SnapshotNetworks` evaluates the same layers from a snapshot of their weights with plain functional
calls, in fp32 (the planner's default: the same function as the modules up to float rounding, and faster;
``docs/performance.md``) or bf16 (the fast path where the CPU multiplies bf16 natively, AVX512-BF16 or AMX;
:func:`~lecrop_torchrl.cpu.native_bf16`).

``torch.autocast`` on a bf16 CPU spends more time around the matmuls than in them at the
planner's sizes (profiled on the ``paper`` config: ~600 dtype casts per plan, the LayerNorms
run in fp32 behind two casts each, the Q members go through per-call weight casts). The
snapshot is refreshed only when a parameter has changed (``Tensor._version``; an optimiser step
or ``load_state_dict`` bumps it), and evaluates the networks with the same layer sequence as
:func:`~lecrop_torchrl.world_model.layers.make_mlp` (Linear → LayerNorm → Mish, LayerNorm +
SimNorm on latent heads) with:

* matmuls in the snapshot's dtype; LayerNorm, Mish, SimNorm and all decoding in fp32;
* the first layer of a ``(z, a)`` network split as ``W_z z + W_a a + b``: in the first imagined
  step all samples of an env share ``z``, so ``W_z z`` is one row per env instead of one per sample;
* outputs kept contiguous (dynamics and reward as two products: a fused one's column slices made every
  LayerNorm copy its input);
* the two sampled Q members evaluated on views of their stacked parameters (no gathered copy).

``recipes/bench.py section=agent`` times both dtypes against the modules and states how far each moves
the chosen actions.
"""

from __future__ import annotations

import re

import torch
import torch.nn.functional as F
from torch import nn
from torchrl.modules.models.tdmpc2 import log_std  # the bounded log-std π's TorchRL head uses

from ..cpu import warn_emulated_bf16
from ..world_model.agent import TdMpc2Agent
from ..world_model.layers import FastMish
from ..world_model.math import SimNorm, two_hot_decode

__all__ = ["ModuleNetworks", "SnapshotNetworks", "UnsupportedNetworksError"]

_MISH = FastMish()


class UnsupportedNetworksError(TypeError):
    """An agent network is not a :func:`~lecrop_torchrl.world_model.layers.make_mlp` stack: no snapshot of it."""


class _Mlp:
    """One ``make_mlp`` network: ``linears`` [(W, b)] snapshots in ``dtype``; its fp32 LayerNorms and SimNorm live."""

    def __init__(self, net: nn.Sequential, dtype: torch.dtype) -> None:
        if not isinstance(net, nn.Sequential):
            raise UnsupportedNetworksError(
                f"snapshot networks: expected a make_mlp nn.Sequential, got {type(net).__name__}")
        layers = [m for m in net if not isinstance(m, nn.Dropout)]  # dropout: the identity when planning
        kinds = "".join({nn.Linear: "L", nn.LayerNorm: "N", FastMish: "M", SimNorm: "S"}.get(type(m), "?")
                        for m in layers)
        if not re.fullmatch(r"L(NML)*(NS)?", kinds):
            raise UnsupportedNetworksError(f"snapshot networks: unexpected layer layout {kinds!r} (make_mlp's is "
                            f"'L(NML)*(NS)?': Linear, LayerNorm, FastMish, SimNorm) in {net}")
        self.dtype = dtype
        self.linears = [(m.weight.detach().to(dtype), m.bias.detach().to(dtype))
                        for m in layers if isinstance(m, nn.Linear)]
        self.norms = [m for m in layers if isinstance(m, nn.LayerNorm)]
        self.simnorm = layers[-1] if kinds.endswith("S") else None

    def rest(self, h: torch.Tensor) -> torch.Tensor:
        """Everything after the first linear's output ``h`` (snapshot dtype); fp32 out."""
        # a latent head has one LayerNorm more than hidden layers (before SimNorm): zip stops before it
        for (w, b), ln in zip(self.linears[1:], self.norms, strict=False):
            h = F.linear(_MISH(ln(h.float())).to(self.dtype), w, b)
        h = h.float()
        return h if self.simnorm is None else self.simnorm(self.norms[-1](h))

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        return self.rest(F.linear(x.to(self.dtype), *self.linears[0]))


class SnapshotNetworks:
    """Snapshot (fp32 or bf16 matmuls) of an agent's h, d, r, c, π and Q ensemble, evaluated as the planner needs.

    Call :meth:`refresh` before planning: it re-snapshots only when a parameter changed. In fp32 the
    snapshot shares the parameters' storage except for the split first layers of dynamics and reward.
    """

    def __init__(self, agent: TdMpc2Agent, dtype: torch.dtype = torch.float32) -> None:
        if dtype not in (torch.float32, torch.bfloat16):
            raise ValueError(f"snapshot dtype must be torch.float32 or torch.bfloat16, got {dtype}")
        if dtype == torch.bfloat16:
            warn_emulated_bf16("the bf16 planner")
        self.agent = agent
        self.dtype = dtype
        q = agent.q_ensemble
        self.vmin, self.vmax, self.num_bins = q.vmin, q.vmax, q.num_bins
        self.latent_dim = agent.cfg.latent_dim
        self._versions: tuple[int, ...] | None = None
        self.refresh()

    def _tensors(self) -> list[torch.Tensor]:
        return list(self.agent.parameters()) + list(self.agent.q_ensemble.q_params.values(True, True))

    def refresh(self) -> None:
        """Re-snapshot the weights if any parameter changed since the last snapshot."""
        versions = tuple(t._version for t in self._tensors())
        if versions == self._versions:
            return
        ag = self.agent
        self.enc = _Mlp(ag.encoder, self.dtype) if isinstance(ag.encoder, nn.Sequential) else None
        self.dyn = _Mlp(ag.world_model.dynamics.module, self.dtype)
        self.rew = _Mlp(ag.world_model.reward_head.module, self.dtype)
        self.pi_net = _Mlp(getattr(ag.policy_prior.module, "network", None), self.dtype)
        self.term = _Mlp(ag.termination.module, self.dtype) if ag.termination is not None else None
        prior = ag.policy_prior.module
        self.log_std_min, self.log_std_dif = float(prior.log_std_min), float(prior.log_std_dif)
        # the first imagined step, where all samples of an env share z: dynamics' and reward's latent
        # columns in one matrix (W_z z once per env), their action columns transposed for a baddbmm each
        (wd, bd), (wr, br) = self.dyn.linears[0], self.rew.linears[0]
        L = self.latent_dim
        self.w_z, self.dyn_rew_b, self.split = torch.cat([wd[:, :L], wr[:, :L]]), torch.cat([bd, br]), wd.shape[0]
        self.w_a_t = [w[:, L:].t().contiguous() for w in (wd, wr)]  # [A, D], [A, R]
        self.q = self._snapshot_q()
        self._versions = versions

    def _snapshot_q(self) -> list[tuple[str, torch.Tensor, torch.Tensor]]:
        params = self.agent.q_ensemble.q_params.detach()
        layers = []  # ("linear" | "norm", w, b) in layer order; dropout is the identity when planning
        for key in sorted({k[0] for k in params.keys(True, True)}, key=int):
            w, b = params[key, "weight"], params[key, "bias"]
            kind = "linear" if w.dim() == 3 else "norm"
            dtype = self.dtype if kind == "linear" else torch.float32
            layers.append((kind, w.to(dtype), b.to(dtype)))
        return layers

    # ------------------------------------------------------------------ calls
    def encode(self, obs: torch.Tensor) -> torch.Tensor:
        """``h(obs)``: fp32 latent (the conv encoder, an option, runs in fp32)."""
        if self.enc is None:
            return self.agent.encoder(obs.float())
        return self.enc(obs)

    def step(self, z: torch.Tensor, a: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(d(z, a), r(z, a))``: next latent [..., L] and decoded reward [...] (fp32).

        ``z`` may broadcast against ``a`` (one latent for all samples of an env).
        """
        zb, ab = z.to(self.dtype), a.to(self.dtype)
        if zb.shape[:-1] == ab.shape[:-1]:  # one latent per sample: both first layers on [z, a], as the modules do
            x = torch.cat([zb, ab], dim=-1)
            hd, hr = (F.linear(x, *net.linears[0]) for net in (self.dyn, self.rew))
        else:  # z [E, 1, L] shared by an env's samples: W_z z (both nets) once per env, + W_a a in a baddbmm each
            hz = torch.addmm(self.dyn_rew_b, zb.reshape(-1, zb.shape[-1]), self.w_z.t()).view(len(zb), 1, -1)
            ab3 = ab.reshape(len(zb), -1, ab.shape[-1])
            hd, hr = (torch.baddbmm(h, ab3, w.expand(len(zb), *w.shape)).view(*ab.shape[:-1], -1)
                      for h, w in zip((hz[..., : self.split], hz[..., self.split :]), self.w_a_t, strict=True))
        z_next = self.dyn.rest(hd)
        reward = two_hot_decode(self.rew.rest(hr), self.vmin, self.vmax, self.num_bins)
        return z_next, reward.squeeze(-1)

    def ended(self, z: torch.Tensor) -> torch.Tensor:
        return _ended(self.term, z)

    def policy(self, z: torch.Tensor, sample: bool = True) -> torch.Tensor:
        """``π(z)``: a tanh-squashed Gaussian sample (or its mean), fp32 [..., A]."""
        out = self.pi_net(z)
        mean, raw_log_std = out.chunk(2, dim=-1)
        if not sample:
            return torch.tanh(mean)
        std = log_std(raw_log_std, self.log_std_min, self.log_std_dif).exp()
        return torch.tanh(mean + torch.randn_like(mean) * std)

    def q_avg_two(self, z: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        """Mean of two random Q members' decoded values, fp32 [...]."""
        members = torch.randperm(len(self.q[0][1]))[:2].tolist()
        x = torch.cat([z, a], dim=-1).to(self.dtype)
        values = []
        for m in members:  # each member on views of its own parameters: no gathered copy of the weights
            h = x
            for kind, w, b in self.q:
                if kind == "norm":  # eps: nn.LayerNorm's default, as make_mlp
                    h = _MISH(F.layer_norm(h.float(), h.shape[-1:], w[m], b[m])).to(self.dtype)
                else:
                    h = F.linear(h, w[m], b[m])
            values.append(two_hot_decode(h.float(), self.vmin, self.vmax, self.num_bins))
        return ((values[0] + values[1]) / 2).squeeze(-1)


def _ended(head, z: torch.Tensor) -> torch.Tensor:
    """The termination ``head`` says "ended" (logit > 0), as float [...]; zeros without a head."""
    if head is None:
        return torch.zeros(z.shape[:-1], device=z.device)
    return (head(z).squeeze(-1) > 0).float()


class ModuleNetworks:
    """The planner's network calls on the agent's own fp32 modules (the reference path)."""

    def __init__(self, agent: TdMpc2Agent) -> None:
        self.agent = agent
        q = agent.q_ensemble
        self.vmin, self.vmax, self.num_bins = q.vmin, q.vmax, q.num_bins
        self._dyn = agent.world_model.dynamics.module
        self._rew = agent.world_model.reward_head.module
        self._pi = agent.policy_prior.module
        self._term = agent.termination.module if agent.termination is not None else None

    def refresh(self) -> None:
        """Nothing to refresh: the modules are used live."""

    def encode(self, obs: torch.Tensor) -> torch.Tensor:
        return self.agent.encoder(obs.float())

    def step(self, z: torch.Tensor, a: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        za = torch.cat([z.expand(*a.shape[:-1], z.shape[-1]), a], dim=-1)
        reward = two_hot_decode(self._rew(za), self.vmin, self.vmax, self.num_bins)
        return self._dyn(za), reward.squeeze(-1)

    def ended(self, z: torch.Tensor) -> torch.Tensor:
        return _ended(self._term, z)

    def policy(self, z: torch.Tensor, sample: bool = True) -> torch.Tensor:
        action, mean = self._pi(z)[:2]
        return action if sample else mean

    def q_avg_two(self, z: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        return self.agent.q_ensemble.reduce_values(z, a, reduction="avg", source="detached").squeeze(-1)
