"""TD-MPC2 world model on TorchRL: components, config, math, learner, checkpoints."""

from .agent import POLICY_OUT_KEYS, TdMpc2Agent
from .checkpoint import (
    CheckpointError,
    agent_from_checkpoint,
    load_checkpoint,
    read_checkpoint,
    save_checkpoint,
)
from .config import AgentConfig
from .learner import NonFiniteLossError, TdMpc2Learner
from .loss import EpisodicTdMpc2Loss
from .math import SimNorm, symexp, symlog, two_hot, two_hot_ce, two_hot_decode

__all__ = [
    "POLICY_OUT_KEYS",
    "AgentConfig",
    "CheckpointError",
    "EpisodicTdMpc2Loss",
    "agent_from_checkpoint",
    "NonFiniteLossError",
    "SimNorm",
    "TdMpc2Agent",
    "TdMpc2Learner",
    "load_checkpoint",
    "read_checkpoint",
    "save_checkpoint",
    "symexp",
    "symlog",
    "two_hot",
    "two_hot_ce",
    "two_hot_decode",
]
