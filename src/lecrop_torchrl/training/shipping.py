"""Ship a trained agent: weights (no optimiser, no buffer) + a manifest, under ``checkpoints/lecropfollow/``.

The manifest holds the training config, env steps, updates, wall-clock time (summed over resumes), the
training-time evaluation returns, the commit, the robot's ``dynamics_digest()``, the summaries of any navigation runs
it is given, and the headline figures of any value / termination probes (``recipes/probe_value.py``,
``recipes/probe_termination.py``), each naming the checkpoint it scored, so that every seed's figures sit beside the
shipped one's.
"""

from __future__ import annotations

import json
import os
import platform
from pathlib import Path

import torch

from lecrop_torchrl.envs.crop_row import dynamics_digest
from lecrop_torchrl.io import sha256_file, write_json_atomic
from lecrop_torchrl.provenance import git_commit
from lecrop_torchrl.world_model import agent_from_checkpoint, read_checkpoint, save_checkpoint

NAV_FIELDS = ("method", "scenario", "perception", "num_runs", "success_rate", "mean_collisions", "std_collisions",
              "mean_max_dist_without_collision", "wall_time_s")


def probe_summary(path: Path) -> dict:
    """The headline figures of one ``probe_value.py`` or ``probe_termination.py`` record, with the checkpoint it
    scored and the commit that scored it; a file that is neither is refused, naming it."""
    path = Path(path)
    try:
        rec = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise ValueError(f"probe {path}: cannot read it as JSON ({err})") from err
    head = {"probe": str(path), "checkpoint": rec.get("checkpoint"),
            "commit": rec.get("provenance", {}).get("commit")}
    if "q" in rec:  # probe_value.py: the agent's Q against the realised discounted return, held-out episodes
        return head | {"kind": "value", "episodes": rec.get("episodes_driven"),
                       "collided": rec.get("collided"),
                       "corr_q_return_held_out": rec["q"]["corr"], "corr_q_return_all_known": rec["q"]["corr_all_known"],
                       "q_mean": rec["q"]["mean"], "q_spread_5_95": rec["q"]["spread_5_95"]}
    if "agent_head" in rec:  # probe_termination.py: the agent's own termination head on held-out transitions
        a = rec["agent_head"]
        return head | {"kind": "termination", "held_out": rec.get("held_out"), "recall_p_0_5": a["recall"],
                       "false_pos_rate_p_0_5": a["false_pos_rate"], "fp_budget": a["fp_budget"],
                       "recall_at_fp_budget": a["recall_at_fp_budget"], "auc": a["auc"]}
    raise ValueError(f"probe {path}: neither a probe_value.py record (no 'q') nor a probe_termination.py record "
                     "(no 'agent_head')")


def ship_agent(run: Path, out: Path, nav: list[Path], checkpoint: str = "checkpoint.pt",
               probes: list[Path] = ()) -> dict:
    """Write ``run``'s ``checkpoint`` as ``out/agent.pt`` (weights and signature, no optimiser or buffer) and its
    ``manifest.json``; ``nav``: ``navigate.py`` summaries whose headline figures the manifest copies; ``probes``:
    value / termination probe records (:func:`probe_summary`), of this run or of the other seeds'."""
    probe_rows = [probe_summary(p) for p in probes]  # before anything is written: a bad file stops the ship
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
        "probes": probe_rows,
        "commit": commit,
        "robot_dynamics": dynamics_digest(),  # the robot and world physics the agent was trained on
        "machine": {"cpu_count": os.cpu_count(), "platform": platform.platform(), "torch": torch.__version__},
        "backbone": "checkpoints/rowfollownet/model.pt",
    }
    write_json_atomic(manifest, out / "manifest.json")
    return manifest
