"""``bench.py section=train``: env steps per hour of the training loop as shipped, and where the time goes.

The loop is :class:`~lecrop_torchrl.training.AgentTraining` on ``recipes/config/<train_config>.yaml`` (the
shipped agent's: cpu agent, one update per env step), once per perception in ``train_perceptions``. It seeds
for ``train_seed_steps`` steps (one pre-training update; episodes of that many steps, so that one has
ended and the updates run), then times ``train_steps`` steps: the collector's
step (env + planner act), the planner act alone, the update, and the rest (episode writer, checkpoints off).
Evaluations are excluded from the rate and timed apart (the one at the last step). The env step is split
apart in separate measurements on the same scenario: the simulator alone, the camera render, the heatmap
(analytic surrogate or backbone pass).
"""

from __future__ import annotations

import statistics
import tempfile
import time
from typing import Any

import torch

from lecrop_torchrl.envs import make_env
from lecrop_torchrl.paths import ROOT


def _compose(name: str, overrides: list[str]) -> dict[str, Any]:
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from omegaconf import OmegaConf

    outer = GlobalHydra.instance().hydra  # bench.py's own (a hydra app): set aside while composing this one
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(ROOT / "recipes" / "config"), version_base="1.3"):
            return OmegaConf.to_container(compose(name, overrides=overrides), resolve=True)
    finally:
        GlobalHydra.instance().clear()
        GlobalHydra.instance().hydra = outer


def _env_split(scenario: str, perception: str, steps: int) -> dict[str, float]:
    """ms per step: simulator alone, + camera render, + heatmap (median over ``steps`` random steps)."""

    def per_step(env) -> float:
        td = env.reset()
        times = []
        for _ in range(steps):
            td = env.rand_action(td)
            t = time.perf_counter()
            td = env.step(td)
            times.append((time.perf_counter() - t) * 1e3)
            td = env.reset() if bool(td["next", "done"]) else env.step_mdp(td)
        env.close()
        return statistics.median(times)

    sim = per_step(make_env(scenario, perception="none", max_steps=None))
    render = per_step(make_env(scenario, perception="none", pixels=True, max_steps=None)) - sim
    full = per_step(make_env(scenario, perception=perception, max_steps=None))
    heat = full - sim - (render if perception == "backbone" else 0.0)
    return {"sim": round(sim, 2), "render": round(render if perception == "backbone" else 0.0, 2),
            "heatmap": round(heat, 2), "env_step": round(full, 2)}


def _loop(perception: str, options: dict[str, Any], out: str) -> dict[str, Any]:
    from lecrop_torchrl.training import AgentTraining

    warm, n = int(options.get("train_seed_steps", 40)), int(options.get("train_steps", 60))
    cfg = _compose(str(options.get("train_config", "lecropfollow")), [
        f"env.perception={perception}", f"steps={warm + n}", f"agent.seed_steps={warm}", "pretrain_updates=1",
        f"eval_every={10**9}", f"checkpoint_every={10**9}", "save_buffer=false", "progress=false",
        f"agent.buffer_size={int(options.get('train_buffer', 4000))}", f"threads={int(options.get('threads', 1))}",
        f"out={out}/{perception}",
        # episodes of train_seed_steps steps: the seeding ends with a finished episode in the buffer, so every
        # timed step makes its update (updates wait for a first finished episode)
        f"+env.overrides.max_steps={warm}",
        *[str(o) for o in options.get("train_overrides") or []],
    ])
    tr = AgentTraining(cfg)
    spent = {"act": 0.0, "update": 0.0, "eval": 0.0}
    timing = {"on": False}

    def timed(fn, key):
        def wrapper(*args, **kwargs):
            t = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                if timing["on"] or key == "eval":
                    spent[key] += time.perf_counter() - t
        return wrapper

    tr.planner.forward = timed(tr.planner.forward, "act")
    tr.update = timed(tr.update, "update")
    tr.maybe_evaluate = timed(tr.maybe_evaluate, "eval")
    make = tr._make_collector
    marks: dict[str, float] = {}

    def collector():
        col = make()
        inner = iter(col)

        class Timed:
            def __iter__(self):
                for data in inner:
                    if tr.counters["agent_step"] + 1 == warm + 1:  # the first step after seeding: start the clock
                        timing["on"], marks["t0"] = True, time.perf_counter()
                    yield data

            def shutdown(self):
                col.shutdown()

        return Timed()

    tr._make_collector = collector
    t_all = time.perf_counter()
    tr.run()
    wall = time.perf_counter() - marks.get("t0", t_all) - spent["eval"]
    loop_ms = 1e3 * wall / n
    act, update = 1e3 * spent["act"] / n, 1e3 * spent["update"] / n
    return {"steps_timed": n, "ms_per_step": round(loop_ms, 1), "env_steps_per_hour": round(3.6e6 / loop_ms),
            "act_ms": round(act, 1), "update_ms": round(update, 1),
            "env_and_rest_ms": round(loop_ms - act - update, 1),
            "eval_s": round(spent["eval"], 1),
            "eval_episodes": int(cfg["eval_episodes"]), "eval_max_steps": int(cfg["eval_max_steps"])}


def measure(options: dict[str, Any]) -> dict[str, Any]:
    torch.set_num_threads(int(options.get("threads", 1)))
    perceptions = list(options.get("train_perceptions") or ["analytic", "backbone"])
    scenario = str(options.get("scenario", "tasks/train_cylinders.yaml"))
    results: dict[str, Any] = {"config": str(options.get("train_config", "lecropfollow")), "scenario": scenario,
                               "threads": int(options.get("threads", 1)), "perceptions": {}}
    with tempfile.TemporaryDirectory() as out:
        for p in perceptions:
            row = _loop(p, options, out)
            row["env_split_ms"] = _env_split(scenario, p, int(options.get("train_env_steps", 40)))
            results["perceptions"][p] = row
    return results


def table(r: dict[str, Any]) -> str:
    lines = [f"training loop ({r['config']}.yaml, one update per env step, evaluations excluded), "
             f"{r['threads']} threads, {r['scenario']}",
             f"  {'heatmaps':<9} {'steps/h':>8} {'ms/step':>8} {'act':>6} {'update':>7} {'env+rest':>9} | "
             f"{'sim':>5} {'render':>7} {'heatmap':>8} | eval"]
    for p, row in r["perceptions"].items():
        s = row["env_split_ms"]
        lines.append(f"  {p:<9} {row['env_steps_per_hour']:>8} {row['ms_per_step']:>8.1f} {row['act_ms']:>6.1f} "
                     f"{row['update_ms']:>7.1f} {row['env_and_rest_ms']:>9.1f} | {s['sim']:>5.1f} {s['render']:>7.1f} "
                     f"{s['heatmap']:>8.1f} | {row['eval_s']:.1f} s ({row['eval_episodes']} episodes of "
                     f"<= {row['eval_max_steps']} steps)")
    return "\n".join(lines)
