"""What a crop_row agent has learned: its value against the return that followed, and a latent probe.

    python recipes/diagnose_agent.py checkpoint=outputs/train_agent/<run>/checkpoint.pt [perception=analytic]

1. Rolls the deterministic planner out in ``scenario`` for ``episodes`` episodes and prints, every few
   steps, the predicted ``Q(z, a)`` of the executed action beside the discounted return that actually
   followed, the termination head's ``p(ended)`` of the predicted next latent (episodic agents), the
   lateral offset, the heading error and the steering command. A value that does not fall as the robot
   drifts towards the lane edge is a value that has not learned the danger.
2. The steering law of those episodes: a least-squares fit of the steering command on the heading error
   and the lateral offset the agent saw (``ω ≈ k_h·heading + k_o·offset + b``, R²), and how many steps it
   drove. An agent that keeps the lane has negative gains on both; one with ``k_o ≈ 0`` only damps the
   heading and drifts across the lane. Both gains set the shipped agent apart from retrains that scored as
   well in the training-world evaluation but collided 4.5-23 times per field run against its 0.5 on the
   same first runs (``docs/results/lecropfollow_training/``).
3. Drives ``probe_episodes`` episodes with smoothed random steering and fits a ridge probe from the latent
   ``h(o)`` to the heading error (R² on a held-out third), beside the same probe on a random projection of
   the raw observation: whether the latent carries what steering needs.
"""

from __future__ import annotations

import hydra
import numpy as np
import torch
from omegaconf import DictConfig

from lecrop_torchrl.envs import make_env
from lecrop_torchrl.evaluation.diagnostics import probe, steering_law, value_rollout
from lecrop_torchrl.paths import AGENT_CHECKPOINT
from lecrop_torchrl.planning.lecropfollow import LeCropFollowPolicy


@hydra.main(config_path="config", config_name="diagnose_agent", version_base="1.3")
def main(cfg: DictConfig) -> None:
    torch.set_num_threads(int(cfg.threads))
    torch.manual_seed(int(cfg.seed))
    policy = LeCropFollowPolicy(cfg.checkpoint or AGENT_CHECKPOINT, choice=cfg.choice)
    discount = float(policy.agent.cfg.discount)
    driven = []
    for k in range(int(cfg.episodes)):
        env = make_env(cfg.scenario, perception=cfg.perception, seed=int(cfg.seed) + k, max_steps=int(cfg.max_steps))
        rows = value_rollout(policy, env, int(cfg.max_steps), discount)
        driven += rows
        env.close()
        end = "collision" if rows[-1]["terminated"] else "no collision"
        print(f"episode {k}: {len(rows)} steps, {end}")
        print("   step       Q  return  p(ended)  offset  heading  omega_cmd")
        every = max(1, len(rows) // 10)
        for i in sorted(set(range(0, len(rows), every)) | {len(rows) - 1}):
            r = rows[i]
            print(f"  {i:5d} {r['q']:7.2f} {r['return']:7.2f} {r['p_end']:9.3f} {r['offset']:+7.3f} "
                  f"{r['heading']:+8.3f} {r['omega_cmd']:+10.2f}")
        q, ret = np.array([r["q"] for r in rows]), np.array([r["return"] for r in rows])
        corr = float(np.corrcoef(q, ret)[0, 1]) if q.std() > 1e-9 and ret.std() > 1e-9 else float("nan")
        print(f"  Q spread {q.std():.3f} (return spread {ret.std():.2f}); corr(Q, return) = {corr:.2f}")
    k_h, k_o, b, r2 = steering_law(driven)
    ends = sum(r["terminated"] for r in driven)
    print(f"steering law over {len(driven)} steps ({ends} collisions in {cfg.episodes} episodes): "
          f"omega = {k_h:+.2f}*heading {k_o:+.2f}*offset {b:+.2f}  (R² {r2:.2f}; rad, m)")
    if int(cfg.probe_episodes):
        r2_latent, r2_random, n = probe(policy, cfg)
        print(f"heading-error probe on {n} states: R² {r2_latent:.2f} from h(o), {r2_random:.2f} from a random "
              f"{policy.agent.cfg.latent_dim}-d projection of the observation")


if __name__ == "__main__":
    main()
