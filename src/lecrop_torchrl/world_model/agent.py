"""Assembly of the five TD-MPC2 components as TensorDict modules.

``h`` (encoder), ``d`` (dynamics), ``r`` (reward) form a ``torchrl.modules.WorldModel``;
the five-member distributional Q ensemble is TorchRL's ``TdMpc2QEnsemble`` (subclassed in
``ensemble.py`` to evaluate only the two members a reduction uses; parameters
stacked with ``tensordict.from_modules`` and evaluated with ``torch.vmap``); the policy
prior ``π`` is TorchRL's TD-MPC2 squashed-Gaussian prior in a ``TensorDictModule``.

TensorDict keys: ``observation`` → ``latent``; (``latent``, ``action``) →
``("next", "latent")`` and ``("next", "reward_logits")``; ``latent`` → ``action``,
``mean``, ``log_std``, ``entropy``, ``scaled_entropy``; (``latent``, ``action``) →
``q_logits`` [..., num_q, num_bins]; with ``cfg.episodic`` also ``("next", "latent")`` →
``("next", "termination_logits")`` [..., 1] (the termination head ``c``).
"""

from __future__ import annotations

from typing import Any

from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.modules import WorldModel

# TorchRL's TD-MPC2 policy head (tanh-squashed Gaussian with bounded log-std and the
# entropy terms TdMpc2Loss consumes). It is module-private in TorchRL 0.15 but is what the
# stock factory uses, so we reuse it rather than re-implement it.
from torchrl.modules.models.tdmpc2 import _TdMpc2PolicyPrior

from .config import AgentConfig
from .ensemble import TwoSampleQEnsemble
from .layers import ConvHeatmapEncoder, make_mlp

__all__ = ["POLICY_OUT_KEYS", "TdMpc2Agent"]

POLICY_OUT_KEYS = ["action", "mean", "log_std", "entropy", "scaled_entropy"]


class TdMpc2Agent(nn.Module):
    """Container of ``world_model`` (h, d, r), ``q_ensemble`` (Q₁..Q₅) and ``policy_prior`` (π).

    Args:
        cfg: agent hyper-parameters.
        obs_dim: flat observation size (13442 for the crop-row heatmap observation).
        action_dim: action size (actions live in [-1, 1]).
    """

    def __init__(self, cfg: AgentConfig, obs_dim: int, action_dim: int) -> None:
        super().__init__()
        self.cfg = cfg
        self.obs_dim = int(obs_dim)
        self.action_dim = int(action_dim)
        L, A = cfg.latent_dim, action_dim
        hidden = [cfg.mlp_dim] * (cfg.mlp_depth - 1)
        if cfg.encoder == "conv":
            enc_net: nn.Module = ConvHeatmapEncoder(
                obs_dim, cfg.heatmap_shape, L, cfg.enc_dim, cfg.simnorm_dim
            )
        else:
            enc_hidden = [cfg.enc_dim] * max(cfg.num_enc_layers - 1, 1)
            enc_net = make_mlp(obs_dim, L, enc_hidden, simnorm_dim=cfg.simnorm_dim)
        encoder = TensorDictModule(enc_net, in_keys=["observation"], out_keys=["latent"])
        dynamics = TensorDictModule(
            make_mlp(L + A, L, hidden, simnorm_dim=cfg.simnorm_dim),
            in_keys=["latent", "action"],
            out_keys=[("next", "latent")],
        )
        reward = TensorDictModule(
            make_mlp(L + A, cfg.num_bins, hidden, zero_last=True),
            in_keys=["latent", "action"],
            out_keys=[("next", "reward_logits")],
        )
        self.world_model = WorldModel(encoder, dynamics, reward)
        #: ``c(z')``: logit of "this transition ended the episode" (episodic tasks only)
        self.termination = (
            TensorDictModule(
                make_mlp(L, 1, hidden),
                in_keys=[("next", "latent")],
                out_keys=[("next", "termination_logits")],
            )
            if cfg.episodic
            else None
        )
        self.policy_prior = TensorDictModule(
            _TdMpc2PolicyPrior(make_mlp(L, 2 * A, hidden), cfg.log_std_min, cfg.log_std_max),
            in_keys=["latent"],
            out_keys=list(POLICY_OUT_KEYS),
        )
        self.q_ensemble = TwoSampleQEnsemble(
            [make_mlp(L + A, cfg.num_bins, hidden, dropout=cfg.q_dropout, zero_last=True) for _ in range(cfg.num_q)],
            num_bins=cfg.num_bins,
            vmin=cfg.vmin,
            vmax=cfg.vmax,
        )

    # ------------------------------------------------------------------ helpers
    @property
    def encoder(self) -> nn.Module:
        """The plain encoder network ``h``."""
        return self.world_model.encoder.module

    def encoder_parameters(self) -> list[nn.Parameter]:
        """Parameters of ``h`` (trained at ``lr * enc_lr_scale`` as in TD-MPC2)."""
        return list(self.world_model.encoder.parameters())

    def model_parameters(self) -> list[nn.Parameter]:
        """Parameters of d, r, c (episodic) and the online Q ensemble (target Q excluded)."""
        params = list(self.world_model.dynamics.parameters()) + list(self.world_model.reward_head.parameters())
        if self.termination is not None:
            params += list(self.termination.parameters())
        return params + list(self.q_ensemble.q_params.values(True, True))

    def num_parameters(self) -> int:
        """Trainable parameter count (target Q excluded)."""
        n = sum(p.numel() for p in self.encoder_parameters() + self.model_parameters())
        return n + sum(p.numel() for p in self.policy_prior.parameters())

    def signature(self) -> dict[str, Any]:
        """What a checkpoint must match to be loadable into this agent."""
        return {"obs_dim": self.obs_dim, "action_dim": self.action_dim, "agent": self.cfg.to_dict()}
