"""Batched MPPI planner on toy world models whose best action is known in closed form."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torch import nn
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import TdMpc2Planner

from lecrop_torchrl.planning import PLAN_KEYS, BatchedTdMpc2Planner
from lecrop_torchrl.world_model import AgentConfig, TdMpc2Agent, two_hot

torch.set_num_threads(1)

L, A, BINS = 8, 1, 101
TARGET = 1.5  # terminal value -(p_H - TARGET)^2


class ToyEncoder(nn.Module):
    """z = observation (p = z[0] position, z[1] per-env preferred action)."""

    def forward(self, obs):
        return obs


class ToyDynamics(nn.Module):
    """p' = p + a; everything else unchanged."""

    def forward(self, *xs):
        za = torch.cat(xs, dim=-1)
        z, a = za[..., :L], za[..., L:]
        return torch.cat([z[..., :1] + a[..., :1], z[..., 1:]], dim=-1)


class ToyReward(nn.Module):
    """reward = -c·a² - w·(a - z[1])²  returned as two-hot logits (decodes exactly)."""

    def __init__(self, c: float, w: float):
        super().__init__()
        self.c, self.w = c, w

    def forward(self, *xs):
        za = torch.cat(xs, dim=-1)
        z, a = za[..., :L], za[..., L:]
        r = -self.c * a[..., :1] ** 2 - self.w * (a[..., :1] - z[..., 1:2]) ** 2
        return torch.log(two_hot(r, -10.0, 10.0, BINS) + 1e-12)


class ToyPrior(nn.Module):
    """π outputs a fixed mean ``m`` with a tiny std (so sampled ≈ mean)."""

    def __init__(self, m: float):
        super().__init__()
        self.m = m

    def forward(self, z):
        mean = torch.full((*z.shape[:-1], A), self.m)
        log_std = torch.full_like(mean, -10.0)
        action = torch.tanh(mean + torch.randn_like(mean) * log_std.exp())
        zero = torch.zeros((*z.shape[:-1], 1))
        return action, torch.tanh(mean), log_std, zero, zero


def toy_agent(*, c: float, w: float, terminal: float, prior: float = 0.0, **cfg) -> TdMpc2Agent:
    base = dict(latent_dim=L, simnorm_dim=8, mlp_dim=16, enc_dim=16, num_q=2, num_bins=BINS,
                num_samples=256, num_elites=32, num_pi_trajs=8, iterations=4, temperature=5.0, prior_coef=0.0)
    base.update(cfg)
    agent = TdMpc2Agent(AgentConfig(**base), L, A)
    agent.world_model.encoder.module = ToyEncoder()
    agent.world_model.dynamics.module = ToyDynamics()
    agent.world_model.reward_head.module = ToyReward(c, w)
    agent.policy_prior.module = ToyPrior(prior)

    def toy_q(z, a, **_):  # terminal value: -terminal·(p + a - TARGET)²
        return -terminal * (z[..., :1] + a[..., :1] - TARGET) ** 2

    agent.q_ensemble.reduce_values = toy_q
    return agent


def obs(preferred: list[float]) -> TensorDict:
    o = torch.zeros(len(preferred), L)
    o[:, 1] = torch.tensor(preferred)
    return TensorDict({"observation": o, "is_init": torch.ones(len(preferred), 1, dtype=torch.bool)}, [len(preferred)])


def plan(planner, td):
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        return planner(td)


@pytest.mark.parametrize("choice", ["gumbel", "mean"])
def test_batched_planner_finds_each_envs_known_best_action(choice):
    torch.manual_seed(0)
    agent = toy_agent(c=0.0, w=1.0, terminal=0.0)  # best action = z[1], per env
    pref = [-0.6, -0.1, 0.3, 0.8]
    for mode in ("full", "h1"):
        out = plan(BatchedTdMpc2Planner(agent, mode=mode, choice=choice), obs(pref))
        assert out["action"].shape == (4, 1)
        assert torch.allclose(out["action"].squeeze(-1), torch.tensor(pref), atol=0.08), (mode, out["action"])


def test_full_and_h1_modes_optimise_their_own_horizons():
    """Action cost a² per step and terminal value -(Σa - 1.5)²: H=3 spreads the move, H=1 does it at once."""
    torch.manual_seed(0)
    agent = toy_agent(c=1.0, w=0.0, terminal=1.0)
    g = agent.cfg.discount

    def best_first_action(H):  # minimise Σ γ^t a_t² + γ^H (Σ a_t - T)² (quadratic: solve exactly)
        M = torch.diag(torch.tensor([g**t for t in range(H)], dtype=torch.float64)) + g**H * torch.ones(H, H, dtype=torch.float64)
        return float(torch.linalg.solve(M, g**H * TARGET * torch.ones(H, dtype=torch.float64))[0])

    full = plan(BatchedTdMpc2Planner(agent, mode="full"), obs([0.0] * 8))
    h1 = plan(BatchedTdMpc2Planner(agent, mode="h1"), obs([0.0] * 8))
    a_full, a_h1 = best_first_action(3), best_first_action(1)  # ≈ 0.38 and ≈ 0.75
    assert abs(float(full["action"].mean()) - a_full) < 0.08
    assert abs(float(h1["action"].mean()) - a_h1) < 0.08
    assert full[PLAN_KEYS["chosen_actions"]].shape == (8, 3, 1)
    assert h1[PLAN_KEYS["chosen_actions"]].shape == (8, 1, 1)


def test_prior_mode_uses_the_policy_prior_only():
    torch.manual_seed(0)
    agent = toy_agent(c=0.0, w=1.0, terminal=0.0, prior=-0.4)  # planning would choose z[1]=0.7
    out = plan(BatchedTdMpc2Planner(agent, mode="prior"), obs([0.7, 0.7]))
    assert torch.allclose(out["action"], torch.full((2, 1), float(torch.tanh(torch.tensor(-0.4)))), atol=1e-6)
    assert out[PLAN_KEYS["elite_actions"]].shape == (2, 1, 3, 1)


def test_plan_outputs_are_consistent():
    torch.manual_seed(1)
    agent = toy_agent(c=0.0, w=1.0, terminal=0.0)
    planner = BatchedTdMpc2Planner(agent)
    out = plan(planner, obs([0.2, -0.5, 0.9]))
    K, H = agent.cfg.num_elites, agent.cfg.horizon
    elites, returns = out[PLAN_KEYS["elite_actions"]], out[PLAN_KEYS["elite_returns"]]
    weights, chosen = out[PLAN_KEYS["elite_weights"]], out[PLAN_KEYS["chosen_actions"]]
    assert elites.shape == (3, K, H, 1) and returns.shape == (3, K) and chosen.shape == (3, H, 1)
    assert torch.all(returns[:, :-1] >= returns[:, 1:])  # sorted best first
    assert torch.allclose(weights.sum(-1), torch.ones(3), atol=1e-5)
    # the chosen sequence is one of the elites, and its first action is the executed action (no noise in eval)
    match = (elites - chosen[:, None]).abs().amax((-1, -2)) < 1e-6
    assert match.any(-1).all()
    assert torch.allclose(out["action"], chosen[:, 0])
    assert out["next", "_tdmpc2_prev_mean"].shape == (3, H, 1)


def test_mean_choice_executes_the_weighted_mean_of_the_elites():
    """The paper's rule: the executed sequence is the MPPI-weighted average of the elites (and the warm start)."""
    torch.manual_seed(1)
    agent = toy_agent(c=0.0, w=1.0, terminal=0.0, temperature=0.5)
    out = plan(BatchedTdMpc2Planner(agent, choice="mean"), obs([0.2, -0.5, 0.9]))
    elites, weights = out[PLAN_KEYS["elite_actions"]], out[PLAN_KEYS["elite_weights"]]
    chosen = out[PLAN_KEYS["chosen_actions"]]
    assert torch.allclose(chosen, (weights[..., None, None] * elites).sum(1), atol=1e-5)
    assert torch.allclose(out["action"], chosen[:, 0])
    assert torch.allclose(out["next", "_tdmpc2_prev_mean"], chosen)
    with pytest.raises(ValueError, match="choice"):
        BatchedTdMpc2Planner(agent, choice="best")


def test_warm_start_per_env_and_reset_on_is_init():
    torch.manual_seed(0)
    # reward flat: the fitted mean stays where sampling starts (std pinned tiny)
    agent = toy_agent(c=0.0, w=0.0, terminal=0.0, num_pi_trajs=0, iterations=1, min_std=1e-3, max_std=1e-3)
    planner = BatchedTdMpc2Planner(agent)
    td = obs([0.0, 0.0])
    prev = torch.tensor([[0.5, 0.6, 0.7], [-0.5, -0.6, -0.7]])[..., None]
    td["_tdmpc2_prev_mean"] = prev
    td["is_init"] = torch.tensor([[False], [True]])
    out = plan(planner, td)
    mean = out["next", "_tdmpc2_prev_mean"].squeeze(-1)
    assert torch.allclose(mean[0], torch.tensor([0.6, 0.7, 0.0]), atol=0.01)  # shifted warm start
    assert torch.allclose(mean[1], torch.zeros(3), atol=0.01)  # reset: previous plan ignored


def test_exploration_noise_only_when_exploring():
    torch.manual_seed(0)
    agent = toy_agent(c=0.0, w=1.0, terminal=0.0)
    planner = BatchedTdMpc2Planner(agent)
    td = obs([0.3] * 64)
    det = plan(planner, td.clone())["action"]
    with set_exploration_type(ExplorationType.RANDOM):
        rnd = planner(td.clone())["action"]
    assert det.std() < 0.05 and rnd.std() > det.std()


def test_agrees_with_stock_torchrl_planner_on_the_toy():
    torch.manual_seed(0)
    agent = toy_agent(c=0.0, w=1.0, terminal=0.0)
    cfg = agent.cfg
    stock = TdMpc2Planner(agent.world_model, agent.policy_prior, agent.q_ensemble, horizon=cfg.horizon,
                          num_samples=cfg.num_samples, num_elites=cfg.num_elites, num_pi_trajs=cfg.num_pi_trajs,
                          iterations=cfg.iterations, temperature=cfg.temperature, action_dim=1)
    td = obs([-0.3, 0.45])
    ours = plan(BatchedTdMpc2Planner(agent), td.clone())["action"]
    theirs = plan(stock, td.clone())["action"]
    assert torch.allclose(ours, theirs, atol=0.1)
    assert torch.allclose(theirs.squeeze(-1), torch.tensor([-0.3, 0.45]), atol=0.1)


class ToyTermination(nn.Module):
    """Logit > 0 (episode ended) once the position p = z[0] passes 0.5."""

    def forward(self, z):
        return (z[..., :1] - 0.5) * 100.0


def test_episodic_planner_does_not_drive_through_a_predicted_termination():
    """Reward prefers a = 0.8 (per step), but p > 0.5 ends the episode and forfeits the terminal value."""
    torch.manual_seed(0)
    seen = {}
    for episodic in (False, True):
        agent = toy_agent(c=0.0, w=0.1, terminal=0.0, episodic=episodic)
        if episodic:
            agent.termination.module = ToyTermination()
        agent.q_ensemble.reduce_values = lambda z, a, **_: torch.full_like(z[..., :1], 5.0)  # alive is worth 5
        seen[episodic] = float(plan(BatchedTdMpc2Planner(agent, mode="h1"), obs([0.8] * 4))["action"].mean())
    assert seen[False] > 0.7  # blind to termination: takes the rewarding step into it
    assert seen[True] < 0.5  # stays where it survives


def test_bad_mode_is_rejected():
    with pytest.raises(ValueError, match="mode"):
        BatchedTdMpc2Planner(toy_agent(c=0, w=1, terminal=0), mode="greedy")
