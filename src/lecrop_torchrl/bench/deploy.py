"""Bench section ``deploy``: frame in -> command out of :class:`lecrop_torchrl.deploy.Controller` at batch 1.

Times ``Controller.step`` split into pre-processing, backbone and plan (MPPI, the filter included), for the
torch and the onnxruntime networks, on 1 and 2 threads, for two agent configurations side by side. Runtime
``onnx`` plans in one graph (``plan_<mode>.onnx``); ``onnx_loop`` (not run unless listed in ``deploy_runtimes``) is
the MPPI loop in Python over one graph per network, for comparison. The configurations:

* ``shipped``: the shipped checkpoints (``checkpoints/lecropfollow/``, ``checkpoints/rowfollownet/``);
* ``paper``: the paper's Table I agent (``recipes/config/agent/paper.yaml``, random weights: the cost of a plan
  does not depend on them) with the shipped backbone.

Frames are synthetic 224 x 320 images (the compute per frame does not depend on the content). Each cell is
the median over ``deploy_frames`` frames after ``deploy_warmup`` frames; cells run in an interleaved order
(rounds over all cells) so that drift on a shared machine spreads over all of them. Each cell also records the
process's CPU time a frame (``cpu_ms``): on one thread the frame's cost without the turns other processes take on
the core, the better estimate of an idle machine's latency when the machine is shared.

    python recipes/bench.py section=deploy out=bench_deploy.json
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml

__all__ = ["measure", "table"]

STAGES = ("preprocess", "backbone", "plan")


def _frames(n: int, seed: int = 0) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:224, 0:320]
    base = np.stack([xx * 255 / 320, yy * 255 / 224, np.full_like(xx, 90.0)], -1)
    return [np.clip(base + rng.normal(0, 20, base.shape), 0, 255).astype(np.uint8) for _ in range(n)]


def _paper_checkpoint(folder: Path) -> Path:
    from lecrop_torchrl.paths import AGENT_CONFIGS
    from lecrop_torchrl.perception.observation import OBSERVATION_SIZE
    from lecrop_torchrl.world_model import AgentConfig, TdMpc2Agent, save_checkpoint

    spec = yaml.safe_load((AGENT_CONFIGS / "paper.yaml").read_text())
    cfg = AgentConfig.from_dict(spec, where="recipes/config/agent/paper.yaml")
    torch.manual_seed(0)
    agent = TdMpc2Agent(cfg, OBSERVATION_SIZE, 2)
    with torch.no_grad():  # the reward / Q heads start at zero: give them weights so every decode is exercised
        for p in agent.parameters():
            if p.dim() == 2 and not p.abs().sum():
                p.normal_(0, 0.02)
    return save_checkpoint(folder / "paper_agent.pt", agent)


def measure(options: dict[str, Any]) -> dict[str, Any]:
    """Median per-stage latency (ms) and rate (Hz) for every (config, runtime, threads) cell."""
    from lecrop_torchrl.deploy import Controller
    from lecrop_torchrl.deploy.export import export_onnx
    from lecrop_torchrl.paths import AGENT_CHECKPOINT, BACKBONE_DIR

    n = int(options.get("deploy_frames", 30))
    warmup = int(options.get("deploy_warmup", 5))
    threads = [int(t) for t in options.get("deploy_threads", [1, 2])]
    runtimes = list(options.get("deploy_runtimes", ["torch", "onnx"]))
    configs = list(options.get("deploy_configs", ["shipped", "paper"]))
    frames = _frames(n + warmup)
    before = torch.get_num_threads()
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="bench_deploy_") as tmp:
        tmp = Path(tmp)
        agents = {"shipped": AGENT_CHECKPOINT}
        if "paper" in configs:
            agents["paper"] = _paper_checkpoint(tmp)
        onnx_dirs = {c: export_onnx(tmp / f"onnx_{c}", backbone=BACKBONE_DIR, agent=agents[c]).parent
                     for c in configs} if {"onnx", "onnx_loop"} & set(runtimes) else {}
        cells = [(c, r, t) for c in configs for r in runtimes for t in threads]
        controllers = {cell: Controller(BACKBONE_DIR, agents[cell[0]], runtime=cell[1].removesuffix("_loop"),
                                        onnx_dir=onnx_dirs.get(cell[0]), seed=0, threads=cell[2],
                                        plan_graph=cell[1] != "onnx_loop") for cell in cells}
        samples: dict[tuple, list[list[float]]] = {cell: [] for cell in cells}
        for i, frame in enumerate(frames):  # rounds: one frame per cell in turn
            for cell in cells:
                torch.set_num_threads(cell[2])
                cpu = time.process_time()
                step = controllers[cell].step(frame)
                cpu = time.process_time() - cpu
                if i >= warmup:
                    samples[cell].append([step.timings[k] for k in STAGES] + [cpu])
        params = {c: sum(p.numel() for p in controllers[next(x for x in cells if x[0] == c)].planner.parameters())
                  for c in configs}
    torch.set_num_threads(before)
    rows = []
    for (config, runtime, t), values in samples.items():
        values = np.array(values) * 1e3
        ms = np.median(values[:, :-1], axis=0)
        total = float(np.median(values[:, :-1].sum(1)))
        # the process's CPU time a frame: on one thread, what the frame costs without other processes taking turns
        # on the core (the wall time then includes their turns)
        rows.append({"config": config, "runtime": runtime, "threads": t,
                     **{k: round(float(v), 2) for k, v in zip(STAGES, ms, strict=True)},
                     "total_ms": round(total, 2), "hz": round(1e3 / total, 1),
                     "cpu_ms": round(float(np.median(values[:, -1])), 2)})
    # the 1-minute load average around the run: on a shared machine other processes' load shows here
    load = [round(load_before, 2), round(os.getloadavg()[0], 2)]
    return {"frames": n, "warmup": warmup, "cpu": _cpu_model(), "cpus": os.cpu_count(), "load_average": load,
            "agent_parameters": params, "rows": rows}


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            return next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), "unknown")
    except OSError:
        return "unknown"


def table(results: dict[str, Any]) -> str:
    """The cells as a fixed-width table (median ms per stage, total, Hz)."""
    load = results.get("load_average", ["?", "?"])
    lines = [f"deploy: Controller.step at batch 1, median of {results['frames']} frames, CPU {results['cpu']} "
             f"({results.get('cpus', '?')} cores; 1-min load average {load[0]} before, {load[1]} after)",
             f"{'config':<8} {'runtime':<9} {'thr':>3} {'preproc':>8} {'backbone':>9} {'plan':>8} {'total':>8} {'Hz':>6} "
             f"{'cpu ms':>7}"]
    for r in results["rows"]:
        lines.append(f"{r['config']:<8} {r['runtime']:<9} {r['threads']:>3} {r['preprocess']:>8.1f} "
                     f"{r['backbone']:>9.1f} {r['plan']:>8.1f} {r['total_ms']:>8.1f} {r['hz']:>6.1f} "
                     f"{r.get('cpu_ms', float('nan')):>7.1f}")
    return "\n".join(lines)
