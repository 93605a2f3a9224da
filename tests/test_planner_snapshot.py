"""The planner's weight snapshot (the bf16 fast path, and in fp32 the check of its layout) against the modules' own calls."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from lecrop_torchrl.planning import PLAN_KEYS, BatchedTdMpc2Planner
from lecrop_torchrl.planning.snapshot import ModuleNetworks, SnapshotNetworks, UnsupportedNetworksError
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


#: (dtype, tolerance scale): fp32 is the same function up to summation order, bf16 keeps 8 mantissa bits
PRECISIONS = [(torch.float32, 1e-4), (torch.bfloat16, 1.0)]


@pytest.mark.parametrize(("dtype", "tol"), PRECISIONS)
def test_each_network_call_matches_the_modules(dtype, tol):
    ag = agent()
    f32, b16 = ModuleNetworks(ag), SnapshotNetworks(ag, dtype)
    obs, a = torch.rand(3, 20), torch.rand(3, 50, 2) * 2 - 1
    with torch.no_grad():
        z32, zb = f32.encode(obs), b16.encode(obs)
        assert (zb - z32).abs().max() < 0.02 * tol  # SimNorm probabilities
        # one latent per env broadcast over its 50 samples, as in the first imagined step
        (n32, r32), (nb, rb) = f32.step(z32[:, None], a), b16.step(z32[:, None], a)
        assert nb.shape == n32.shape == (3, 50, 64) and rb.shape == r32.shape == (3, 50)
        assert (nb - n32).abs().max() < 0.02 * tol
        assert (rb - r32).abs().max() < tol * (0.05 * r32.abs().max() + 1e-3)
        assert torch.allclose(b16.policy(n32, sample=False), f32.policy(n32, sample=False), atol=0.03 * tol)
        torch.manual_seed(1)
        q32 = f32.q_avg_two(n32, a)
        torch.manual_seed(1)  # the same two members
        qb = b16.q_avg_two(n32, a)
        assert qb.shape == q32.shape == (3, 50)
        assert (qb - q32).abs().max() < tol * (0.05 * q32.abs().max() + 1e-3)
        assert (b16.ended(n32) == f32.ended(n32)).float().mean() > (0.999 if dtype == torch.float32 else 0.95)


@pytest.mark.parametrize("dtype", [torch.float32, torch.bfloat16])
def test_snapshot_follows_parameter_updates_and_only_then(dtype):
    ag = agent()
    b16 = SnapshotNetworks(ag, dtype)
    fused = b16.w_z
    before = b16.dyn.linears[0][0]
    b16.refresh()
    assert b16.dyn.linears[0][0] is before and b16.w_z is fused  # nothing changed: no new snapshot
    opt = torch.optim.SGD(ag.parameters(), lr=1.0)
    for p in ag.parameters():
        p.grad = torch.ones_like(p)
    opt.step()
    b16.refresh()
    assert b16.dyn.linears[0][0] is not before and b16.w_z is not fused  # re-taken, the fused copy too
    w = ag.world_model.dynamics.module[0].weight
    assert torch.allclose(b16.dyn.linears[0][0].float(), w, atol=0.02 * w.abs().max().item())
    assert torch.allclose(b16.w_z[: w.shape[0]].float(), w[:, : b16.latent_dim], atol=0.02 * w.abs().max().item())


def test_snapshot_follows_the_learners_updates():
    """The learner's fused Adam writes the weights in place: the default (snapshot) planner must see it."""
    from lecrop_torchrl.world_model import TdMpc2Learner

    ag = agent()
    planner = BatchedTdMpc2Planner(ag, fused=True)
    learner = TdMpc2Learner(ag)
    B, H = 8, ag.cfg.horizon
    batch = TensorDict({"observation": torch.rand(B, H, 20), "action": torch.rand(B, H, 2) * 2 - 1,
                        "next": {"observation": torch.rand(B, H, 20), "reward": torch.rand(B, H, 1),
                                 "terminated": torch.zeros(B, H, 1, dtype=torch.bool)}}, [B, H])
    learner.update(batch)
    planner.nets.refresh()
    w = ag.world_model.dynamics.module[0].weight
    assert torch.equal(planner.nets.dyn.linears[0][0], w.detach())
    assert torch.equal(planner.nets.w_z[: w.shape[0]], w.detach()[:, : ag.cfg.latent_dim])


def _plans(ag, mode: str) -> dict[str, TensorDict]:
    """One deterministic plan of 6 envs through the modules, the fp32 snapshot and the bf16 snapshot, same seed."""
    td = TensorDict({"observation": torch.rand(6, 20), "is_init": torch.ones(6, 1, dtype=torch.bool)}, [6])
    out = {}
    for name, kw in {"modules": dict(fused=False), "fp32": {}, "bf16": dict(bf16=True)}.items():
        torch.manual_seed(0)
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            out[name] = BatchedTdMpc2Planner(ag, mode=mode, **kw)(td.clone())
    return out


@pytest.mark.parametrize("mode", ["full", "h1", "prior"])
def test_fp32_snapshot_plans_exactly_like_the_modules(mode):
    out = _plans(agent(), mode)
    keys = ["action", ("next", "_tdmpc2_prev_mean"), *PLAN_KEYS.values()]
    if mode == "prior":
        # π's module draws a sample even where its mean is taken: the horizon's random Q pair differs
        keys = [k for k in keys if k not in (PLAN_KEYS["elite_returns"], PLAN_KEYS["elite_weights"])]
    for key in keys:
        assert torch.allclose(out["fp32"][key], out["modules"][key], atol=1e-4), key


@pytest.mark.parametrize("mode", ["full", "h1", "prior"])
def test_bf16_planner_plans_like_fp32(mode):
    plans = _plans(agent(), mode)
    out = {False: plans["modules"], True: plans["bf16"]}
    for key in ["action", ("next", "_tdmpc2_prev_mean"), *PLAN_KEYS.values()]:
        assert out[True][key].shape == out[False][key].shape, key
    assert out[True]["action"].abs().max() <= 1
    # same noise, bf16 rounding: the elite returns agree closely, the actions to within the MPPI spread
    ret32, ret16 = out[False][PLAN_KEYS["elite_returns"]], out[True][PLAN_KEYS["elite_returns"]]
    assert (ret16.max(-1).values - ret32.max(-1).values).abs().max() < 0.1 * ret32.abs().max() + 1e-3
    if mode == "prior":  # no sampling: the prior's mean action, up to rounding
        assert torch.allclose(out[True]["action"], out[False]["action"], atol=0.05)
        return
    # with sampling: bf16 must move the actions less than re-seeding fp32 does (32 envs, same seed vs another)
    td = TensorDict({"observation": torch.rand(32, 20), "is_init": torch.ones(32, 1, dtype=torch.bool)}, [32])
    ag, acts = agent(), {}
    for name, kw, seed in (("fp32", {}, 0), ("fp32_reseeded", {}, 1), ("bf16", dict(bf16=True), 0)):
        planner = BatchedTdMpc2Planner(ag, mode=mode, **kw)
        torch.manual_seed(seed)
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            acts[name] = planner(td.clone())["action"]
    moved_by_bf16 = (acts["bf16"] - acts["fp32"]).abs().mean()
    moved_by_seed = (acts["fp32_reseeded"] - acts["fp32"]).abs().mean()
    assert moved_by_seed > 0.05  # the planner's sampling does move actions: the comparison means something
    assert moved_by_bf16 < 0.75 * moved_by_seed, (float(moved_by_bf16), float(moved_by_seed))


def test_unsupported_networks_are_rejected_clearly():
    ag = agent()
    ag.world_model.dynamics.module = torch.nn.Sequential(torch.nn.Linear(66, 64), torch.nn.ReLU(), torch.nn.Linear(64, 64))
    with pytest.raises(UnsupportedNetworksError, match="unexpected layer layout"):
        SnapshotNetworks(ag)
    assert isinstance(BatchedTdMpc2Planner(ag).nets, ModuleNetworks)  # the default falls back to the modules
    with pytest.raises(UnsupportedNetworksError):
        BatchedTdMpc2Planner(ag, fused=True)
    with pytest.raises(ValueError, match="dtype"):
        SnapshotNetworks(agent(), torch.float16)


def test_the_planner_plans_on_the_fp32_snapshot_unless_asked():
    ag = agent()
    assert isinstance(BatchedTdMpc2Planner(ag, fused=False).nets, ModuleNetworks)
    assert BatchedTdMpc2Planner(ag).nets.dtype == torch.float32
    assert BatchedTdMpc2Planner(ag, bf16=True).nets.dtype == torch.bfloat16
