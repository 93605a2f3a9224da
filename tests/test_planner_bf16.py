"""The planner's bf16 fast path (a bf16 weight snapshot) against the fp32 reference calls."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from lecrop_torchrl.planning import PLAN_KEYS, BatchedTdMpc2Planner
from lecrop_torchrl.planning.networks import Bf16Networks, Fp32Networks
from lecrop_torchrl.world_model import AgentConfig, TdMpc2Agent

torch.set_num_threads(1)

CFG = dict(latent_dim=64, simnorm_dim=8, mlp_dim=64, enc_dim=32, num_q=5, num_bins=101, num_samples=64,
           num_elites=8, num_pi_trajs=4, iterations=2, episodic=True)


def agent(seed: int = 0) -> TdMpc2Agent:
    """A small episodic agent with non-trivial reward, Q and termination heads (TD-MPC2 zero-initialises some)."""
    torch.manual_seed(seed)
    ag = TdMpc2Agent(AgentConfig(**CFG), 20, 2)
    with torch.no_grad():
        for p in list(ag.parameters()) + list(ag.q_ensemble.q_params.values(True, True)):
            p.add_(torch.randn(p.shape) * 0.3)
    return ag.eval()


def test_each_network_call_matches_fp32_within_bf16_precision():
    ag = agent()
    f32, b16 = Fp32Networks(ag), Bf16Networks(ag)
    obs, a = torch.rand(3, 20), torch.rand(3, 50, 2) * 2 - 1
    with torch.no_grad():
        z32, zb = f32.encode(obs), b16.encode(obs)
        assert (zb - z32).abs().max() < 0.02  # SimNorm probabilities
        # one latent per env broadcast over its 50 samples, as in the first imagined step
        (n32, r32), (nb, rb) = f32.step(z32[:, None], a), b16.step(z32[:, None], a)
        assert nb.shape == n32.shape == (3, 50, 64) and rb.shape == r32.shape == (3, 50)
        assert (nb - n32).abs().max() < 0.02
        assert (rb - r32).abs().max() < 0.05 * r32.abs().max() + 1e-3
        assert torch.allclose(b16.policy(n32, sample=False), f32.policy(n32, sample=False), atol=0.03)
        torch.manual_seed(1)
        q32 = f32.q_avg_two(n32, a)
        torch.manual_seed(1)  # the same two members
        qb = b16.q_avg_two(n32, a)
        assert qb.shape == q32.shape == (3, 50)
        assert (qb - q32).abs().max() < 0.05 * q32.abs().max() + 1e-3
        assert (b16.ended(n32) == f32.ended(n32)).float().mean() > 0.95


def test_snapshot_follows_parameter_updates_and_only_then():
    ag = agent()
    b16 = Bf16Networks(ag)
    before = b16.dyn.linears[0][0]
    b16.refresh()
    assert b16.dyn.linears[0][0] is before  # nothing changed: no new snapshot
    opt = torch.optim.SGD(ag.parameters(), lr=1.0)
    for p in ag.parameters():
        p.grad = torch.ones_like(p)
    opt.step()
    b16.refresh()
    assert b16.dyn.linears[0][0] is not before
    w = ag.world_model.dynamics.module[0].weight
    assert torch.allclose(b16.dyn.linears[0][0].float(), w, atol=0.02 * w.abs().max().item())


@pytest.mark.parametrize("mode", ["full", "h1", "prior"])
def test_bf16_planner_plans_like_fp32(mode):
    ag = agent()
    td = TensorDict({"observation": torch.rand(6, 20), "is_init": torch.ones(6, 1, dtype=torch.bool)}, [6])
    out = {}
    for bf16 in (False, True):
        torch.manual_seed(0)
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            out[bf16] = BatchedTdMpc2Planner(ag, mode=mode, bf16=bf16)(td.clone())
    for key in ["action", ("next", "_tdmpc2_prev_mean"), *PLAN_KEYS.values()]:
        assert out[True][key].shape == out[False][key].shape, key
    assert out[True]["action"].abs().max() <= 1
    # same noise, bf16 rounding: the elite returns agree closely, the actions to within the MPPI spread
    ret32, ret16 = out[False][PLAN_KEYS["elite_returns"]], out[True][PLAN_KEYS["elite_returns"]]
    assert (ret16.max(-1).values - ret32.max(-1).values).abs().max() < 0.1 * ret32.abs().max() + 1e-3
    if mode == "prior":  # no sampling: the prior's mean action, up to rounding
        assert torch.allclose(out[True]["action"], out[False]["action"], atol=0.05)


def test_unsupported_networks_are_rejected_clearly():
    ag = agent()
    ag.world_model.dynamics.module = torch.nn.Sequential(torch.nn.Linear(66, 64), torch.nn.ReLU(), torch.nn.Linear(64, 64))
    with pytest.raises(TypeError, match="unexpected layer layout"):
        Bf16Networks(ag)
