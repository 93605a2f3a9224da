"""Train the TD-MPC2 agent (world model + batched MPPI planner) on crop_row or a dm_control task.

    python recipes/train_agent.py env=dmc task=cartpole-balance agent=cpu
    python recipes/train_agent.py --config-name lecropfollow                 # cylinders, backbone heatmaps
    python recipes/train_agent.py resume=outputs/train_agent/<run>/checkpoint.pt

The loop is :mod:`lecrop_torchrl.training.loop`; ``recipes/config/train_agent.yaml`` documents every key.
"""

from __future__ import annotations

import json
import sys

import hydra
from omegaconf import DictConfig, OmegaConf

from lecrop_torchrl.training import TrainingDiverged, train_agent
from lecrop_torchrl.world_model import CheckpointError


@hydra.main(version_base="1.3", config_path="config", config_name="train_agent")
def main(cfg: DictConfig) -> None:
    try:
        summary = train_agent(OmegaConf.to_container(cfg, resolve=True))
    except (TrainingDiverged, CheckpointError, ValueError) as err:
        print(f"train_agent: {err}", file=sys.stderr)
        raise SystemExit(1) from err
    last = summary["evals"][-1] if summary["evals"] else None
    print(json.dumps({"counters": summary["counters"], "last_eval": last, "out": summary["out"]}))


if __name__ == "__main__":
    main()
