"""Closed-loop recovery from a heading kick (``recipes/probe_recovery.py``): the runs, their summaries, what the
argmax keypoint geometry reads against the truth, and the plot.
"""


from __future__ import annotations

import dataclasses
import itertools
import math
import os
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from lecrop_torchrl.envs.crop_row import COLLISION_KINDS
from lecrop_torchrl.evaluation.experiments import map_processes, policy_for
from lecrop_torchrl.evaluation.methods import METHODS, start_run
from lecrop_torchrl.geometry.keypoints import pose_from_keypoints
from lecrop_torchrl.perception.analytic import heatmap_argmax, spatial_entropy


@dataclasses.dataclass(frozen=True)
class Run:
    """One recovery run (picklable: runs go to worker processes)."""

    scenario: str  # YAML path
    overrides: tuple
    method: str
    seed: int
    direction: int
    kick_deg: float
    spawn_at: float
    kick_at: float
    follow: float
    max_steps: int
    threads: int


#: trace columns after the distance from the kick: the true pose, the share of the near rows' plants present in view
#: (the lesser of the two lane rows', 0.3-3 m ahead: ``("info", "visibility")``), then what the heatmap's argmaxes say
#: (NaN without a heatmap)
TRACE = ("offset_m", "heading_deg", "near_rows_present", "argmax_offset_m", "argmax_heading_deg", "entropy_left",
         "entropy_right")

#: :func:`readings` regions by ``near_rows_present``: both near rows in view, both (nearly) gone, in between
REGIONS = {"rows": (0.3, 1.0), "partial": (0.1, 0.3), "none": (0.0, 0.1)}


def _heatmap_says(td, row_spacing: float) -> tuple[float, float, float, float]:
    """The pose CF++'s keypoint geometry reads from the heatmap's argmaxes, and the row channels' entropies."""
    if "heatmap" not in td.keys():
        return (math.nan,) * 4
    heat = td["heatmap"].numpy().astype(np.float64)
    heading, offset = pose_from_keypoints(heatmap_argmax(heat), row_spacing)
    entropy = spatial_entropy(heat[None])[0]
    return offset, math.degrees(heading), float(entropy[1]), float(entropy[2])


def run_one(run: Run) -> dict:
    """Drive ``run``; returns its outcome and its per-step trace (distance from the kick, then :data:`TRACE`)."""
    os.environ.setdefault("LP_NUM_THREADS", str(run.threads))
    import torch
    from torchrl.envs.utils import step_mdp

    from lecrop_torchrl.envs import load_scenario, make_env

    torch.set_num_threads(run.threads)
    policy = policy_for(run.method)[0]
    torch.manual_seed(run.seed)
    np.random.seed(run.seed % 2**32)
    start_run(policy, run.seed)
    scenario = load_scenario(run.scenario, **dict(run.overrides))
    env = make_env(scenario, perception=METHODS[run.method].perception, seed=run.seed, direction=run.direction,
                   max_steps=None)
    td = env.reset(spawn_x=run.spawn_at)
    kick_x, outcome, trace = None, "passed", []
    with torch.no_grad():
        for _ in range(run.max_steps):
            td = env.step(policy(td))
            nxt = td["next"]
            along = float(nxt["info", "x_along_row"])
            trace.append((along, float(nxt["info", "offset"]), math.degrees(float(nxt["info", "heading_error"])),
                          float(nxt["info", "visibility"][1:].min()), *_heatmap_says(nxt, scenario.row_spacing)))
            if bool(nxt["terminated"]):
                kind = COLLISION_KINDS[int(nxt["info", "collision_kind"])]
                outcome = kind if kick_x is not None else f"before_kick:{kind}"
                break
            if bool(nxt["done"]) or (kick_x is not None and along - kick_x >= run.follow):
                break
            if kick_x is None and along >= run.kick_at:
                env.base_env.physics.turn_robot(math.radians(run.kick_deg))
                kick_x = along
            td = step_mdp(td)
        else:
            outcome = "timeout"
    env.close()
    ref = run.kick_at if kick_x is None else kick_x
    trace = np.array(trace)
    after = trace[trace[:, 0] > ref] if len(trace) else trace
    blind = trace[trace[:, 3] < REGIONS["none"][1]] if len(trace) else trace  # steps with the near rows gone
    return {**dataclasses.asdict(run), "overrides": dict(run.overrides), "stage": scenario.stage,
            "scenario_name": scenario.name, "outcome": outcome,
            "distance_after_kick_m": round(float(trace[-1, 0] - ref), 3) if kick_x is not None else None,
            "peak_abs_offset_m": round(float(np.abs(after[:, 1]).max()), 4) if len(after) else None,
            "final_offset_m": round(float(trace[-1, 1]), 4), "final_heading_deg": round(float(trace[-1, 2]), 2),
            "mean_abs_heading_no_rows_deg": round(float(np.abs(blind[:, 2]).mean()), 2) if len(blind) else None,
            "trace_columns": ["from_kick_m", *TRACE],
            "trace": [[None if math.isnan(v) else v for v in row]  # JSON has no NaN
                      for row in np.round(np.column_stack([trace[:, 0] - ref, trace[:, 1:]]), 4).tolist()]}


def runs_for(cfg: DictConfig) -> list[Run]:
    """The runs of ``cfg``, with its settings checked."""
    methods = list(cfg.methods)
    for m in methods:
        if m not in METHODS:
            raise SystemExit(f"probe_recovery: unknown method {m!r}; available: {sorted(METHODS)}")
    if not 0.0 <= float(cfg.spawn_at) < float(cfg.kick_at):
        raise SystemExit(f"probe_recovery: need 0 <= spawn_at < kick_at, got {cfg.spawn_at} and {cfg.kick_at}")
    if float(cfg.follow) <= 0:
        raise SystemExit(f"probe_recovery: follow={cfg.follow}: expected a positive distance (m)")
    overrides = tuple(sorted(OmegaConf.to_container(cfg.overrides).items()))
    return [Run(str(path), overrides, m, int(seed), int(d), float(k), float(cfg.spawn_at), float(cfg.kick_at),
                float(cfg.follow), int(cfg.max_steps), int(cfg.threads))
            for path, m, seed, d, k in itertools.product(cfg.scenarios, methods, cfg.seeds, cfg.directions, cfg.kicks)]


def run_all(runs: list[Run], workers: int) -> list[dict]:
    """``runs`` in order, on ``workers`` processes (spawned: each builds its own renderer)."""
    results: list[dict | None] = [None] * len(runs)
    with tqdm(total=len(runs), desc=f"{len(runs)} recovery runs x{workers}", unit="run") as bar:
        for i, result in map_processes(run_one, runs, workers):
            results[i] = result
            bar.update()
    return results


def summarize(results: list[dict]) -> list[dict]:
    """Per (scenario, method, kick): runs, passed (no collision before or after the kick), mean peak |offset|."""
    out = []
    for key in dict.fromkeys((r["scenario_name"], r["method"], r["kick_deg"]) for r in results):
        sel = [r for r in results if (r["scenario_name"], r["method"], r["kick_deg"]) == key]
        peaks = [r["peak_abs_offset_m"] for r in sel if r["peak_abs_offset_m"] is not None]
        out.append({"scenario": key[0], "method": key[1], "kick_deg": key[2], "runs": len(sel),
                    "passed": sum(r["outcome"] == "passed" for r in sel),
                    "failed_before_kick": sum(r["outcome"].startswith("before_kick") for r in sel),
                    "mean_peak_abs_offset_m": round(float(np.mean(peaks)), 4) if peaks else None})
    return out


def readings(results: list[dict]) -> list[dict]:
    """What the argmax keypoint geometry reads against the truth, per (scenario, method, :data:`REGIONS` region).

    Least squares over every step of every run: ``read offset = a + b · offset + c · heading`` and
    ``read heading = a' + b' · offset + c' · heading`` (m, rad). With the rows in view b and c' are near 1; where b is
    near 0 and c is not, the geometry turns a heading error into a false offset.
    """
    out = []
    for key in dict.fromkeys((r["scenario_name"], r["method"]) for r in results):
        traces = [np.array(r["trace"], dtype=float) for r in results if (r["scenario_name"], r["method"]) == key]
        steps = np.concatenate(traces)
        if np.isnan(steps[:, 4]).all():
            continue  # no heatmap (the oracle)
        present = steps[:, 3]
        for region, (lo, hi) in REGIONS.items():
            sel = steps[(present >= lo) & ((present < hi) | (hi >= 1.0))]
            sel = sel[~np.isnan(sel[:, 4])]
            if len(sel) < 3:
                continue
            design = np.column_stack([np.ones(len(sel)), sel[:, 1], np.radians(sel[:, 2])])
            (a, b, c), *_ = np.linalg.lstsq(design, sel[:, 4], rcond=None)
            (a2, b2, c2), *_ = np.linalg.lstsq(design, np.radians(sel[:, 5]), rcond=None)
            out.append({"scenario": key[0], "method": key[1], "near_rows": region, "steps": len(sel),
                        "offset_sd_m": round(float(sel[:, 1].std()), 4),  # the fit means little where these are small
                        "heading_sd_deg": round(float(sel[:, 2].std()), 2),
                        "offset_read_const_m": round(a, 4), "offset_read_per_offset": round(b, 3),
                        "offset_read_per_heading_m_per_rad": round(c, 3), "heading_read_const_rad": round(a2, 4),
                        "heading_read_per_offset_rad_per_m": round(b2, 3), "heading_read_per_heading": round(c2, 3)})
    return out


def plot(results: list[dict], path: Path) -> None:
    """Offset against the distance from the kick: each run thin, one colour per kick, one panel per scenario/method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenarios = list(dict.fromkeys(r["scenario_name"] for r in results))
    methods = list(dict.fromkeys(r["method"] for r in results))
    kicks = sorted({r["kick_deg"] for r in results})
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    fig, axes = plt.subplots(len(methods), len(scenarios), figsize=(4.6 * len(scenarios), 2.6 * len(methods)),
                             squeeze=False, sharex=True, sharey=True)
    for (i, method), (j, scenario) in itertools.product(enumerate(methods), enumerate(scenarios)):
        ax = axes[i, j]
        sel = [r for r in results if r["method"] == method and r["scenario_name"] == scenario]
        for r in sel:
            t = np.array(r["trace"], dtype=float)
            c = colors[kicks.index(r["kick_deg"]) % len(colors)]
            ax.plot(t[:, 0], t[:, 1], color=c, lw=0.8, alpha=0.7)
            if r["outcome"] != "passed":
                ax.plot(t[-1, 0], t[-1, 1], "x", color=c, ms=5)
        passed = sum(r["outcome"] == "passed" for r in sel)
        ax.set_title(f"{method} - {scenario}: {passed}/{len(sel)} passed", fontsize=9)
        ax.axvline(0, color="k", lw=0.5)
        for edge in (-0.375, 0.375):
            ax.axhline(edge, color="0.5", lw=0.5, ls=":")
        if j == 0:
            ax.set_ylabel("offset [m] (+ left)")
        if i == len(methods) - 1:
            ax.set_xlabel("distance from the kick [m]")
    handles = [plt.Line2D([], [], color=colors[k % len(colors)], label=f"kick {kick:+g} deg")
               for k, kick in enumerate(kicks)]
    axes[0, -1].legend(handles=handles, fontsize=7, loc="upper right")
    fig.suptitle("heading-kick recovery (x: collision, dotted: lane edges)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
