"""Q ensemble that evaluates only the two members a TD-MPC2 reduction uses.

TorchRL's ``TdMpc2QEnsemble.reduce`` runs all ``num_q`` members through ``torch.vmap`` and
then keeps two random ones; for the TD target, the actor objective and planning that is
``num_q / 2`` times the needed work (2.5× for five members). This subclass picks the two
members first and vmaps over their stacked parameters only — the same estimator (two
members drawn uniformly without replacement, min or mean of their decoded values).
"""

from __future__ import annotations

from typing import Literal

import torch
import torch.nn.functional as F
from tensordict import TensorDictBase
from torch import nn
from torchrl.modules import TdMpc2QEnsemble

from .math import two_hot_decode

__all__ = ["TwoSampleQEnsemble"]


class TwoSampleQEnsemble(TdMpc2QEnsemble):
    """``TdMpc2QEnsemble`` whose :meth:`reduce` only evaluates the two sampled members."""

    def reduce_values(
        self,
        latent: torch.Tensor,
        action: torch.Tensor,
        *,
        reduction: Literal["min", "avg"],
        source: Literal["online", "detached", "target"] = "online",
    ) -> torch.Tensor:
        """Tensor form of :meth:`reduce`: ``[..., 1]`` value of two random members."""
        params, module = self._source(source)
        idx = torch.randperm(self.num_q, device=latent.device)[:2]
        inputs = torch.cat((latent, action.to(latent.dtype)), dim=-1)
        if torch.is_grad_enabled() or module.training:
            logits = torch.vmap(self._call, in_dims=(0, None, None), randomness="different")(
                params[idx], module, inputs)
        else:
            logits = _members_forward(params, module, inputs, idx.tolist())
        values = two_hot_decode(logits.float(), self.vmin, self.vmax, self.num_bins)
        return values.min(dim=0).values if reduction == "min" else values.mean(dim=0)

    def reduce(
        self,
        tensordict: TensorDictBase,
        *,
        reduction: Literal["min", "avg"],
        source: Literal["online", "detached", "target"] = "online",
    ) -> TensorDictBase:
        """Write the two-member min/avg value to ``q_value_key`` (as the stock method)."""
        if reduction not in {"min", "avg"}:
            raise ValueError(f"reduction must be either 'min' or 'avg', got {reduction!r}.")
        latent, action = self._inputs(tensordict)
        tensordict.set(self.q_value_key, self.reduce_values(latent, action, reduction=reduction, source=source))
        return tensordict


def _members_forward(params: TensorDictBase, module: nn.Sequential, inputs: torch.Tensor,
                     members: list[int]) -> torch.Tensor:
    """``module`` evaluated with the parameters of each ensemble member in ``members``: [len(members), ..., out].

    What ``torch.vmap(functional_call)`` over ``params[members]`` computes, written by hand for inference:
    at the planner's sizes (272 rows, 256 wide) vmap's overhead (gathering the members' parameters,
    swapping them into the module, broadcasting the biases of its batched matmuls) cost about as much as
    the matmuls themselves on this CPU (profiled). Here each member is a few plain ``F.linear`` /
    ``F.layer_norm`` calls on views of its parameters. Handles the layers TD-MPC2 Q-networks are made of
    (Linear, LayerNorm, Dropout in eval mode, element-wise activations).
    """
    out = []
    for m in members:
        x = inputs
        for name, layer in module.named_children():
            if isinstance(layer, nn.Linear):
                x = F.linear(x, params[name, "weight"][m], params[name, "bias"][m])
            elif isinstance(layer, nn.LayerNorm):
                x = F.layer_norm(x, layer.normalized_shape, params[name, "weight"][m], params[name, "bias"][m],
                                 layer.eps)
            elif isinstance(layer, nn.Dropout):
                continue  # inference: identity
            elif next(layer.parameters(recurse=False), None) is None:
                x = layer(x)
            else:
                raise TypeError(f"Q forward: unsupported layer {layer!r}")
        out.append(x)
    return torch.stack(out)
