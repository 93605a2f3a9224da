"""Can the termination head read a collision from the agent's latent? Its recall beside a freshly fitted head's.

    python recipes/probe_termination.py checkpoint=outputs/train_agent/<run>/checkpoint.pt

Collects failure-rich episodes in the cylinder world on analytic heatmaps (``perception=backbone``: the
backbone's, as a phase-2 agent sees them; random start heading and offset,
a random steering bias with noise: most episodes end in a collision within ~70 steps), computes the agent's
predicted next latents ``d(h(o), a)``, and prints, on a held-out third of the episodes, the recall and false
positives at p > 0.5, the ROC area and the recall within a false-positive budget (``fp_budget``, the goal's 5 %)
of (1) the agent's own termination head and (2) a fresh head of the same shape fitted on the other
two thirds with the same weighted BCE while the encoder and dynamics stay frozen. A fresh head that finds the
collisions where the agent's does not means the latent carries them and the agent's head lacked examples.
"""

from __future__ import annotations

from pathlib import Path

import hydra
import numpy as np
import torch
import torch.nn.functional as F
from omegaconf import DictConfig, OmegaConf
from torchrl.envs.utils import step_mdp

from lecrop_torchrl.envs import make_env
from lecrop_torchrl.io import write_json_atomic
from lecrop_torchrl.paths import AGENT_CHECKPOINT
from lecrop_torchrl.provenance import provenance
from lecrop_torchrl.training.metrics import termination_scores
from lecrop_torchrl.world_model.checkpoint import agent_from_checkpoint
from lecrop_torchrl.world_model.layers import make_mlp


def collect(env, n: int, max_heading_deg: float, rng: np.random.Generator):
    """``n`` transitions of perturbed random driving: observations, actions, terminated flags, episode ids."""
    obs, act, term, episode = [], [], [], []
    ep = 0
    while len(obs) < n:
        td = env.reset(spawn_x=float(rng.uniform(2, 20)), spawn_offset=float(rng.uniform(-0.15, 0.15)),
                       spawn_heading=float(np.radians(rng.uniform(-max_heading_deg, max_heading_deg))))
        bias = rng.uniform(-0.6, 0.6)
        for _ in range(200):
            td["action"] = torch.tensor([rng.uniform(0.3, 1.0), np.clip(bias + rng.normal(0, 0.3), -1, 1)],
                                        dtype=torch.float32)
            obs.append(td["observation"].clone())
            act.append(td["action"])
            episode.append(ep)
            td = env.step(td)
            term.append(bool(td["next", "terminated"]))
            if bool(td["next", "done"]):
                break
            td = step_mdp(td)
        ep += 1
    return torch.stack(obs), torch.stack(act), torch.tensor(term, dtype=torch.float32)[:, None], np.array(episode)


def probe(cfg: DictConfig) -> dict[str, dict[str, float]]:
    torch.set_num_threads(int(cfg.threads))
    torch.manual_seed(int(cfg.seed))
    agent = agent_from_checkpoint(cfg.checkpoint or AGENT_CHECKPOINT).eval()
    if agent.termination is None:
        raise SystemExit("probe_termination: this agent has no termination head (agent.episodic=false)")
    env = make_env(cfg.scenario, perception=str(cfg.perception), seed=int(cfg.seed), max_steps=None)
    obs, act, ended, episode = collect(env, int(cfg.transitions), float(cfg.max_heading_deg),
                                       np.random.default_rng(int(cfg.seed)))
    env.close()
    with torch.no_grad():
        z_next = agent.world_model.dynamics.module(torch.cat([agent.world_model.encoder.module(obs), act], -1))
        own = agent.termination.module(z_next)
    test = torch.from_numpy(np.isin(episode, np.unique(episode)[::3]))
    head = make_mlp(z_next.shape[-1], 1, [agent.cfg.mlp_dim] * (agent.cfg.mlp_depth - 1))
    opt = torch.optim.Adam(head.parameters(), lr=agent.cfg.lr)
    x, y = z_next[~test], ended[~test]
    pos_weight = torch.tensor(float(cfg.pos_weight))
    for _ in range(int(cfg.updates)):
        idx = torch.randint(0, len(x), (min(agent.cfg.batch_size, len(x)),))
        loss = F.binary_cross_entropy_with_logits(head(x[idx]), y[idx], pos_weight=pos_weight)
        opt.zero_grad()
        loss.backward()
        opt.step()
    budget = float(cfg.fp_budget)
    with torch.no_grad():
        out = {name: termination_scores(torch.sigmoid(logits[test]), ended[test], budget)
               for name, logits in (("agent_head", own), ("fresh_head", head(z_next)))}
    print(f"{len(obs)} transitions, {len(np.unique(episode))} episodes, {int(ended.sum())} collisions; "
          f"held out: {int(test.sum())} transitions, {int(ended[test].sum())} collisions")
    for name, s in out.items():
        print(f"  {name:<11} p > 0.5: recall {s['recall']:.2f}, false positives {s['false_pos_rate']:.3f} | "
              f"AUC {s['auc']:.3f} | at <= {budget:.0%} false positives: recall {s['recall_at_fp_budget']:.2f} "
              f"(p > {s['threshold_at_fp_budget']:.3g}) | median p: collisions {s['p_pos_median']:.3f}, "
              f"others {s['p_neg_median']:.4f}")
    if cfg.out:
        record = {"checkpoint": str(cfg.checkpoint or AGENT_CHECKPOINT), "transitions": len(obs),
                  "episodes": int(len(np.unique(episode))), "collisions": int(ended.sum()),
                  "held_out": {"transitions": int(test.sum()), "collisions": int(ended[test].sum())}, **out,
                  "provenance": provenance(OmegaConf.to_container(cfg, resolve=True), seeds=int(cfg.seed))}
        print(f"wrote {write_json_atomic(record, Path(cfg.out))}")
    return out


@hydra.main(config_path="config", config_name="probe_termination", version_base="1.3")
def main(cfg: DictConfig) -> None:
    probe(cfg)


if __name__ == "__main__":
    main()
