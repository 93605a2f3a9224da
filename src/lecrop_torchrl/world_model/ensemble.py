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
from tensordict import TensorDictBase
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
        logits = torch.vmap(self._call, in_dims=(0, None, None), randomness="different")(params[idx], module, inputs)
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
