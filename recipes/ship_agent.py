"""Ship a trained agent: weights (no optimiser, no buffer) + a manifest, under ``checkpoints/lecropfollow/``.

    python recipes/ship_agent.py run=outputs/train_agent/lecropfollow-s1 [out=checkpoints/lecropfollow]
        [nav=outputs/eval/gap_row/summary.json ...]

``run`` is a ``recipes/train_agent.py`` output folder (its ``checkpoint.pt`` is read, or
``checkpoint=best.pt``: the weights of the best training-world evaluation, written with ``keep_best=true``).
The manifest holds the training config, env steps, updates, wall-clock time on this machine (summed over
resumes), the training-time evaluation returns, the commit, and the summaries of any navigation runs passed
as ``nav`` (each a ``navigate.py`` ``summary.json``; their headline figures are copied in).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

from provenance import git_commit

from lecrop_torchrl.io import write_json_atomic
from lecrop_torchrl.world_model import agent_from_checkpoint, read_checkpoint, save_checkpoint

ROOT = Path(__file__).resolve().parents[1]
NAV_FIELDS = ("method", "scenario", "perception", "num_runs", "success_rate", "mean_collisions", "std_collisions",
              "mean_max_dist_without_collision", "wall_time_s")


def ship(run: Path, out: Path, nav: list[Path], checkpoint: str = "checkpoint.pt") -> dict:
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


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("args", nargs="*", help="run=<train folder> out=<ship folder> nav=<summary.json> ...")
    opts = {"out": str(ROOT / "checkpoints" / "lecropfollow")}
    nav: list[Path] = []
    for item in parser.parse_args(argv).args:
        key, _, value = item.partition("=")
        if key == "nav":
            nav.append(Path(value))
        elif key in ("run", "out", "checkpoint"):
            opts[key] = value
        else:
            raise SystemExit(f"ship_agent: unknown option {key!r} (run=, out=, checkpoint=, nav=)")
    if "run" not in opts:
        raise SystemExit("ship_agent: run=<recipes/train_agent.py output folder> is required")
    manifest = ship(Path(opts["run"]), Path(opts["out"]), nav, opts.get("checkpoint", "checkpoint.pt"))
    print(json.dumps({k: manifest[k] for k in ("weights", "size_bytes", "env_steps", "wall_clock_s", "commit")}))


if __name__ == "__main__":
    sys.exit(main())
