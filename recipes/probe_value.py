"""Is the realised return in what the agent sees? Its ``Q`` beside ridge readouts fitted afresh (item 5).

    python recipes/probe_value.py checkpoint=outputs/train_agent/<run>/best.pt out=<file>.json

Drives ``episodes`` of the checkpoint's own training world (its config's evaluation world and heatmaps, with
``overrides``' scenario fields on top, e.g. perturbed starts so that the episodes hold failures) with its
deterministic planner and scores, on the held-out third of the episodes' steps whose discounted return is known,
the Pearson correlation with that return of the agent's ``Q(h(o), a)`` and of ridge readouts of ``[h(o), a]``, of
the ground-truth pose and of both (:mod:`lecrop_torchrl.training.value_probe`).
"""

from __future__ import annotations

import copy
from pathlib import Path

import hydra
import torch
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from lecrop_torchrl.io import write_json_atomic
from lecrop_torchrl.paths import AGENT_CHECKPOINT
from lecrop_torchrl.planning import BatchedTdMpc2Planner
from lecrop_torchrl.provenance import provenance
from lecrop_torchrl.training import episode_stats
from lecrop_torchrl.training.envs import env_factory, eval_env_factory, make_eval_env
from lecrop_torchrl.training.value_probe import probe_value, probe_world, state_blind_q
from lecrop_torchrl.world_model.checkpoint import agent_from_checkpoint, read_checkpoint


def probe(cfg: DictConfig) -> dict:
    torch.set_num_threads(int(cfg.threads))
    path = str(cfg.checkpoint or AGENT_CHECKPOINT)
    overrides = cfg.get("overrides")
    if OmegaConf.is_config(overrides):
        overrides = OmegaConf.to_container(overrides, resolve=True)
    try:
        train_cfg = probe_world(copy.deepcopy(read_checkpoint(path).get("extra", {}).get("config")),
                                perception=cfg.perception, overrides=overrides)
    except ValueError as err:
        raise SystemExit(f"probe_value: {path}: {err}") from None
    batch, episodes = int(cfg.batch), int(cfg.episodes)
    if batch < 1 or episodes < batch:
        raise SystemExit(f"probe_value: episodes={episodes}, batch={batch}: need episodes >= batch >= 1")
    agent = agent_from_checkpoint(path)
    planner = BatchedTdMpc2Planner(agent, expose_plan=False)
    env = make_eval_env(eval_env_factory(train_cfg, env_factory(train_cfg)), batch, int(cfg.seed),
                        planner.make_tensordict_primer)
    rounds, parts, lengths, ended, returns = -(-episodes // batch), [], [], [], []
    try:
        for r in tqdm(range(rounds), desc="probe_value episodes", unit="round", dynamic_ncols=True):
            torch.manual_seed(int(cfg.seed) + r)
            env.set_seed(int(cfg.seed) + r * batch)
            stats = episode_stats(env, planner, max_steps=int(cfg.max_steps), agent=agent,
                                  discount=float(agent.cfg.discount), keep_steps=True,
                                  info_keys=("offset", "heading_error"))
            steps = stats["steps"]
            steps["episode"] = steps["episode"] + r * batch
            parts.append(steps)
            lengths += [int(n) for n in stats["lengths"]]
            ended += [bool(t) for t in stats["terminated"]]
            returns += stats["returns"]
    finally:
        env.close()
    steps = {k: torch.cat([p[k] for p in parts]) for k in parts[0]}
    collided = sum(ended)
    print(f"{len(lengths)} episodes ({collided} ended by a collision, mean length {sum(lengths) / len(lengths):.0f})")
    try:
        scores = probe_value(steps, list(cfg.features))
    except ValueError as err:
        raise SystemExit(f"probe_value: {err}") from None
    print(f"  steps with a known return: {scores['steps']['known']} of {scores['steps']['all']}, "
          f"{scores['steps']['held_out_known']} held out")
    print(f"  Q: held-out corr {scores['q']['corr']:.3f} (all known steps {scores['q']['corr_all_known']:.3f}); "
          f"Q mean {scores['q']['mean']:.2f}, 5-95 % spread {scores['q']['spread_5_95']:.2f} | return mean "
          f"{scores['return']['mean']:.2f}, spread {scores['return']['spread_5_95']:.2f}")
    for name in cfg.features:
        print(f"  ridge readout of {name:<14} held-out corr {scores[name]['corr']:.3f} (alpha {scores[name]['alpha']:g})")
    a = agent.cfg
    blind = state_blind_q(lengths, ended, sum(returns) / sum(lengths), horizon=a.horizon, rho=a.rho, discount=a.discount)
    scores["state_blind_q"] = blind
    print(f"  a Q blind to the state, trained on episodes like these, settles at {blind['slices']:.2f} under TD-MPC2's "
          f"slices ({blind['uniform']:.2f} with every transition weighed once, {blind['no_termination']:.2f} with no "
          "termination)")
    if cfg.out:
        record = {"checkpoint": path, "episodes_driven": len(lengths), "collided": int(collided),
                  "lengths": lengths, "ended_by_termination": ended, "returns": returns, **scores,
                  "provenance": provenance(OmegaConf.to_container(cfg, resolve=True), seeds=int(cfg.seed))}
        print(f"wrote {write_json_atomic(record, Path(cfg.out))}")
    return scores


@hydra.main(config_path="config", config_name="probe_value", version_base="1.3")
def main(cfg: DictConfig) -> None:
    probe(cfg)


if __name__ == "__main__":
    main()
