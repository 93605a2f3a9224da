"""Scalar encodings used by TD-MPC2: symlog/symexp, two-hot bins and SimNorm.

These are thin, documented entry points over TorchRL's shipped helpers
(``torchrl.objectives.tdmpc2.symlog_two_hot`` and
``torchrl.modules.models.tdmpc2.symlog_two_hot_decode`` /
``SimplicialNormalization``) so the rest of the package has one import site and
the tests verify exactly the functions the agent uses.
"""

from __future__ import annotations

import torch
from torchrl.modules.models.tdmpc2 import SimplicialNormalization, symlog_two_hot_decode
from torchrl.objectives.tdmpc2 import symlog_two_hot, symlog_two_hot_cross_entropy

__all__ = [
    "SimNorm",
    "symexp",
    "symlog",
    "two_hot",
    "two_hot_ce",
    "two_hot_decode",
]

def _transposed_softmax_is_faster() -> bool:
    """Whether SimNorm should take its softmax over a transposed layout on this CPU (its kernels are AVX-512)."""
    return torch.backends.cpu.get_cpu_capability() == "AVX512"


class SimNorm(SimplicialNormalization):
    """Simplicial normalisation: softmax over consecutive groups of ``dim`` features.

    Same function as TorchRL's ``SimplicialNormalization``. Which layout is faster for the softmax over
    groups of 8 depends on the CPU's vector width: with AVX-512 kernels ``aten::_softmax`` over a last
    dimension of 8 is not vectorised, and a transposed, contiguous ``[..., dim, groups]`` view is much faster;
    with AVX2 kernels the plain last-dimension softmax is the faster one (figures in ``docs/performance.md``).
    ``transposed`` picks the layout (default: by
    ``torch.backends.cpu.get_cpu_capability()``; the plain one on other devices). Low-precision inputs are
    normalised in fp32.
    """

    #: softmax over a transposed copy (faster with AVX-512 kernels); ``False``: over the last dimension
    transposed: bool = _transposed_softmax_is_faster()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.shape[-1] % self.dim:
            raise ValueError(f"The last input dimension must be divisible by dim={self.dim}, got {x.shape[-1]}.")
        shape = x.shape
        groups = x.float().reshape(*shape[:-1], -1, self.dim)
        if self.transposed and x.device.type == "cpu":
            out = torch.softmax(groups.transpose(-1, -2).contiguous(), dim=-2).transpose(-1, -2).reshape(shape)
        else:
            out = torch.softmax(groups, dim=-1).reshape(shape)
        return out.to(x.dtype) if x.dtype != torch.float32 else out


def symlog(x: torch.Tensor) -> torch.Tensor:
    """``sign(x) * log(1 + |x|)``."""
    return torch.sign(x) * torch.log1p(x.abs())


def symexp(x: torch.Tensor) -> torch.Tensor:
    """Inverse of :func:`symlog`: ``sign(x) * (exp(|x|) - 1)``."""
    return torch.sign(x) * torch.expm1(x.abs())


def two_hot(value: torch.Tensor, vmin: float, vmax: float, num_bins: int) -> torch.Tensor:
    """Encode ``value[..., 1]`` as a two-hot vector over a symlog-spaced support."""
    return symlog_two_hot(value, vmin, vmax, num_bins)


def two_hot_decode(logits: torch.Tensor, vmin: float, vmax: float, num_bins: int) -> torch.Tensor:
    """Decode categorical logits (softmax-weighted support, then symexp) to ``[..., 1]``."""
    return symlog_two_hot_decode(logits, vmin, vmax, num_bins)


def two_hot_ce(
    logits: torch.Tensor, target: torch.Tensor, vmin: float, vmax: float, num_bins: int
) -> torch.Tensor:
    """Cross-entropy between logits and the two-hot encoding of ``target`` (``[..., 1]``)."""
    return symlog_two_hot_cross_entropy(logits, target, vmin, vmax, num_bins)
