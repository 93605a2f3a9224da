"""Agent speed bench: our batched planner / learner vs TorchRL's stock TD-MPC2 parts, same config, one run.

``measure(options) -> dict`` is what ``recipes/bench.py section=agent`` calls (``out=`` writes the JSON).

Figures (all in ms, median of ``reps`` timed calls after warm-up, ``threads`` torch threads):
* ``plan_b1`` / ``plan_b16``: one planner call for 1 / 16 envs, ``paper`` config, observation
  13442, action 2 — ours fp32 (the planner's default, its fp32 weight snapshot), ours fp32 through the
  modules themselves (``fused=False``, the reference), ours bf16 (the bf16 weight snapshot,
  ``planning/snapshot.py``), stock ``TdMpc2Planner`` (which loops over envs in Python) on stock
  components built by TorchRL's own TD-MPC2 factories;
* ``update``: one full update (model + actor + EMA), batch 256, H=3 — ours (fp32, bf16 autocast) vs stock
  ``TdMpc2Loss`` with the same optimiser steps;
* ``gflop`` / ``floor_ms`` per figure: the matrix-product FLOPs of one call of ours in fp32 (torch's own
  FLOP formulas, ``flop_counter.flop_registry``, summed over the dispatched ops) and the time they take at
  this machine's own fp32 matrix-product rate (``machine.gemm_gflops``, a 1024³ product on the same
  threads): a lower bound no fp32 implementation of the same computation beats here. ``goal_ms`` and ``goal_within_floor`` say whether the issue's goal is
  reachable on this CPU at all;
* ``equivalence``: the bf16 planner's actions against fp32's on the same states and seeds, beside
  fp32's own seed-to-seed spread (the stated tolerance: bf16 must not move actions more than re-seeding
  fp32 does), and the fp32 snapshot (the default) against the modules (imagined returns of the same
  candidates within 1e-5 relative, and at most 1 % of the plans' actions off by more than 1e-3, where rounding
  flipped a discrete choice: the fused layout is right, what bf16 moves is rounding), on a trained checkpoint when ``checkpoint=`` is
  given.
"""

from __future__ import annotations

import platform
import statistics
import time
from typing import Any

import torch
from tensordict import TensorDict
from torch.utils._python_dispatch import TorchDispatchMode
from torch.utils.flop_counter import flop_registry
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import TdMpc2Planner
from torchrl.objectives import TdMpc2Loss
from torchrl.trainers.algorithms.configs.modules import (
    _make_tdmpc2_policy_prior,
    _make_tdmpc2_q_ensemble,
    _make_tdmpc2_world_model,
)

from lecrop_torchrl.allocator import keep_freed_memory
from lecrop_torchrl.bench.common import cpu_name, median_ms
from lecrop_torchrl.cpu import native_bf16
from lecrop_torchrl.io import write_json_atomic
from lecrop_torchrl.paths import AGENT_CONFIGS
from lecrop_torchrl.planning import BatchedTdMpc2Planner
from lecrop_torchrl.world_model import AgentConfig, TdMpc2Agent, TdMpc2Learner, read_checkpoint

DEFAULTS: dict[str, Any] = {
    "threads": 2,
    "obs_dim": 13442,
    "action_dim": 2,
    "reps": 10,
    "stock_b16_reps": 2,
    "update_batch": 256,
    "checkpoint": None,  # a train_agent checkpoint for the equivalence check
    "equiv_states": 32,
    "equiv_seeds": 4,
    "keep_freed_memory": True,  # glibc keeps freed heap memory for the whole run (lecrop_torchrl.allocator)
    "out": None,
}


def _agent_cfg(name: str) -> AgentConfig:
    import yaml

    return AgentConfig.from_dict(yaml.safe_load((AGENT_CONFIGS / f"{name}.yaml").read_text()))


class _FlopCount(TorchDispatchMode):
    """Sums torch's own FLOP formulas (``flop_counter.flop_registry``: mm, addmm, bmm, baddbmm, ...) over the ops
    a call dispatches. Written here instead of using ``FlopCounterMode`` because that one's module tracker tests
    modules for membership in a weak set, which calls ``bool()`` on the planner's tensordict parameters and
    raises."""

    def __init__(self):
        super().__init__()
        self.flops = 0

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        out = func(*args, **kwargs)
        formula = flop_registry.get(func._overloadpacket)
        if formula is not None:
            self.flops += formula(*args, **kwargs, out_val=out)
        return out


def matmul_flops(fn) -> float:
    """FLOPs of the matrix products in one call of ``fn`` (forward and, where ``fn`` runs it, backward)."""
    with _FlopCount() as counter:
        fn()
    return float(counter.flops)


def gemm_gflops(reps: int) -> float:
    """This machine's fp32 matrix-product rate (GFLOP/s): the fastest of ``3 · reps`` 1024³ products, current threads.

    The fastest, not the median: the floor it gives must stay a lower bound while a VM's speed swings (a median
    can come out below the rate the plan itself then reaches, and the "floor" would not be one).
    """
    a, b = torch.randn(1024, 1024), torch.randn(1024, 1024)
    for _ in range(2):
        a @ b
    best = float("inf")
    for _ in range(3 * reps):
        t = time.perf_counter()
        a @ b
        best = min(best, time.perf_counter() - t)
    return 2 * 1024**3 / best / 1e9


#: the issue's goals (ms) for the figures that have one
GOALS = {"plan_b1": 20.0, "update": 150.0}


def _add_floor(row: dict[str, Any], flops: float, rate: float, goal: float | None) -> None:
    row["gflop"] = flops / 1e9
    row["floor_ms"] = flops / rate / 1e6
    if goal is not None:
        row["goal_ms"] = goal
        row["goal_within_floor"] = row["floor_ms"] <= goal


def build_stock(cfg: AgentConfig, obs_dim: int, action_dim: int):
    """TorchRL's own TD-MPC2 components at ``cfg``'s sizes (its factories, nn.Mish, full-ensemble reduce)."""
    wm = _make_tdmpc2_world_model(
        observation_dim=obs_dim, action_dim=action_dim, latent_dim=cfg.latent_dim, encoder_dim=cfg.enc_dim,
        encoder_depth=max(cfg.num_enc_layers - 1, 1), mlp_dim=cfg.mlp_dim, simnorm_dim=cfg.simnorm_dim,
        num_bins=cfg.num_bins,
    )
    q = _make_tdmpc2_q_ensemble(latent_dim=cfg.latent_dim, action_dim=action_dim, mlp_dim=cfg.mlp_dim,
                                num_q=cfg.num_q, num_bins=cfg.num_bins, dropout=cfg.q_dropout)
    pi = _make_tdmpc2_policy_prior(latent_dim=cfg.latent_dim, action_dim=action_dim, mlp_dim=cfg.mlp_dim)
    return wm, pi, q


def stock_planner(cfg: AgentConfig, wm, pi, q, action_dim: int) -> TdMpc2Planner:
    return TdMpc2Planner(wm, pi, q, horizon=cfg.horizon, discount=cfg.discount, num_samples=cfg.num_samples,
                         num_elites=cfg.num_elites, num_pi_trajs=cfg.num_pi_trajs, iterations=cfg.iterations,
                         min_std=cfg.min_std, max_std=cfg.max_std, temperature=cfg.temperature, action_dim=action_dim)


def _batch(B: int, H: int, D: int, A: int) -> TensorDict:
    return TensorDict(
        {"observation": torch.rand(B, H, D), "action": torch.rand(B, H, A) * 2 - 1,
         "next": {"observation": torch.rand(B, H, D), "reward": torch.rand(B, H, 1),
                  "terminated": torch.zeros(B, H, 1, dtype=torch.bool)}},
        [B, H],
    )


def stock_update_fn(cfg: AgentConfig, wm, pi, q, batch: TensorDict):
    """The stock TdMpc2Loss with the optimiser sequence of TorchRL's TdMpc2OptimizationStepper."""
    loss = TdMpc2Loss(wm, pi, q, horizon=cfg.horizon, discount=cfg.discount)
    model_params = list(wm.parameters()) + list(q.q_params.values(True, True))
    opt_m = torch.optim.Adam(model_params, lr=cfg.lr)
    opt_a = torch.optim.Adam(pi.parameters(), lr=cfg.lr, eps=1e-5)

    def step():
        total, meta = loss.model_loss(batch)
        opt_m.zero_grad(set_to_none=True)
        total.backward()
        torch.nn.utils.clip_grad_norm_(model_params, cfg.grad_clip_norm)
        opt_m.step()
        actor, _ = loss.actor_loss_from_latents(meta["actor_latents"])
        opt_a.zero_grad(set_to_none=True)
        actor.backward()
        torch.nn.utils.clip_grad_norm_(pi.parameters(), cfg.grad_clip_norm)
        opt_a.step()
        q.soft_update_target(cfg.tau)

    return step


def _perturb(agent: TdMpc2Agent, seed: int = 0) -> None:
    """Give a fresh agent non-trivial reward/Q heads (TD-MPC2 zero-initialises them)."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in agent.parameters():
            p.add_(torch.randn(p.shape, generator=g) * 0.02)
        for v in agent.q_ensemble.q_params.values(True, True):
            v.add_(torch.randn(v.shape, generator=g) * 0.02)


def equivalence(opts: dict[str, Any]) -> dict[str, Any]:
    """bf16 vs fp32 planner actions on the same states/seeds vs fp32's own seed-to-seed spread."""
    source = "random-perturbed paper agent, random observations"
    if opts.get("checkpoint"):
        payload = read_checkpoint(opts["checkpoint"])
        sig = payload["signature"]
        agent = TdMpc2Agent(AgentConfig.from_dict(sig["agent"]), sig["obs_dim"], sig["action_dim"])
        agent.load_state_dict(payload["agent"])
        buf = payload["extra"].get("buffer")
        obs = None
        try:
            stored = buf["_storage"]["_storage"]["observation"][: int(buf["_storage"]["_len"])]
            idx = torch.linspace(0, len(stored) - 1, opts["equiv_states"]).long()
            obs = stored[idx].float()
        except (KeyError, TypeError, IndexError):
            buf = None
        if obs is None:
            obs = torch.randn(opts["equiv_states"], sig["obs_dim"])
        source = f"checkpoint {opts['checkpoint']} ({'replay states' if buf is not None else 'random states'})"
    else:
        agent = TdMpc2Agent(_agent_cfg("paper"), opts["obs_dim"], opts["action_dim"])
        _perturb(agent)
        obs = torch.rand(opts["equiv_states"], opts["obs_dim"])
    fp32 = BatchedTdMpc2Planner(agent, mode="full", expose_plan=False, fused=False)  # the modules: the reference
    snap = BatchedTdMpc2Planner(agent, mode="full", expose_plan=False)
    bf16 = BatchedTdMpc2Planner(agent, mode="full", expose_plan=False, bf16=True)

    def act(planner, seed):
        torch.manual_seed(seed)
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            out = planner(TensorDict({"observation": obs}, [len(obs)]))
        return out["action"], out["next", "_tdmpc2_prev_mean"][:, 0]

    d_bf16, d_seed, d_cross, m_bf16, m_seed, d_snap = [], [], [], [], [], []
    for s in range(opts["equiv_seeds"]):
        a32, m32 = act(fp32, s)
        d_snap.append((act(snap, s)[0] - a32).abs().amax(-1))
        a16, m16 = act(bf16, s)
        a32b, m32b = act(fp32, s + 1000)
        d_bf16.append((a16 - a32).abs().mean().item())
        d_seed.append((a32b - a32).abs().mean().item())
        d_cross.append((a16 - a32b).abs().mean().item())
        m_bf16.append((m16 - m32).abs().mean().item())
        m_seed.append((m32b - m32).abs().mean().item())
    d_snap = torch.cat(d_snap)  # per plan: max |Δa| over the action dims
    res = {
        "source": source,
        "states": len(obs),
        "seeds": opts["equiv_seeds"],
        "action_mean_abs_diff_bf16_vs_fp32": statistics.mean(d_bf16),
        "action_mean_abs_diff_fp32_reseeded": statistics.mean(d_seed),
        # bf16 against the re-seeded fp32 run: equal to the line above when bf16 only re-draws the MPPI noise
        "action_mean_abs_diff_bf16_vs_fp32_reseeded": statistics.mean(d_cross),
        "plan_mean_abs_diff_bf16_vs_fp32": statistics.mean(m_bf16),
        "plan_mean_abs_diff_fp32_reseeded": statistics.mean(m_seed),
        "action_max_abs_diff_fp32_snapshot_vs_modules": d_snap.max().item(),
        # plans whose action moved by more than 1e-3: where float rounding flipped a discrete choice (an elite at
        # the top-K boundary, the Gumbel draw), after which the two runs refit different elites
        "plans_off_fp32_snapshot_vs_modules": int((d_snap > 1e-3).sum()),
        "plans": len(obs) * opts["equiv_seeds"],
        "imagined_return_max_rel_diff_fp32_snapshot_vs_modules": _imagined_return_gap(fp32, snap, obs),
    }
    res["tolerance_rule"] = ("bf16 action change <= fp32 re-seed action change; fp32 snapshot: imagined returns of the "
                             "same candidates within 1e-5 (relative) and at most 1 % of plans' actions off by > 1e-3")
    res["passed"] = res["action_mean_abs_diff_bf16_vs_fp32"] <= res["action_mean_abs_diff_fp32_reseeded"]
    res["snapshot_passed"] = (res["imagined_return_max_rel_diff_fp32_snapshot_vs_modules"] <= 1e-5
                              and res["plans_off_fp32_snapshot_vs_modules"] <= 0.01 * res["plans"])
    return res


def _imagined_return_gap(reference: BatchedTdMpc2Planner, other: BatchedTdMpc2Planner, obs: torch.Tensor) -> float:
    """Max relative difference of the two planners' imagined returns for the same 64 random candidates per state."""
    with torch.no_grad(), reference._inference_components():
        z = reference.nets.encode(obs)
        actions = torch.rand(len(obs), 64, reference.horizon, reference.action_dim) * 2 - 1
        values = []
        for planner in (reference, other):
            planner.nets.refresh()
            torch.manual_seed(0)  # the same π sample and Q pair at the horizon
            values.append(planner._imagined_return(z[:, None], actions))
    return ((values[1] - values[0]).abs().max() / values[0].abs().max()).item()


def measure(options: dict[str, Any] | None = None) -> dict[str, Any]:
    """Measure and return the figures (see module docstring)."""
    opts = {**DEFAULTS, **(options or {})}
    torch.set_num_threads(int(opts["threads"]))
    kept = keep_freed_memory() if opts["keep_freed_memory"] else False  # process-wide: ours and stock alike
    torch.manual_seed(0)
    cfg = _agent_cfg("paper")
    D, A, reps = int(opts["obs_dim"]), int(opts["action_dim"]), int(opts["reps"])
    ours = TdMpc2Agent(cfg, D, A)
    _perturb(ours)
    wm, pi, q = build_stock(cfg, D, A)
    p32 = BatchedTdMpc2Planner(ours, expose_plan=True)
    pmod = BatchedTdMpc2Planner(ours, expose_plan=True, fused=False)
    p16 = BatchedTdMpc2Planner(ours, expose_plan=True, bf16=True)
    stock = stock_planner(cfg, wm, pi, q, A)
    figures: dict[str, Any] = {"plan": {}, "update": {}}
    rate = gemm_gflops(reps)  # and again after the figures: the higher of the two (see gemm_gflops)
    for batch in (1, 16):
        td = TensorDict({"observation": torch.rand(batch, D), "is_init": torch.zeros(batch, 1, dtype=torch.bool)}, [batch])
        row = {
            "ours_fp32": median_ms(lambda td=td: p32(td.clone()), reps),
            "ours_fp32_modules": median_ms(lambda td=td: pmod(td.clone()), reps),
            "ours_bf16": median_ms(lambda td=td: p16(td.clone()), reps),
            "stock": median_ms(lambda td=td: stock(td.clone()), reps if batch == 1 else int(opts["stock_b16_reps"]), warmup=1),
        }
        row["speedup_fp32_vs_stock"] = row["stock"] / row["ours_fp32"]
        row["speedup_bf16_vs_stock"] = row["stock"] / row["ours_bf16"]
        _add_floor(row, matmul_flops(lambda td=td: p32(td.clone())), rate, GOALS.get(f"plan_b{batch}"))
        figures["plan"][f"b{batch}"] = row
    B = int(opts["update_batch"])
    batch = _batch(B, cfg.horizon, D, A)
    learner = TdMpc2Learner(ours)
    learner16 = TdMpc2Learner(ours, bf16=True)
    row = {
        "ours": median_ms(lambda: learner.update(batch), max(3, reps // 2), warmup=1),
        "ours_bf16": median_ms(lambda: learner16.update(batch), max(3, reps // 2), warmup=1),
        "stock": median_ms(stock_update_fn(cfg, wm, pi, q, batch), max(3, reps // 2), warmup=1),
    }
    row["speedup_vs_stock"] = row["stock"] / row["ours"]
    row["speedup_bf16_vs_stock"] = row["stock"] / row["ours_bf16"]
    _add_floor(row, matmul_flops(lambda: learner.update(batch)), rate, GOALS["update"])
    figures["update"][f"b{B}_h{cfg.horizon}"] = row
    if (late := gemm_gflops(reps)) > rate:
        rate = late
        for group in figures.values():
            for r in group.values():
                _add_floor(r, r["gflop"] * 1e9, rate, r.get("goal_ms"))
    figures["equivalence"] = equivalence(opts)
    figures["machine"] = {
        "cpu": cpu_name(),
        "native_bf16": native_bf16(),  # AMX / AVX512-BF16: without, bf16 matmuls are emulated (slower)
        "keep_freed_memory": kept,
        "gemm_gflops": rate,  # fp32, the fastest 1024³ product (start or end of the run), torch_threads threads
        "torch_threads": torch.get_num_threads(),
        "torch": torch.__version__,
        "python": platform.python_version(),
        "obs_dim": D,
        "config": "paper",
        "params_ours": ours.num_parameters(),
    }
    if opts.get("out"):
        write_json_atomic(figures, opts["out"], indent=1)
    return figures


def _floor_cells(r: dict[str, Any]) -> str:
    goal = f"{r['goal_ms']:.0f}" if "goal_ms" in r else "-"
    return f"{r['gflop']:>8.2f}{r['floor_ms']:>10.1f}{goal:>7}"


def table(fig: dict[str, Any]) -> str:
    lines = [f"machine: {fig['machine']}", "",
             f"{'figure':<22}{'ours fp32':>12}{'fp32 mod.':>12}{'ours bf16':>12}{'stock':>12}{'x fp32':>9}{'x bf16':>9}"
             f"{'GFLOP':>8}{'floor':>10}{'goal':>7}"]
    for k, r in fig["plan"].items():
        lines.append(f"{'plan ' + k + ' (ms)':<22}{r['ours_fp32']:>12.1f}{r['ours_fp32_modules']:>12.1f}"
                     f"{r['ours_bf16']:>12.1f}{r['stock']:>12.1f}"
                     f"{r['speedup_fp32_vs_stock']:>9.2f}{r['speedup_bf16_vs_stock']:>9.2f}{_floor_cells(r)}")
    for k, r in fig["update"].items():
        lines.append(f"{'update ' + k + ' (ms)':<22}{r['ours']:>12.1f}{'-':>12}{r['ours_bf16']:>12.1f}{r['stock']:>12.1f}"
                     f"{r['speedup_vs_stock']:>9.2f}{r['speedup_bf16_vs_stock']:>9.2f}{_floor_cells(r)}")
    lines.append(f"floor = matrix-product GFLOP of one fp32 call at this machine's measured fp32 product rate "
                 f"({fig['machine']['gemm_gflops']:.0f} GFLOP/s): no fp32 implementation beats it here")
    e = fig["equivalence"]
    lines.append(f"fp32 snapshot vs modules (same seeds): imagined returns max rel. diff "
                 f"{e['imagined_return_max_rel_diff_fp32_snapshot_vs_modules']:.1e}, actions max |Δa| "
                 f"{e['action_max_abs_diff_fp32_snapshot_vs_modules']:.2e}, {e['plans_off_fp32_snapshot_vs_modules']} of "
                 f"{e['plans']} plans off by > 1e-3 -> {'PASS' if e['snapshot_passed'] else 'FAIL'} ({e['tolerance_rule']})")
    lines.append(f"bf16 vs fp32 actions: mean |Δa| {e['action_mean_abs_diff_bf16_vs_fp32']:.4f} vs fp32 re-seed "
                 f"{e['action_mean_abs_diff_fp32_reseeded']:.4f} -> {'PASS' if e['passed'] else 'FAIL'} ({e['source']}); "
                 f"bf16 vs the re-seeded fp32: {e['action_mean_abs_diff_bf16_vs_fp32_reseeded']:.4f}")
    return "\n".join(lines)
