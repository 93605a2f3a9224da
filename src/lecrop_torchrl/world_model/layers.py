"""Network builders for the TD-MPC2 components (plain ``nn.Module``s), and whether this CPU has native bf16.

Layer layout is TD-MPC2's: each hidden layer is Linear → (Dropout) → LayerNorm → Mish, the
output layer is linear (optionally followed by LayerNorm + SimNorm for latent-valued
outputs). We build on ``torchrl.modules.MLP`` exactly as TorchRL's own TD-MPC2 factory does
(``torchrl.trainers.algorithms.configs.modules._make_tdmpc2_mlp``); that helper is private,
so this module owns an equivalent public builder instead of importing it.
"""

from __future__ import annotations

import torch
from torch import nn
from torchrl.modules import MLP

from .math import SimNorm

__all__ = ["ConvHeatmapEncoder", "FastDropout", "FastMish", "make_mlp"]


def _mish_exp(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``(mish(x), eˣ)`` as ``x − 2x / (n + 2)``, ``n = eˣ (eˣ + 2)``; ``x`` clamped at 20 inside the exponential."""
    e = x.clamp(max=20.0).exp_()
    return torch.addcdiv(x, x, e.add(2.0).mul_(e).add_(2.0), value=-2.0), e


class _MishClosedForm(torch.autograd.Function):
    """Mish in the ``exp`` form with its derivative in closed form (vmap rule generated: the Q ensemble trains under vmap).

    With ``d = n + 2``: ``mish'(x) = tanh(sp) + x σ(x) sech²(sp) = (n + 4 x eˣ (eˣ + 1) / d) / d``
    (``tanh(sp) = n / d``, ``σ(x) sech²(sp) = 4 eˣ (eˣ + 1) / d²``): no transcendental call in the backward.
    """

    generate_vmap_rule = True

    @staticmethod
    def forward(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return _mish_exp(x)

    @staticmethod
    def setup_context(ctx, inputs, output) -> None:
        ctx.save_for_backward(inputs[0], output[1])
        ctx.mark_non_differentiable(output[1])

    @staticmethod
    def backward(ctx, grad: torch.Tensor, _grad_e: torch.Tensor) -> torch.Tensor:
        x, e = ctx.saved_tensors
        n = e.add(2.0).mul_(e)
        r = n.add(2.0).reciprocal_()  # 1 / d
        q = x * e
        q = torch.addcmul(q, q, e).mul_(r).mul_(4.0)  # 4 x eˣ (eˣ + 1) / d
        return grad * n.add_(q).mul_(r)


class FastMish(nn.Module):
    """Mish, ``x · tanh(softplus(x))``, written as ``x − 2x / (n + 2)``, ``n = eˣ (eˣ + 2)``.

    The same function as ``nn.Mish`` (``tanh(log(1 + eˣ)) = ((1 + eˣ)² − 1) / ((1 + eˣ)² + 1)``; max abs
    difference ~1e-6 in fp32, gradient ~2e-7). ``aten::mish`` and ``aten::softplus`` are slow kernels on
    the CPUs this runs on (``docs/performance.md``). Inference (planning) runs the form in place; with autograd
    a closed-form backward (:class:`_MishClosedForm`). ``x`` is clamped at 20 inside the exponential
    (``n / (n + 2)`` is 1 in fp32 there), so nothing overflows. The ``x − 2x / (n + 2)`` form is one fused
    ``addcdiv`` with two allocations instead of four for ``x · n / (n + 2)`` (same-seed actions within 6e-8).
    """

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # bf16 transcendental kernels are slower than fp32 ones on CPUs: compute in fp32
        xf = x if x.dtype == torch.float32 else x.float()
        # keyed on grad mode, not ``xf.requires_grad``: that reads False on vmap's batched tensors
        out = _MishClosedForm.apply(xf)[0] if torch.is_grad_enabled() else _mish_exp(xf)[0]
        return out if out.dtype == x.dtype else out.to(x.dtype)


class FastDropout(nn.Dropout):
    """Dropout whose mask takes 16 random bits per element: one 64-bit draw serves four elements.

    ``F.dropout`` draws its mask with ``bernoulli_``, one Mersenne-Twister number per element: on the update's
    [5, 768, 512] Q activations that costs far more than the multiply it gates.
    Here ``torch.randint`` over the whole int64 range is viewed as int16 and an element is dropped where its
    16 bits fall below ``round(p·65536) − 32768``, so ``p`` is rounded to a multiple of 1/65536 (0.01 →
    0.010010) and the kept elements are scaled by the exact ``1 / (1 − p)`` of that rounding: still an
    unbiased estimate of the input. Works inside ``torch.vmap(..., randomness="different")`` (TorchRL's
    ensemble call), each member its own mask. Same module type as ``nn.Dropout`` for everything that
    inspects the network (the planners skip it, checkpoints hold no state for it).
    """

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.training or self.p == 0.0:
            return x
        drop = round(self.p * 65536)
        if drop >= 65536:
            return torch.zeros_like(x)
        n = x.shape[-1]
        bits = torch.randint(-(2**63), 2**63 - 1, (*x.shape[:-1], (n + 3) // 4), dtype=torch.int64, device=x.device)
        keep = bits.view(torch.int16)[..., :n] >= drop - 32768
        return torch.where(keep, x * (65536 / (65536 - drop)), 0.0)


def make_mlp(
    in_features: int,
    out_features: int,
    hidden: list[int],
    *,
    simnorm_dim: int | None = None,
    dropout: float = 0.0,
    zero_last: bool = False,
) -> nn.Sequential:
    """TD-MPC2 MLP with ``len(hidden)`` normed hidden layers.

    Args:
        in_features / out_features: input and output sizes.
        hidden: hidden widths.
        simnorm_dim: if given, the output is LayerNorm → SimNorm(simnorm_dim) (latent heads).
        dropout: dropout after the *first* hidden linear only (TD-MPC2's Q-functions), as
            :class:`FastDropout`.
        zero_last: zero the last weight (TD-MPC2 does this for reward and Q heads so the
            initial predictions are 0).
    """
    net = MLP(
        in_features=in_features,
        out_features=out_features,
        depth=len(hidden),
        num_cells=list(hidden),
        activation_class=FastMish,
        norm_class=nn.LayerNorm,
        norm_kwargs=[{"normalized_shape": h} for h in hidden],
        dropout=dropout or None,
        activate_last_layer=False,
    )
    if dropout:
        first, *rest = [i for i, m in enumerate(net) if isinstance(m, nn.Dropout)]
        net[first] = FastDropout(dropout)
        for i in rest:
            net[i].p = 0.0
    if simnorm_dim is not None:
        net.append(nn.LayerNorm(out_features))
        net.append(SimNorm(simnorm_dim))
    for module in net.modules():
        if isinstance(module, nn.Linear):
            nn.init.trunc_normal_(module.weight, std=0.02)
            nn.init.zeros_(module.bias)
    if zero_last:
        with torch.no_grad():
            [m for m in net.modules() if isinstance(m, nn.Linear)][-1].weight.zero_()
    return net


class ConvHeatmapEncoder(nn.Module):
    """Optional small conv stem for ``[heatmap(C*H*W), extra]`` flat observations.

    The first ``C*H*W`` features are reshaped to an image, passed through four strided
    3×3 convolutions (Mish), flattened, concatenated with the remaining features (the
    previous action) and mapped to the SimNorm latent by a TD-MPC2 MLP. Not the default:
    the paper feeds the flattened heatmap to an MLP encoder.
    """

    def __init__(
        self,
        obs_dim: int,
        heatmap_shape: tuple[int, int, int],
        latent_dim: int,
        enc_dim: int,
        simnorm_dim: int,
        channels: int = 16,
    ) -> None:
        super().__init__()
        c, h, w = heatmap_shape
        self.image_dim = c * h * w
        if obs_dim < self.image_dim:
            raise ValueError(f"conv encoder: observation of {obs_dim} floats is smaller than heatmap {heatmap_shape}")
        self.heatmap_shape = (c, h, w)
        self.extra_dim = obs_dim - self.image_dim
        self.stem = nn.Sequential(
            nn.Conv2d(c, channels, 3, stride=2), nn.Mish(),
            nn.Conv2d(channels, channels, 3, stride=2), nn.Mish(),
            nn.Conv2d(channels, channels, 3, stride=2), nn.Mish(),
            nn.Conv2d(channels, channels, 3, stride=1), nn.Flatten(),
        )
        with torch.no_grad():
            n_flat = self.stem(torch.zeros(1, c, h, w)).shape[-1]
        self.head = make_mlp(n_flat + self.extra_dim, latent_dim, [enc_dim], simnorm_dim=simnorm_dim)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        batch = obs.shape[:-1]
        image = obs[..., : self.image_dim].reshape(-1, *self.heatmap_shape)
        feat = self.stem(image).reshape(*batch, -1)
        return self.head(torch.cat([feat, obs[..., self.image_dim :]], dim=-1))
