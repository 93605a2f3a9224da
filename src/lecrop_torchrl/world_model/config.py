"""Agent hyper-parameters: one dataclass whose defaults are the paper's Table I.

The recipes keep the named presets as YAML (``recipes/config/agent/{paper,cpu}.yaml``);
:func:`AgentConfig.from_dict` validates such a mapping and rejects unknown fields with
one clear message.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

PLANNER_MODES = ("full", "h1", "prior")
ENCODERS = ("mlp", "conv")


@dataclass
class AgentConfig:
    """TD-MPC2 model, optimisation and MPPI settings (defaults: paper Table I).

    Architecture follows TD-MPC2: every hidden layer is Linear → (Dropout) → LayerNorm →
    Mish; the encoder has ``num_enc_layers - 1`` hidden layers of ``enc_dim``; dynamics,
    reward, policy prior and each Q member have ``mlp_depth - 1`` hidden layers of
    ``mlp_dim`` (``mlp_depth`` counts linear layers, so depth 3 = two hidden layers).
    """

    # --- model (Table I) ---
    latent_dim: int = 512
    mlp_dim: int = 512
    mlp_depth: int = 3
    enc_dim: int = 256
    num_enc_layers: int = 2
    simnorm_dim: int = 8
    num_q: int = 5
    num_bins: int = 101
    vmin: float = -10.0
    vmax: float = 10.0
    q_dropout: float = 0.01
    log_std_min: float = -10.0
    log_std_max: float = 2.0
    #: episodes end on failure (crop_row: collision): learn a termination head and cut imagined
    #: returns after a predicted termination (TD-MPC2's episodic option; TorchRL 0.15 has none)
    episodic: bool = False
    encoder: str = "mlp"  # "conv": small conv stem over the [3,56,80] heatmap (option, not default)
    heatmap_shape: tuple[int, int, int] = (3, 56, 80)
    # --- optimisation ---
    batch_size: int = 512
    lr: float = 3.75e-4
    enc_lr_scale: float = 0.3
    grad_clip_norm: float = 20.0
    tau: float = 0.01
    rho: float = 0.5
    consistency_coef: float = 20.0
    reward_coef: float = 0.1
    value_coef: float = 0.1
    termination_coef: float = 1.0
    #: weight of the (rare) terminal transitions in the termination BCE (1: TD-MPC2's plain BCE)
    termination_pos_weight: float = 1.0
    #: weight of the terminal transitions in the value loss (1: TD-MPC2's); their TD target is the reward alone,
    #: and in a buffer of slices they are so rare that a Q blind to them costs the loss almost nothing
    value_terminal_weight: float = 1.0
    entropy_coef: float = 1e-4
    buffer_size: int = 1_000_000
    seed_steps: int = 5500
    discount: float = 0.99
    horizon: int = 3
    # --- MPPI (Table I) ---
    iterations: int = 3
    num_samples: int = 256
    num_elites: int = 48
    num_pi_trajs: int = 16
    temperature: float = 0.5
    min_std: float = 0.05
    max_std: float = 2.0
    prior_coef: float = 0.2
    planner_mode: str = "full"

    def __post_init__(self) -> None:
        if self.latent_dim % self.simnorm_dim:
            raise ValueError(
                f"agent.latent_dim={self.latent_dim} must be divisible by agent.simnorm_dim={self.simnorm_dim}"
            )
        if self.planner_mode not in PLANNER_MODES:
            raise ValueError(f"agent.planner_mode must be one of {PLANNER_MODES}, got {self.planner_mode!r}")
        if self.encoder not in ENCODERS:
            raise ValueError(f"agent.encoder must be one of {ENCODERS}, got {self.encoder!r}")
        if not 0 <= self.prior_coef <= 1:
            raise ValueError(f"agent.prior_coef must be in [0, 1], got {self.prior_coef}")
        if self.mlp_depth < 2 or self.num_enc_layers < 1:
            raise ValueError("agent.mlp_depth must be >= 2 and agent.num_enc_layers >= 1")
        if not 1 <= self.num_elites <= self.num_samples or not 0 <= self.num_pi_trajs < self.num_samples:
            raise ValueError("agent: need 1 <= num_elites <= num_samples and 0 <= num_pi_trajs < num_samples")
        self.heatmap_shape = tuple(int(v) for v in self.heatmap_shape)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | None, *, where: str = "agent config") -> AgentConfig:
        """Build from a mapping (e.g. a hydra node); unknown keys are a clear error."""
        data = dict(data or {})
        data.pop("name", None)
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"{where}: unknown field(s) {unknown}; known fields are {sorted(known)}")
        return cls(**data)

    def to_dict(self) -> dict[str, Any]:
        """Plain-python mapping (for checkpoints and logs)."""
        out = dataclasses.asdict(self)
        out["heatmap_shape"] = list(self.heatmap_shape)
        return out

    @property
    def planning_horizon(self) -> int:
        """Horizon actually planned over: ``H`` for ``full``, 1 for ``h1`` (``prior`` does not plan)."""
        return 1 if self.planner_mode == "h1" else self.horizon
