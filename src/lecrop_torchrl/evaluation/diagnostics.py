"""What a crop_row agent has learned (``recipes/diagnose_agent.py``): its value along an episode against the return
that followed, its steering law, and a latent probe of the heading error.
"""


from __future__ import annotations

import numpy as np
import torch
from omegaconf import DictConfig
from torchrl.envs.utils import step_mdp

from lecrop_torchrl.envs import make_env
from lecrop_torchrl.planning.lecropfollow import LeCropFollowPolicy


def value_rollout(policy: LeCropFollowPolicy, env, max_steps: int, discount: float) -> list[dict[str, float]]:
    """One deterministic episode: per-step predictions and the discounted return that followed."""
    agent = policy.agent
    td, rows = env.reset(), []
    policy.reset()
    for _ in range(max_steps):
        seen = float(td["info", "offset"]), float(td["info", "heading_error"])  # the state the command answers
        td = policy(td)
        z, a = td["planner", "latent"].reshape(1, -1), td["action"].reshape(1, -1).float()
        p_end = float("nan")
        if agent.termination is not None:
            with torch.no_grad():
                z_next = agent.world_model.dynamics.module(torch.cat([z, a], -1))
                p_end = float(torch.sigmoid(agent.termination.module(z_next)))
        td = env.step(td)
        nxt = td["next"]
        rows.append({"q": float(td["planner", "pred_value"]), "reward": float(nxt["reward"]), "p_end": p_end,
                     "offset": float(nxt["info", "offset"]), "heading": float(nxt["info", "heading_error"]),
                     "omega_cmd": float(td["action"].reshape(-1)[1]), "terminated": bool(nxt["terminated"]),
                     "seen_offset": seen[0], "seen_heading": seen[1]})
        if bool(nxt["done"]):
            break
        td = step_mdp(td)
    ret = 0.0
    for row in reversed(rows):
        ret = row["reward"] + discount * ret * (0.0 if row["terminated"] else 1.0)
        row["return"] = ret
    return rows


def steering_law(rows: list[dict[str, float]]) -> tuple[float, float, float, float]:
    """Least-squares ``ω_cmd ≈ k_h·heading + k_o·offset + b`` over ``rows``: ``(k_h, k_o, b, R²)``."""
    x = np.array([[r["seen_heading"], r["seen_offset"], 1.0] for r in rows])
    y = np.array([r["omega_cmd"] for r in rows])
    coef = np.linalg.lstsq(x, y, rcond=None)[0]
    r2 = 1 - np.var(y - x @ coef) / np.var(y) if np.var(y) > 1e-12 else float("nan")
    return float(coef[0]), float(coef[1]), float(coef[2]), float(r2)


def ridge_r2(x: np.ndarray, y: np.ndarray, lam: float = 1e-2) -> float:
    """Held-out R² of a ridge regression (train on two thirds, test on the rest)."""
    n = len(y)
    idx = np.random.default_rng(0).permutation(n)
    tr, te = idx[: 2 * n // 3], idx[2 * n // 3:]
    xa = np.c_[x, np.ones(n)]
    w = np.linalg.solve(xa[tr].T @ xa[tr] + lam * np.eye(xa.shape[1]), xa[tr].T @ y[tr])
    return float(1 - ((xa[te] @ w - y[te]) ** 2).mean() / y[te].var())


def probe(policy: LeCropFollowPolicy, cfg: DictConfig) -> tuple[float, float, int]:
    """R² of the heading error from the latent and from a random projection of the observation."""
    agent = policy.agent
    latents, observations, heading = [], [], []
    for k in range(int(cfg.probe_episodes)):
        env = make_env(cfg.scenario, perception=cfg.perception, seed=int(cfg.seed) + 100 + k, max_steps=200)
        td, a = env.reset(), torch.zeros(2)
        g = torch.Generator().manual_seed(k)
        for _ in range(200):
            a = (0.8 * a + 0.5 * torch.randn(2, generator=g)).clamp(-1, 1)
            a[0] = 0.5
            td["action"] = a.clone()
            with torch.no_grad():
                latents.append(agent.encoder(td["observation"].float()[None]).squeeze(0).numpy())
            observations.append(td["observation"].numpy())
            td = env.step(td)
            heading.append(float(td["next", "info", "heading_error"]))
            if bool(td["next", "done"]):
                break
            td = step_mdp(td)
        env.close()
    obs = np.asarray(observations)
    projection = np.random.default_rng(1).normal(size=(obs.shape[1], latents[0].shape[0])) / np.sqrt(obs.shape[1])
    y = np.asarray(heading)
    return ridge_r2(np.asarray(latents), y), ridge_r2(obs @ projection, y), len(y)
