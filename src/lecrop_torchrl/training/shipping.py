"""Ship a trained agent: weights (no optimiser, no buffer) + a manifest, under ``checkpoints/lecropfollow/``.

The manifest holds the training config, env steps, updates, wall-clock time (summed over resumes), the
training-time evaluation returns, the commit, and the summaries of any navigation runs it is given.
"""

from __future__ import annotations

import json
import os
import platform
from pathlib import Path

import torch

from lecrop_torchrl.io import sha256_file, write_json_atomic
from lecrop_torchrl.provenance import git_commit
from lecrop_torchrl.world_model import agent_from_checkpoint, read_checkpoint, save_checkpoint

NAV_FIELDS = ("method", "scenario", "perception", "num_runs", "success_rate", "mean_collisions", "std_collisions",
              "mean_max_dist_without_collision", "wall_time_s")


def ship_agent(run: Path, out: Path, nav: list[Path], checkpoint: str = "checkpoint.pt") -> dict:
    """Write ``run``'s ``checkpoint`` as ``out/agent.pt`` (weights and signature, no optimiser or buffer) and its
    ``manifest.json``; ``nav``: ``navigate.py`` summaries whose headline figures the manifest copies."""
    ckpt = run / checkpoint
    payload = read_checkpoint(ckpt)  # clear error if missing or corrupt
    agent = agent_from_checkpoint(ckpt)
    cfg = payload["extra"].get("config", {})
    counters = payload["counters"]
    commit = git_commit(mark_dirty=True)  # before writing: the new weights would make the tree dirty
    out.mkdir(parents=True, exist_ok=True)
    weights = save_checkpoint(out / "agent.pt", agent, None, counters=counters, extra={"config": cfg})
    evals = payload["extra"].get("evals", [])
    wall = payload["extra"].get("wall_s") or (evals[-1]["wall_s"] if evals else None)
    manifest = {
        "what": "LeCropFollow TD-MPC2 agent (world model + policy prior + Q ensemble), planner settings in config.agent",
        "weights": weights.name,
        "size_bytes": weights.stat().st_size,
        "sha256": sha256_file(weights),  # checked whenever the weights load (lecrop_torchrl.io.verify_manifest_sha256)
        "parameters": agent.num_parameters(),
        "env": cfg.get("env", {}),
        "config": cfg,
        "command": f"python recipes/train_lecropfollow.py (run folder {run})",
        "selected_checkpoint": checkpoint,
        "env_steps": counters.get("agent_step"),
        "agent_steps": counters.get("agent_step"),
        "updates": counters.get("updates"),
        "episodes": counters.get("episodes"),
        "wall_clock_s": wall,
        "eval": {
            "training_returns": evals,
            "navigation": [{k: json.loads(p.read_text()).get(k) for k in NAV_FIELDS} | {"summary": str(p)}
                           for p in nav],
        },
        "commit": commit,
        "machine": {"cpu_count": os.cpu_count(), "platform": platform.platform(), "torch": torch.__version__},
        "backbone": "checkpoints/rowfollownet/model.pt",
    }
    write_json_atomic(manifest, out / "manifest.json")
    return manifest
