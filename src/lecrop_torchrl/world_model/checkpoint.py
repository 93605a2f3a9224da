"""Atomic, validated agent checkpoints.

A checkpoint is one ``torch.save`` file holding a format tag, the agent signature
(observation/action sizes and the full agent config), the agent and learner states, the
training counters, the RNG states and optional extras (e.g. the replay buffer). It is
written to a temporary file in the same folder and moved into place with ``os.replace``,
so a crash never leaves a half-written checkpoint under the final name.
"""

from __future__ import annotations

import os
import random
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..io import ChecksumError, torch_save_atomic, verify_manifest_sha256
from .agent import TdMpc2Agent
from .learner import TdMpc2Learner

__all__ = ["FORMAT", "CheckpointError", "agent_from_checkpoint", "load_checkpoint", "rng_state", "save_checkpoint", "set_rng_state"]

FORMAT = "lecrop_torchrl.tdmpc2/1"


class CheckpointError(RuntimeError):
    """The checkpoint is missing, corrupt, of another format, or does not match the agent."""


def rng_state() -> dict[str, Any]:
    """Python, NumPy and torch RNG states."""
    return {"python": random.getstate(), "numpy": np.random.get_state(), "torch": torch.get_rng_state()}


def set_rng_state(state: dict[str, Any]) -> None:
    """Inverse of :func:`rng_state`."""
    random.setstate(state["python"])
    np.random.set_state(state["numpy"])
    torch.set_rng_state(state["torch"])


def save_checkpoint(
    path: str | os.PathLike,
    agent: TdMpc2Agent,
    learner: TdMpc2Learner | None = None,
    *,
    counters: dict[str, int] | None = None,
    extra: dict[str, Any] | None = None,
) -> Path:
    """Write a checkpoint atomically and return its path."""
    payload = {
        "format": FORMAT,
        "signature": agent.signature(),
        "agent": agent.state_dict(),
        "learner": None if learner is None else learner.state_dict(),
        "counters": dict(counters or {}),
        "rng": rng_state(),
        "extra": extra or {},
    }
    return torch_save_atomic(payload, path)


def _diff(expected: Any, found: Any, prefix: str = "") -> list[str]:
    if isinstance(expected, dict) and isinstance(found, dict):
        out = []
        for key in sorted(set(expected) | set(found)):
            out += _diff(expected.get(key), found.get(key), f"{prefix}{key}.")
        return out
    if isinstance(expected, (list, tuple)) and isinstance(found, (list, tuple)):
        expected, found = list(expected), list(found)
    return [] if expected == found else [f"{prefix[:-1]}: checkpoint has {found!r}, agent has {expected!r}"]


def _with_defaults(signature: dict[str, Any], *, where: str) -> dict[str, Any]:
    """``signature`` with the agent config fields it predates at their defaults (a field added later keeps the
    earlier behaviour at its default, so a checkpoint from before it still matches an agent that leaves it there)."""
    from .config import AgentConfig

    if not isinstance(signature.get("agent"), dict):
        return signature
    return {**signature, "agent": AgentConfig.from_dict(signature["agent"], where=where).to_dict()}


def read_checkpoint(path: str | os.PathLike) -> dict[str, Any]:
    """Load and format-check a checkpoint file (no agent needed)."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path} does not exist")
    try:
        verify_manifest_sha256(path)  # shipped weights: the file must be the one the manifest describes
    except ChecksumError as err:
        raise CheckpointError(str(err)) from None
    try:
        payload = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as err:  # noqa: BLE001 - any unpickling failure means a corrupt file
        raise CheckpointError(f"checkpoint {path} is corrupt or truncated ({type(err).__name__}: {err})") from err
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        found = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
        raise CheckpointError(f"checkpoint {path} has format {found!r}, expected {FORMAT!r}")
    return payload


def load_checkpoint(
    path: str | os.PathLike,
    agent: TdMpc2Agent,
    learner: TdMpc2Learner | None = None,
    *,
    restore_rng: bool = True,
) -> dict[str, Any]:
    """Restore ``agent`` (and ``learner``, RNG) from ``path``; returns the payload.

    Raises:
        CheckpointError: missing/corrupt file, other format, or a signature mismatch
            (observation/action size or any agent config field), naming what differs.
    """
    payload = read_checkpoint(path)
    diffs = _diff(agent.signature(), _with_defaults(payload["signature"], where=f"checkpoint {path}"))
    if diffs:
        raise CheckpointError(f"checkpoint {path} does not match this agent: " + "; ".join(diffs))
    try:
        agent.load_state_dict(payload["agent"])
        if learner is not None and payload["learner"] is not None:
            learner.load_state_dict(payload["learner"])
    except (RuntimeError, KeyError, ValueError) as err:
        raise CheckpointError(f"checkpoint {path}: state does not fit the agent ({err})") from err
    if restore_rng:
        set_rng_state(payload["rng"])
    return payload


def agent_from_checkpoint(path: str | os.PathLike) -> TdMpc2Agent:
    """Build the agent a checkpoint describes and load its weights (for evaluation/navigation)."""
    from .config import AgentConfig

    payload = read_checkpoint(path)
    sig = payload["signature"]
    agent = TdMpc2Agent(AgentConfig.from_dict(sig["agent"], where=f"checkpoint {path}"), sig["obs_dim"], sig["action_dim"])
    try:
        agent.load_state_dict(payload["agent"])
    except (RuntimeError, KeyError) as err:
        raise CheckpointError(f"checkpoint {path}: state does not fit its own signature ({err})") from err
    agent.eval()
    return agent
