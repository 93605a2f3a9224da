"""``bench.py section=eval``: where an evaluation step's time goes, as ``evaluate.py``'s workers run it.

One thread for torch and for Mesa (``LP_NUM_THREADS=1``), the field scenario, the shipped weights. Figures,
medians; old and new side by side (called in turn) where a change replaced a slower path:

* ``render``: the front camera through ``Physics.render`` (a new ``Camera`` and ``MjvScene`` per frame, the
  whole terrain at full resolution) against ``Physics.render_front`` (built once; terrain tiles culled to the
  view, coarse beyond 6 m); fewer than 0.05 % of the pixels differ (``tests/test_crop_row.py``);
* ``backbone``: RowFollowNet on one 224x320 frame;
* ``plan``: the LeCropFollow policy's call (plan + predicted reward/value) in each ablation mode;
* ``q_two_members``: the planner's two-member value through ``torch.vmap`` against the inference loop
  that replaced it;
* ``step``: whole field-protocol steps per method (env, perception, policy), what the experiment pays.
"""

from __future__ import annotations

import os
import statistics
import time
from collections.abc import Callable

import torch

from lecrop_torchrl.bench.common import median_ms
from lecrop_torchrl.paths import ROOT


def _alternating_ms(fns: dict[str, Callable[[], object]], calls: int) -> dict[str, float]:
    """Median ms per call of each of ``fns``, called in turn (A, B, A, B, ...) after one warm-up round.

    Alternating matters for the render: in a tight loop of ``Physics.render`` the allocator hands the
    freed ``MjvScene`` straight back and the per-frame allocation looks free; between the other work of a
    step (as in an evaluation) it costs what this section measures.
    """
    times: dict[str, list[float]] = {k: [] for k in fns}
    for i in range(calls + 1):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            if i:
                times[name].append(1000 * (time.perf_counter() - t0))
    return {k: round(statistics.median(v), 2) for k, v in times.items()}


def _steps_ms(method: str, steps: int, repeats: int) -> float:
    """ms per field-protocol step of ``method`` on the flowering field (``repeats`` runs of ``steps``)."""
    import dataclasses

    from lecrop_torchrl.evaluation.experiments import jobs_for, run_job

    job = jobs_for("field", root=str(ROOT), runs=1, seed=0, methods=[method], max_steps=steps)[0]
    run_job(dataclasses.replace(job, max_steps=10))  # loads the policy once, as a worker does
    per_step = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        record = run_job(job)
        per_step.append(1000 * (time.perf_counter() - t0) / record["steps"])
    return round(statistics.median(per_step), 1)


def measure(options: dict) -> dict:
    # Mesa's llvmpipe reads its thread count when the first GL context is made (evaluate.py's workers run at one)
    os.environ.setdefault("LP_NUM_THREADS", "1")
    from tensordict import TensorDict

    from lecrop_torchrl.envs import load_scenario, make_env
    from lecrop_torchrl.paths import BACKBONE_DIR
    from lecrop_torchrl.perception.backbone import BackboneHeatmap
    from lecrop_torchrl.planning.lecropfollow import LeCropFollowPolicy
    from lecrop_torchrl.world_model.ensemble import _members_forward

    repeats = int(options.get("repeats", 3))
    steps = int(options.get("steps", 400))
    torch.set_num_threads(1)  # as evaluate.py's workers
    calls = max(steps // 20, 5)
    scenario = load_scenario(ROOT / "tasks/field_flowering.yaml")
    env = make_env(scenario, perception="none", pixels=True, max_steps=None)
    td = env.reset()
    physics = env.base_env.physics
    out: dict = {"scenario": scenario.name, "threads": 1, "repeats": repeats, "calls": calls}
    out["render"] = _alternating_ms({"physics_render": lambda: physics.render(224, 320, camera_id="front"),
                                     "render_front": lambda: physics.render_front(224, 320)}, calls * repeats)
    pixels = td["pixels"]
    backbone = BackboneHeatmap.from_checkpoint(BACKBONE_DIR)
    with torch.no_grad():
        out["backbone"] = {"b1": round(median_ms(lambda: backbone.heatmap(pixels[None]), calls * repeats), 2)}
        heat = backbone.heatmap(pixels[None]).reshape(1, -1)
    env.close()

    out["plan"] = {}
    for mode in ("full", "h1", "prior"):
        policy = LeCropFollowPolicy(mode=mode)
        obs = torch.zeros(1, policy.agent.world_model.encoder.module[0].in_features)
        obs[:, : heat.shape[-1]] = heat  # the flat heatmap; the previous action (the rest) at rest
        plan_td = TensorDict({"observation": obs, "is_init": torch.ones(1, 1, dtype=torch.bool)}, [1])
        out["plan"][mode] = round(median_ms(lambda p=policy, t=plan_td: p(t.clone()), calls * repeats), 2)

    q = policy.agent.q_ensemble
    params, module = q._source("detached")
    shape = [1, policy.agent.cfg.num_samples, module[0].in_features]  # the planner's [E, N, latent + action]
    inputs = torch.randn(shape)
    members = [1, 3]
    with torch.no_grad():
        vmapped = torch.vmap(q._call, in_dims=(0, None, None), randomness="different")
        out["q_two_members"] = {
            **_alternating_ms({"vmap": lambda: vmapped(params[torch.tensor(members)], module, inputs),
                               "loop": lambda: _members_forward(params, module, inputs, members)}, calls * 4),
            "input": shape,
        }
    out["step"] = {m: _steps_ms(m, steps, repeats) for m in ("lecropfollow", "cfpp", "crow")}
    return out


def table(results: dict) -> str:
    r, q = results["render"], results["q_two_members"]
    lines = [f"evaluation step costs on {results['scenario']}, 1 thread, medians, ms",
             f"  render  Physics.render {r['physics_render']:>7.1f}   render_front {r['render_front']:>7.1f}"
             f"   x{r['physics_render'] / r['render_front']:.2f}",
             f"  backbone b1 {results['backbone']['b1']:>7.1f}",
             "  plan    " + "   ".join(f"{k} {v:.1f}" for k, v in results["plan"].items()),
             f"  Q two members {q['input']}: vmap {q['vmap']:.2f}   loop {q['loop']:.2f}   x{q['vmap'] / q['loop']:.2f}",
             "  step    " + "   ".join(f"{k} {v:.1f}" for k, v in results["step"].items())]
    return "\n".join(lines)
