"""Drive runs of a scenario with a navigation method under the paper's field protocol.

    python recipes/navigate.py scenario=tasks/gap_row.yaml method=oracle runs=3 out=outputs/demo
    python recipes/navigate.py method=lecropfollow scenario=tasks/gap_row.yaml runs=3 rrd=outputs/demo/rollout.rrd

Methods: ``lecropfollow``, ``lecropfollow_h1``, ``lecropfollow_prior`` (the shipped agent,
``checkpoints/lecropfollow/agent.pt``; another with ``+method_options.checkpoint=<path>``), ``oracle``,
``cfpp``, ``cfpp_sampling``, ``crow``. Writes ``<out>/summary.json`` (per-run collisions, max distance
without collision, distance, failures; mean collisions, success rate) and ``<out>/trajectory.png``,
optionally a rerun recording (``rrd=<path>``: camera, heatmaps, pose, imagined rollouts) and a ROS 2 bag of
the first run (``bag=<dir>``: camera, odometry, commands; replay it with ``recipes/replay_bag.py``), and prints a
table.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from lecrop_torchrl.envs import load_scenario, make_env
from lecrop_torchrl.evaluation.experiments import Job, run_jobs
from lecrop_torchrl.evaluation.field_protocol import RunResult, summarize
from lecrop_torchrl.evaluation.methods import METHODS
from lecrop_torchrl.io import write_json_atomic
from lecrop_torchrl.paths import AGENT_CHECKPOINT
from lecrop_torchrl.planning.lecropfollow import DEFAULT_CHOICE
from lecrop_torchrl.provenance import provenance
from lecrop_torchrl.viz.rerun_log import merge_runs


def navigate(cfg: DictConfig) -> dict:
    """Drive ``cfg.runs`` runs (``cfg.workers`` at once), write the summary, plot and recording; returns the summary."""
    overrides = OmegaConf.to_container(cfg.overrides)
    scenario = load_scenario(cfg.scenario, **overrides)
    if cfg.method not in METHODS:
        raise ValueError(f"unknown method {cfg.method!r}; available: {sorted(METHODS)}")
    perception = cfg.perception or METHODS[cfg.method].perception
    workers = int(cfg.workers)
    if workers < 1:
        raise ValueError(f"workers={workers}: expected at least 1")
    parts = [None] * cfg.runs
    if cfg.rrd:
        rrd = Path(cfg.rrd)
        parts = [str(rrd.with_name(f".{rrd.name}.run{i}.rrd")) for i in range(cfg.runs)]
    options = OmegaConf.to_container(cfg.method_options)
    agent = options.pop("checkpoint", None) if cfg.method.startswith("lecropfollow") else None  # Job.agent's field
    options = tuple(sorted(options.items()))
    jobs = [Job("navigate", cfg.method, str(cfg.scenario), i, cfg.seed + i, scenario.lanes[i % len(scenario.lanes)],
                -1 if (cfg.alternate_direction and i % 2) else 1, tuple(sorted(overrides.items())), perception,
                int(cfg.max_steps_per_run), agent, options=options, rrd=parts[i], threads=int(cfg.threads),
                backbone=cfg.backbone)
            for i in range(cfg.runs)]
    t0 = time.time()
    try:
        records = run_jobs(jobs, backend="serial" if workers == 1 else "process", workers=min(workers, cfg.runs))
        if cfg.rrd:
            print(f"wrote {merge_runs(parts, cfg.rrd)}")
    finally:
        for part in parts:
            if part is not None:
                Path(part).unlink(missing_ok=True)
    results = [RunResult.from_record(r) for r in records]
    summary = summarize(results, method=cfg.method, scenario=scenario.name, scenario_file=str(cfg.scenario),
                        perception=perception, seed=cfg.seed, wall_time_s=round(time.time() - t0, 1),
                        workers=workers, method_options=OmegaConf.to_container(cfg.method_options))
    if cfg.method.startswith("lecropfollow"):
        summary["checkpoint"] = str(agent or AGENT_CHECKPOINT)
        summary["choice"] = dict(options).get("choice", DEFAULT_CHOICE)  # the elite rule the runs executed
    # what made it: commit, the resolved config, the scenario overrides on top of the task file, the run seeds
    summary["provenance"] = provenance(cfg, overrides=overrides, seeds=[job.seed for job in jobs])
    out = write_json_atomic(summary, os.path.join(cfg.out, "summary.json"))
    if cfg.bag:
        _record_bag(jobs[0], cfg.bag)
    if cfg.plot:
        _plot(scenario, jobs[0], results, os.path.join(cfg.out, "trajectory.png"))
    _print_table(summary)
    print(f"wrote {out}")
    return summary


def _record_bag(job: Job, path: str) -> None:
    """The first run driven again with the camera on, as a ROS 2 bag (camera, odometry, commands)."""
    from lecrop_torchrl.deploy.bag import SimRunBag
    from lecrop_torchrl.evaluation.recording import drive_recorded

    with SimRunBag(path) as bag:
        drive_recorded(job, bag.add)
    print(f"wrote {path} ({bag.steps} steps: /camera/image_raw, /odom, /cmd_vel)")


def _plot(scenario, first: Job, results, path):
    """Top-down paths over the field of the first run (rebuilt from its seed: the field is drawn at reset)."""
    from lecrop_torchrl.viz.topdown import plot_topdown

    env = make_env(scenario, perception="none", seed=first.seed, lane=first.lane, direction=first.direction,
                   max_steps=None)
    env.reset()
    field = env.base_env.task.field
    env.close()
    runs = []
    for i, r in enumerate(results):
        fails = [(f["x"] if r.direction > 0 else scenario.row_length - f["x"], scenario.lane_center(r.lane))
                 for f in r.failures]
        runs.append((r.path, fails, f"run {i + 1} ({'fwd' if r.direction > 0 else 'rev'})"))
    plot_topdown(scenario, field, path, lane=first.lane, runs=runs)


def _print_table(summary: dict):
    print(f"\n{summary['method']} on {summary['scenario']} ({summary['num_runs']} runs)")
    print(f"{'run':>4} {'dir':>4} {'lane':>4} {'collisions':>10} {'max clear [m]':>14} {'distance [m]':>13}  failures")
    for i, r in enumerate(summary["runs"]):
        fails = ", ".join(f"{f['kind']}@{f['x']:.1f}" for f in r["failures"]) or "-"
        print(f"{i + 1:>4} {'fwd' if r['direction'] > 0 else 'rev':>4} {r['lane']:>4} {r['collisions']:>10} "
              f"{r['max_dist_without_collision']:>14.1f} {r['distance']:>13.1f}  {fails}")
    print(f"mean collisions {summary['mean_collisions']:.2f} +- {summary['std_collisions']:.2f}, "
          f"success rate {summary['success_rate']:.1%}")


@hydra.main(config_path="config", config_name="navigate", version_base="1.3")
def main(cfg: DictConfig) -> None:
    navigate(cfg)


if __name__ == "__main__":
    main()
