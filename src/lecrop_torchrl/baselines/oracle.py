"""The privileged ``oracle``: a tracking controller on the ground-truth lateral offset and heading.

A reference for what the platform can do (and the demo until the agent exists): no perception, the
simulator's true pose relative to the lane. Same action limits and filter as every method.
"""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule
from torch import nn

from lecrop_torchrl.robot import OMEGA_RANGE, V_RANGE


class OracleController(nn.Module):
    """omega = -k_offset * offset - k_heading * heading, v = v_target; returns the normalised action."""

    def __init__(self, v_target: float = 0.9, k_offset: float = 2.0, k_heading: float = 2.5):
        super().__init__()
        self.v_target, self.k_offset, self.k_heading = v_target, k_offset, k_heading

    def forward(self, offset: torch.Tensor, heading: torch.Tensor) -> torch.Tensor:
        omega = (-self.k_offset * offset - self.k_heading * heading).clamp(*OMEGA_RANGE)
        v = torch.full_like(omega, self.v_target)
        a_v = 2 * (v - V_RANGE[0]) / (V_RANGE[1] - V_RANGE[0]) - 1
        a_w = 2 * (omega - OMEGA_RANGE[0]) / (OMEGA_RANGE[1] - OMEGA_RANGE[0]) - 1
        return torch.stack([a_v, a_w], -1).clamp(-1, 1)


def oracle_policy(**kwargs) -> TensorDictModule:
    """The oracle as a TensorDictModule: reads ``("info","offset")``, ``("info","heading_error")``."""
    return TensorDictModule(OracleController(**kwargs), in_keys=[("info", "offset"), ("info", "heading_error")],
                            out_keys=["action"])
