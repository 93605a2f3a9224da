"""``bench.py section=env``: env steps/s, single and batched, with analytic heatmaps and with pixels; on the field,
the camera, the LiDAR and the backbone env in each of ``field_worlds`` (name -> task file: the plain world and the
calibrated one by default), and with the field-realism overrides ``realism`` on the first of them if any are given."""

from __future__ import annotations

import os
import statistics
import time
from functools import partial
from pathlib import Path

import torch
from torchrl.envs import ParallelEnv, SerialEnv

from lecrop_torchrl.envs import make_env
from lecrop_torchrl.paths import ROOT

#: the field worlds timed by default: today's plain flowering row and the level calibrated on the baselines
DEFAULT_FIELD_WORLDS = {"clean": "tasks/field_flowering_clean.yaml", "calibrated": "tasks/field_flowering.yaml"}


def _steps_per_s(env, steps: int, repeats: int) -> float:
    """Median steps/s over ``repeats`` timed blocks of ``steps`` random-action steps (after a warm-up)."""
    env.rollout(10, break_when_any_done=False)
    rates = []
    for _ in range(repeats):
        td = env.reset()
        n, t0 = 0, time.perf_counter()
        while n < steps:
            td = env.rand_action(td)
            td = env.step(td)
            n += td.batch_size.numel() or 1
            done = td["next", "done"]
            td = env.step_mdp(td) if hasattr(env, "step_mdp") else td["next"]
            if done.any():
                td = env.reset()
        rates.append(n / (time.perf_counter() - t0))
    return statistics.median(rates)


def measure(options: dict) -> dict:
    scenario = options.get("scenario", "tasks/train_cylinders.yaml")
    steps, repeats = int(options.get("steps", 400)), int(options.get("repeats", 3))
    threads = int(options.get("threads", 1))
    torch.set_num_threads(threads)
    # Mesa's llvmpipe renders on a thread per CPU unless told: the camera figures are for ``threads`` cores
    # (read when the first GL context is made, so it holds for this process only if nothing rendered before)
    os.environ.setdefault("LP_NUM_THREADS", str(threads))
    factory = partial(make_env, scenario, max_steps=None)
    cases = {
        "single_analytic": lambda: factory(),
        "single_pixels_224x320": lambda: factory(pixels=True),
        "single_no_perception": lambda: factory(perception="none"),
        "serial2_analytic": lambda: SerialEnv(2, factory),
        "parallel2_analytic": lambda: ParallelEnv(2, factory),
    }
    results = {"scenario": scenario, "steps": steps, "repeats": repeats, "torch_threads": threads,
               "render_threads": os.environ["LP_NUM_THREADS"], "steps_per_s": {}}
    for name, build in cases.items():
        env = build()
        try:
            n = steps // 4 if "pixels" in name else steps
            results["steps_per_s"][name] = round(_steps_per_s(env, n, repeats), 1)
        finally:
            env.close()
    # a relative task file is read from the working directory, else from the repository
    worlds = {name: str(p if Path(p).is_file() else ROOT / p)
              for name, p in dict(options.get("field_worlds") or DEFAULT_FIELD_WORLDS).items()}
    realism = dict(options.get("realism") or {})
    results.update(field_worlds=worlds, realism=realism)
    cells = [(name, path, {}) for name, path in worlds.items()]
    if realism:
        cells.append(("realism", next(iter(worlds.values())), realism))
    for world, path, overrides in cells:
        build = partial(make_env, path, max_steps=None, **overrides)
        for sensor, kw in (("camera", dict(perception="none", pixels=True)), ("lidar", dict(perception="none", lidar=True)),
                           ("backbone", dict(perception="backbone"))):
            env = build(**kw)
            try:
                results["steps_per_s"][f"field_{sensor}_{world}"] = round(_steps_per_s(env, max(steps // 8, 10), repeats), 1)
            finally:
                env.close()
    sps = results["steps_per_s"]
    results["goals"] = {"single_analytic >= 1000": sps["single_analytic"] >= 1000,
                        "single_pixels >= 60": sps["single_pixels_224x320"] >= 60}
    if "field_camera_calibrated" in sps:
        results["goals"]["field_camera_calibrated >= 20 (one core)"] = sps["field_camera_calibrated"] >= 20
    return results


def table(results: dict) -> str:
    lines = [f"env steps/s on {results['scenario']} (median of {results['repeats']})"]
    base = results["steps_per_s"]["single_analytic"]
    for name, v in results["steps_per_s"].items():
        lines.append(f"  {name:<24} {v:>9.1f}  x{v / base:.2f} vs single_analytic")
    return "\n".join(lines)
