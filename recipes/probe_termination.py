"""Can the termination head read a collision from what the agent sees? Its scores beside freshly fitted heads'.

    python recipes/probe_termination.py checkpoint=outputs/train_agent/<run>/checkpoint.pt
    python recipes/probe_termination.py checkpoint=<run>/checkpoint.pt source=buffer \
        'inputs=[latent_next,latent_action,observation]' 'samplings=[uniform,balanced]'

``source=env``: failure-rich episodes collected in the cylinder world (``perception=backbone``: the backbone's
heatmaps, as a phase-2 agent sees them; a perturbed random policy, most episodes end in a collision within ~70
steps). ``source=buffer``: the checkpoint's own replay buffer, i.e. the agent's own state distribution (its head
trained on those episodes: its scores there are in-sample). On the held-out third of the episodes it prints the
recall and false positives at p > 0.5, the ROC area and the recall within a false-positive budget (``fp_budget``,
the goal's 5 %) of the agent's own head and of fresh heads fitted on the other two thirds
(``lecrop_torchrl.training.termination_probe``).
"""

from __future__ import annotations

from pathlib import Path

import hydra
import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from lecrop_torchrl.envs import make_env
from lecrop_torchrl.io import write_json_atomic
from lecrop_torchrl.paths import AGENT_CHECKPOINT
from lecrop_torchrl.provenance import provenance
from lecrop_torchrl.training.termination_probe import buffer_transitions, collect, held_out, probe_heads
from lecrop_torchrl.world_model.checkpoint import agent_from_checkpoint, read_checkpoint


def probe(cfg: DictConfig) -> dict[str, dict[str, float]]:
    torch.set_num_threads(int(cfg.threads))
    torch.manual_seed(int(cfg.seed))
    path = cfg.checkpoint or AGENT_CHECKPOINT
    agent = agent_from_checkpoint(path).eval()
    if agent.termination is None:
        raise SystemExit("probe_termination: this agent has no termination head (agent.episodic=false)")
    if cfg.source == "env":
        env = make_env(cfg.scenario, perception=str(cfg.perception), seed=int(cfg.seed), max_steps=None)
        data = collect(env, int(cfg.transitions), float(cfg.max_heading_deg), np.random.default_rng(int(cfg.seed)))
        env.close()
    elif cfg.source == "buffer":
        try:
            data = buffer_transitions(read_checkpoint(path), where=f"checkpoint {path}")
        except ValueError as err:
            raise SystemExit(f"probe_termination: {err}") from None
    else:
        raise SystemExit(f"probe_termination: source={cfg.source!r}: expected 'env' or 'buffer'")
    out = probe_heads(agent, data, inputs=list(cfg.inputs), samplings=list(cfg.samplings), updates=int(cfg.updates),
                      pos_weight=float(cfg.pos_weight), fp_budget=float(cfg.fp_budget),
                      weight_decay=float(cfg.weight_decay), seed=int(cfg.seed))
    ended, episode = data["ended"], data["episode"]
    test = held_out(episode)  # the split probe_heads scored
    counts = {"transitions": len(ended), "episodes": int(len(np.unique(episode))), "collisions": int(ended.sum()),
              "held_out": {"transitions": int(test.sum()), "collisions": int(ended[test].sum())}}
    print(f"source={cfg.source}: {counts['transitions']} transitions, {counts['episodes']} episodes, "
          f"{counts['collisions']} collisions; held out: {counts['held_out']['transitions']} transitions, "
          f"{counts['held_out']['collisions']} collisions")
    budget = float(cfg.fp_budget)
    for name, s in out.items():
        print(f"  {name:<26} p > 0.5: recall {s['recall']:.2f}, false positives {s['false_pos_rate']:.3f} | "
              f"AUC {s['auc']:.3f} | at <= {budget:.0%} false positives: recall {s['recall_at_fp_budget']:.2f} "
              f"(p > {s['threshold_at_fp_budget']:.3g}) | median p: collisions {s['p_pos_median']:.3f}, "
              f"others {s['p_neg_median']:.4f}")
    if cfg.out:
        record = {"checkpoint": str(path), **counts, **out,
                  "provenance": provenance(OmegaConf.to_container(cfg, resolve=True), seeds=int(cfg.seed))}
        print(f"wrote {write_json_atomic(record, Path(cfg.out))}")
    return out


@hydra.main(config_path="config", config_name="probe_termination", version_base="1.3")
def main(cfg: DictConfig) -> None:
    probe(cfg)


if __name__ == "__main__":
    main()
