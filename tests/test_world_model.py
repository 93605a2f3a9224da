"""World-model components: scalar encodings, SimNorm, loss descent, checkpoints."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from lecrop_torchrl.cpu import native_bf16
from lecrop_torchrl.world_model import (
    AgentConfig,
    CheckpointError,
    TdMpc2Agent,
    TdMpc2Learner,
    load_checkpoint,
    save_checkpoint,
    symexp,
    symlog,
    two_hot,
    two_hot_decode,
)
from lecrop_torchrl.world_model.layers import FastDropout, FastMish, make_mlp

torch.set_num_threads(1)

TINY = dict(latent_dim=32, mlp_dim=64, enc_dim=32, simnorm_dim=8, num_q=3, num_bins=51,
            batch_size=32, num_samples=32, num_elites=4, num_pi_trajs=4, iterations=2)


def tiny_agent(obs_dim: int = 6, action_dim: int = 2, **kw) -> TdMpc2Agent:
    return TdMpc2Agent(AgentConfig(**{**TINY, **kw}), obs_dim, action_dim)


def random_batch(agent: TdMpc2Agent, B: int = 32, seed: int = 0) -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    H, D, A = agent.cfg.horizon, agent.obs_dim, agent.action_dim
    obs = torch.randn(B, H + 1, D, generator=g)
    act = torch.rand(B, H, A, generator=g) * 2 - 1
    rew = (obs[:, 1:, :1] * act[..., :1]).tanh()  # a learnable function of (o, a)
    return TensorDict(
        {"observation": obs[:, :-1], "action": act,
         "next": {"observation": obs[:, 1:], "reward": rew, "terminated": torch.zeros(B, H, 1, dtype=torch.bool)}},
        [B, H],
    )


def test_symlog_symexp_round_trip():
    x = torch.tensor([-1e4, -37.5, -1.0, -1e-3, 0.0, 1e-3, 0.5, 12.0, 3e3])
    assert torch.allclose(symexp(symlog(x)), x, rtol=1e-5, atol=1e-6)
    assert torch.all(symlog(x).abs() <= x.abs())


def test_two_hot_round_trip_and_mass():
    x = torch.linspace(-500, 500, 97)[:, None]
    enc = two_hot(x, -10.0, 10.0, 101)
    assert enc.shape == (97, 101)
    assert torch.allclose(enc.sum(-1), torch.ones(97))
    assert int((enc > 0).sum(-1).max()) <= 2  # at most two neighbouring bins
    dec = two_hot_decode(torch.log(enc + 1e-12), -10.0, 10.0, 101)  # logits whose softmax is the two-hot
    assert torch.allclose(dec, x, rtol=1e-3, atol=1e-3)


def test_simnorm_groups_sum_to_one_in_encoder_and_dynamics():
    agent = tiny_agent()
    td = TensorDict({"observation": torch.randn(5, 6) * 10, "action": torch.rand(5, 2)}, [5])
    agent.world_model(td)
    for key in ("latent", ("next", "latent")):
        z = td[key].reshape(5, -1, agent.cfg.simnorm_dim)
        assert torch.all(z >= 0)
        assert torch.allclose(z.sum(-1), torch.ones(5, agent.cfg.latent_dim // agent.cfg.simnorm_dim), atol=1e-5)


def test_fast_mish_equals_mish():
    """Same values (no overflow far out), same gradient, same result with and without autograd, bf16 too."""
    x = torch.linspace(-100, 100, 4001)
    ref = torch.nn.functional.mish(x.double())
    with torch.no_grad():
        assert torch.allclose(FastMish()(x).double(), ref, atol=1e-5)
    xg = x.clone().requires_grad_(True)
    y = FastMish()(xg)
    assert torch.allclose(y.double(), ref, atol=1e-5)
    y.sum().backward()
    xr = x.double().requires_grad_(True)
    torch.nn.functional.mish(xr).sum().backward()
    assert torch.allclose(xg.grad.double(), xr.grad, atol=1e-5)
    xb = x.bfloat16()
    assert FastMish()(xb).dtype == torch.bfloat16
    # autograd inside vmap (how the Q ensemble trains): the closed-form backward, the same gradient as aten::mish's
    from torch.profiler import profile

    w = torch.randn(3, 8, 8, requires_grad=True)
    inputs = torch.randn(16, 8) * 4
    with profile() as prof:
        ours = torch.autograd.grad(torch.vmap(lambda wi: FastMish()(inputs @ wi))(w).sum(), w)[0]
    ref = torch.autograd.grad(torch.vmap(lambda wi: torch.nn.functional.mish(inputs @ wi))(w).sum(), w)[0]
    assert torch.allclose(ours, ref, atol=1e-5)
    assert "aten::reciprocal_" in {e.key for e in prof.key_averages()}  # not autograd through the exp form
    assert torch.allclose(FastMish()(xb).float(), torch.nn.functional.mish(xb.float()), atol=0.5, rtol=1e-2)


def test_fast_dropout_drops_p_unbiased_own_mask_per_vmapped_member():
    """Drop rate p within binomial bounds, kept elements scaled to an unbiased mean, the gradient through the
    same mask, each member of a vmapped call its own mask, the identity in eval mode; make_mlp uses it."""
    p, n = 0.01, 5 * 768 * 512
    x = torch.full((5, 768, 512), 2.0, requires_grad=True)
    torch.manual_seed(0)
    y = torch.vmap(FastDropout(p), randomness="different")(x)
    dropped = y == 0
    rate = dropped.double().mean().item()
    assert abs(rate - p) < 5 * (p * (1 - p) / n) ** 0.5  # 5 sigma of a binomial rate
    kept = y[~dropped]
    assert torch.allclose(kept, torch.full_like(kept, 2.0 * 65536 / (65536 - round(p * 65536))))
    assert abs(y.double().mean().item() - 2.0) < 5 * 2.0 * (p / (1 - p) / n) ** 0.5  # unbiased
    y.sum().backward()
    assert torch.equal(x.grad == 0, dropped)
    agree = (dropped[0] == dropped[1]).double().mean().item()  # independent masks: 1 - 2p(1-p)
    assert abs(agree - (1 - 2 * p * (1 - p))) < 2e-3
    assert torch.equal(FastDropout(0.5).eval()(x), x) and torch.equal(FastDropout(0.0)(x), x)
    assert torch.all(FastDropout(1.0)(x) == 0)
    net = make_mlp(4, 3, [8, 8], dropout=p)
    assert [type(m).__name__ for m in net if isinstance(m, torch.nn.Dropout)] == ["FastDropout", "Dropout"]


@pytest.mark.parametrize(("flags", "native"), [("avx512f avx512_bf16", True), ("avx512f amx_tile amx_bf16", True),
                                               ("avx512f avx512bw", False)])
def test_native_bf16_reads_the_cpu_flags(tmp_path, flags, native):
    info = tmp_path / "cpuinfo"
    info.write_text(f"processor\t: 0\nmodel name\t: Xeon\nflags\t\t: fpu sse2 {flags}\n")
    assert native_bf16(str(info)) is native
    assert native_bf16(str(tmp_path / "missing")) is False


def test_component_shapes_and_q_ensemble_vmap():
    agent = tiny_agent()
    td = TensorDict({"latent": torch.rand(7, 32), "action": torch.rand(7, 2)}, [7])
    agent.q_ensemble(td)
    assert td["q_logits"].shape == (7, 3, 51)
    v = agent.q_ensemble.reduce_values(td["latent"], td["action"], reduction="min", source="target")
    assert v.shape == (7, 1)
    out = agent.policy_prior(TensorDict({"latent": torch.rand(7, 32)}, [7]))
    assert out["action"].shape == (7, 2) and out["action"].abs().max() <= 1


@pytest.mark.parametrize("grad", [True, False], ids=["vmap-with-grad", "inference-loop"])
def test_two_sample_reduce_matches_full_ensemble_pair(grad):
    """Our two-member reduce equals decoding the same two members from the full ensemble, on both paths."""
    agent = tiny_agent()
    q = agent.q_ensemble
    q.eval()
    with torch.no_grad():  # make members differ (the last layers are zero-initialised)
        for v in q.q_params.values(True, True):
            v.add_(torch.randn_like(v) * 0.2)
    z, a = torch.rand(9, 32), torch.rand(9, 2)
    torch.manual_seed(3)
    with torch.set_grad_enabled(grad):
        ours = q.reduce_values(z, a, reduction="min")
    torch.manual_seed(3)
    idx = torch.randperm(q.num_q)[:2]
    full = q(TensorDict({"latent": z, "action": a}, [9]))["q_logits"]  # [9, num_q, bins]
    ref = two_hot_decode(full[:, idx], q.vmin, q.vmax, q.num_bins).min(1).values
    assert torch.allclose(ours, ref, atol=1e-5)


def test_loss_falls_over_50_updates_on_a_fixed_batch():
    torch.manual_seed(0)
    agent = tiny_agent()
    learner = TdMpc2Learner(agent)
    batch = random_batch(agent)
    first = [learner.update(batch)["loss_total"] for _ in range(5)]
    for _ in range(40):
        learner.update(batch)
    last = [learner.update(batch)["loss_total"] for _ in range(5)]
    assert sum(last) / 5 < 0.7 * sum(first) / 5, (first, last)
    assert learner.num_updates == 50


def test_fused_adam_updates_as_the_default_adam_and_stays_fused_after_loading_an_old_state():
    torch.manual_seed(0)
    agent = tiny_agent()
    learner = TdMpc2Learner(agent)
    reference = tiny_agent()
    reference.load_state_dict(agent.state_dict())
    ref_opt = torch.optim.Adam(  # the learner's model optimiser as it was before fused=True
        [{"params": reference.encoder_parameters(), "lr": agent.cfg.lr * agent.cfg.enc_lr_scale},
         {"params": reference.model_parameters(), "lr": agent.cfg.lr}], lr=agent.cfg.lr)
    params = list(agent.encoder_parameters()) + list(agent.model_parameters())
    ref_params = list(reference.encoder_parameters()) + list(reference.model_parameters())
    for step in range(5):
        grads = [torch.randn(p.shape, generator=torch.Generator().manual_seed(step * 100 + i)) for i, p in
                 enumerate(params)]
        for p, q, g in zip(params, ref_params, grads, strict=True):
            p.grad, q.grad = g.clone(), g.clone()
        learner.optim_model.step()
        ref_opt.step()
    assert max((p - q).abs().max().item() for p, q in zip(params, ref_params, strict=True)) < 1e-5
    state = learner.state_dict()
    state["optim_model"] = ref_opt.state_dict()  # a checkpoint written by the multi-tensor Adam (fused=None)
    learner.load_state_dict(state)
    assert all(g["fused"] for o in (learner.optim_model, learner.optim_actor) for g in o.param_groups)
    learner.update(random_batch(agent))  # and it steps from the loaded state
    assert learner.optim_model.state[params[0]]["step"].item() == 6


def _outputs(agent: TdMpc2Agent, obs: torch.Tensor) -> dict[str, torch.Tensor]:
    agent.eval()
    with torch.no_grad():
        td = agent.world_model(TensorDict({"observation": obs, "action": torch.zeros(len(obs), 2)}, [len(obs)]))
        agent.q_ensemble(td)
        agent.policy_prior(td.select("latent"))
        tq = agent.q_ensemble._q_logits(td["latent"], td["action"], "target")
    return {"latent": td["latent"], "next": td["next", "latent"], "r": td["next", "reward_logits"],
            "q": td["q_logits"], "q_target": tq}


def test_checkpoint_round_trip_gives_identical_outputs(tmp_path):
    torch.manual_seed(0)
    agent = tiny_agent()
    learner = TdMpc2Learner(agent)
    for _ in range(3):
        learner.update(random_batch(agent))
    path = save_checkpoint(tmp_path / "ck.pt", agent, learner, counters={"agent_step": 7})
    torch.manual_seed(123)
    other = tiny_agent()
    other_learner = TdMpc2Learner(other)
    payload = load_checkpoint(path, other, other_learner)
    assert payload["counters"]["agent_step"] == 7 and other_learner.num_updates == 3
    obs = torch.randn(4, 6)
    a, b = _outputs(agent, obs), _outputs(other, obs)
    for key in a:
        assert torch.equal(a[key], b[key]), key
    # identical optimiser state → identical next update
    batch = random_batch(agent, seed=5)
    torch.manual_seed(9)
    m1 = learner.update(batch)
    torch.manual_seed(9)
    m2 = other_learner.update(batch)
    assert m1 == m2
    assert not list(tmp_path.glob(".*.tmp"))  # atomic write left no temp file
    from lecrop_torchrl.world_model import agent_from_checkpoint

    rebuilt = agent_from_checkpoint(path)
    c = _outputs(rebuilt, obs)
    for key in a:  # ``a`` was taken before the extra update, i.e. at the saved state
        assert torch.equal(a[key], c[key]), key
    assert rebuilt.cfg == agent.cfg and rebuilt.obs_dim == 6


def test_corrupt_missing_and_mismatched_checkpoints_fail_clearly(tmp_path):
    agent = tiny_agent()
    path = save_checkpoint(tmp_path / "ck.pt", agent)
    data = path.read_bytes()
    bad = tmp_path / "bad.pt"
    bad.write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match="corrupt"):
        load_checkpoint(bad, tiny_agent())
    with pytest.raises(CheckpointError, match="does not exist"):
        load_checkpoint(tmp_path / "nope.pt", tiny_agent())
    with pytest.raises(CheckpointError, match="latent_dim"):
        load_checkpoint(path, tiny_agent(latent_dim=16))
    with pytest.raises(CheckpointError, match="obs_dim"):
        load_checkpoint(path, tiny_agent(obs_dim=7))
    torch.save({"format": "something-else"}, tmp_path / "other.pt")
    with pytest.raises(CheckpointError, match="format"):
        load_checkpoint(tmp_path / "other.pt", tiny_agent())


def test_config_rejects_unknown_and_bad_fields():
    with pytest.raises(ValueError, match="unknown field"):
        AgentConfig.from_dict({"latnt_dim": 3})
    with pytest.raises(ValueError, match="divisible"):
        AgentConfig(latent_dim=30, simnorm_dim=8)
    with pytest.raises(ValueError, match="planner_mode"):
        AgentConfig(planner_mode="greedy")


def test_conv_encoder_option():
    agent = TdMpc2Agent(AgentConfig(**TINY, encoder="conv", heatmap_shape=(3, 56, 80)), 3 * 56 * 80 + 2, 2)
    td = agent.world_model.encode(TensorDict({"observation": torch.rand(2, 3 * 56 * 80 + 2)}, [2]))
    assert td["latent"].shape == (2, 32)


@pytest.mark.parametrize("transposed", [False, True])
def test_fast_simnorm_equals_torchrl_simplicial_normalization(transposed):
    from torchrl.modules.models.tdmpc2 import SimplicialNormalization

    from lecrop_torchrl.world_model import SimNorm

    x = torch.randn(3, 5, 64, generator=torch.Generator().manual_seed(0), requires_grad=True)
    sn = SimNorm(8)
    sn.transposed = transposed  # both layouts, whichever this CPU picks by default
    ours, ref = sn(x), SimplicialNormalization(8)(x)
    assert torch.allclose(ours, ref, atol=1e-6)
    g1 = torch.autograd.grad((ours * torch.arange(64.0)).sum(), x)[0]
    g2 = torch.autograd.grad((ref * torch.arange(64.0)).sum(), x)[0]
    assert torch.allclose(g1, g2, atol=1e-5)


@pytest.mark.parametrize("pos_weight", [1.0, 30.0])
def test_episodic_termination_head_learns_which_transitions_end(pos_weight):
    """The head sees z' = d(h(o), a); episodes 'end' where the next observation's first feature > 0.5."""
    torch.manual_seed(0)
    agent = tiny_agent(episodic=True, termination_pos_weight=pos_weight)
    learner = TdMpc2Learner(agent)
    batch = random_batch(agent, B=64)
    batch["next", "terminated"] = batch["next", "observation"][..., :1] > 0.5
    first = learner.update(batch)["loss_termination"]
    for _ in range(80):
        last = learner.update(batch)["loss_termination"]
    assert last < 0.5 * first, (first, last)
    assert "loss_termination" not in TdMpc2Learner(tiny_agent()).update(random_batch(tiny_agent()))
    # the head is part of the model optimiser and of checkpoints
    assert any(p is agent.termination.module[0].weight for g in learner.optim_model.param_groups for p in g["params"])
    assert any(k.startswith("termination.") for k in agent.state_dict())


def test_the_terminal_value_term_is_the_stock_value_term_over_the_terminal_transitions():
    """Known answer: where every transition is terminal, the TD target is the reward alone and the extra term
    equals the stock value term; where none is, it is zero. With weight 30, a Q fitted on a batch with a few
    terminal transitions comes nearer to their reward than with TD-MPC2's weight 1."""
    from lecrop_torchrl.world_model.loss import EpisodicTdMpc2Loss

    torch.manual_seed(0)
    agent = tiny_agent(value_terminal_weight=30.0)
    learner = TdMpc2Learner(agent)
    batch = random_batch(agent)
    ended = batch.clone()
    ended["next", "terminated"] = torch.ones_like(ended["next", "terminated"])
    _, meta = learner.loss.model_loss(ended)
    assert torch.allclose(meta["loss_value_terminal"], meta["loss_value"], rtol=1e-5), meta
    _, meta = learner.loss.model_loss(batch)
    assert float(meta["loss_value_terminal"]) == 0.0
    assert "loss_value_terminal" not in TdMpc2Learner(tiny_agent()).update(random_batch(tiny_agent()))
    with pytest.raises(ValueError, match="value_terminal_weight"):
        EpisodicTdMpc2Loss(agent.world_model, agent.policy_prior, agent.q_ensemble, value_terminal_weight=0.5)

    def terminal_error(weight):  # |Q - r| on the terminal transitions after fitting the batch
        torch.manual_seed(0)
        agent = tiny_agent(value_terminal_weight=weight)
        learner = TdMpc2Learner(agent)
        batch = random_batch(agent, B=64)
        batch["next", "reward"] = torch.full_like(batch["next", "reward"], 0.5)
        batch["next", "terminated"][:8, 0] = True  # at the slice's first step, where Q sees z = h(o) itself
        batch["next", "reward"][:8, 0] = -5.0
        for _ in range(150):
            learner.update(batch)
        with torch.no_grad():
            z = agent.encoder(batch["observation"][:8, 0])
            q = agent.q_ensemble.reduce_values(z, batch["action"][:8, 0], reduction="avg")
        return float((q + 5.0).abs().mean())

    plain, weighted = terminal_error(1.0), terminal_error(30.0)
    assert weighted < 0.8 * plain, (plain, weighted)  # measured: 3.59 against 5.11


def test_a_checkpoint_from_before_a_new_agent_field_loads_at_its_default(tmp_path):
    agent = tiny_agent()
    path = save_checkpoint(tmp_path / "ck.pt", agent)
    payload = torch.load(path, weights_only=False)
    del payload["signature"]["agent"]["value_terminal_weight"]
    torch.save(payload, path)
    load_checkpoint(path, tiny_agent())
    with pytest.raises(CheckpointError, match="value_terminal_weight"):
        load_checkpoint(path, tiny_agent(value_terminal_weight=30.0))
