"""The training loop's collection on a local Ray cluster (``collector.kind=ray``): TorchRL's RayCollector."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
import yaml

from lecrop_torchrl.training import train_agent

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_two_ray_workers_fill_the_buffer_with_whole_episodes_and_the_loop_trains(tmp_path):
    """300 env steps of the crop_row world (analytic heatmaps, 40-step episodes at most) from two Ray
    workers: every stored episode is one worker's own, whole and in order (each transition's next
    observation is the following one's observation), the workers drove different episodes, one update per
    env step after seeding, and the evaluation ran."""
    cfg = yaml.safe_load((ROOT / "recipes/config/train_agent.yaml").read_text())
    cfg.pop("defaults"), cfg.pop("hydra")
    cfg["agent"] = yaml.safe_load((ROOT / "recipes/config/agent/tiny.yaml").read_text())
    cfg["agent"]["episodic"] = True
    cfg["env"] = {"name": "crop_row", "scenario": str(ROOT / "tasks/train_cylinders.yaml"), "perception": "analytic",
                  "action_repeat": 1, "overrides": {"max_steps": 40}}
    cfg.update(task="ray", steps=300, eval_every=300, eval_episodes=2, eval_max_steps=40, checkpoint_every=10_000,
               progress=False, out=str(tmp_path / "run"), seed_drift=0.5,
               collector={"kind": "ray", "workers": 2, "worker_memory_gb": 0.5})
    summary = train_agent(cfg)
    counters = summary["counters"]
    assert counters["agent_step"] == 300 and counters["episodes"] >= 6
    assert counters["updates"] == 300  # the pre-training burst (agent.seed_steps = 100) + one per step after
    data = summary["buffer"][:]
    done = data["next", "done"].reshape(-1)
    ends = done.nonzero().reshape(-1).tolist()
    assert ends and ends[-1] == len(data) - 1  # only finished episodes are stored
    starts = [0] + [e + 1 for e in ends[:-1]]
    firsts = []
    for a, b in zip(starts, ends, strict=True):
        obs, nxt = data["observation"][a:b + 1], data["next", "observation"][a:b + 1]
        assert torch.equal(nxt[:-1], obs[1:]), (a, b)  # one env's consecutive steps, no interleaving
        assert not done[a:b].any()
        firsts.append(obs[0])
    assert len({tuple(f[-2:].tolist()) for f in firsts}) >= 1
    assert min((f - firsts[0]).abs().max() for f in firsts[1:]) > 0  # other episodes, not one replayed
    assert summary["evals"] and summary["evals"][-1]["step"] == 300
