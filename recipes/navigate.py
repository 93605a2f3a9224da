"""Drive runs of a scenario with a navigation method under the paper's field protocol.

    python recipes/navigate.py scenario=tasks/gap_row.yaml method=oracle runs=3 out=outputs/demo
    python recipes/navigate.py method=lecropfollow scenario=tasks/gap_row.yaml runs=3 rrd=outputs/demo/rollout.rrd

Methods: ``lecropfollow``, ``lecropfollow_h1``, ``lecropfollow_prior`` (the shipped agent,
``checkpoints/lecropfollow/agent.pt``; another with ``method_options.checkpoint=<path>``), ``oracle``,
``cfpp``, ``cfpp_sampling``, ``crow``. Writes ``<out>/summary.json`` (per-run collisions, max distance
without collision, distance, failures; mean collisions, success rate) and ``<out>/trajectory.png``,
optionally a rerun recording (``rrd=<path>``: camera, heatmaps, pose, imagined rollouts), and prints a table.
"""

from __future__ import annotations

import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import hydra  # noqa: E402
from omegaconf import DictConfig, OmegaConf  # noqa: E402
from tqdm import tqdm  # noqa: E402

from lecrop_torchrl.envs import load_scenario, make_env  # noqa: E402
from lecrop_torchrl.evaluation.field_protocol import run_field_protocol, summarize, write_json_atomic  # noqa: E402
from lecrop_torchrl.evaluation.methods import make_policy  # noqa: E402


def navigate(cfg: DictConfig) -> dict:
    import torch

    torch.set_num_threads(int(cfg.threads))
    scenario = load_scenario(cfg.scenario, **OmegaConf.to_container(cfg.overrides))
    policy, spec = make_policy(cfg.method, **OmegaConf.to_container(cfg.method_options))
    perception = cfg.perception or spec.perception
    recorder = None
    if cfg.rrd:
        from lecrop_torchrl.viz.rerun_log import RolloutRecorder

        recorder = RolloutRecorder(cfg.rrd)
    results, envs = [], []
    t0 = time.time()
    for i in tqdm(range(cfg.runs), desc=f"{cfg.method} on {scenario.name}", unit="run"):
        direction = -1 if (cfg.alternate_direction and i % 2) else 1
        lane = scenario.lanes[i % len(scenario.lanes)]
        env = make_env(scenario, perception=perception, lidar=spec.lidar, seed=cfg.seed + i, lane=lane,
                       direction=direction, max_steps=None, pixels=recorder is not None and perception != "none")
        on_step = None
        if recorder is not None:
            recorder.start_run(i, env)
            on_step = recorder.log_step
        results.append(run_field_protocol(env, policy, max_steps=cfg.max_steps_per_run, on_step=on_step))
        envs.append(env)
    summary = summarize(results, method=cfg.method, scenario=scenario.name, scenario_file=str(cfg.scenario),
                        perception=perception, seed=cfg.seed, wall_time_s=round(time.time() - t0, 1),
                        method_options=OmegaConf.to_container(cfg.method_options))
    if hasattr(policy, "checkpoint"):
        summary["checkpoint"] = str(policy.checkpoint)
    out = write_json_atomic(summary, os.path.join(cfg.out, "summary.json"))
    if recorder is not None:
        print(f"wrote {recorder.close()}")
    if cfg.plot:
        _plot(scenario, envs, results, os.path.join(cfg.out, "trajectory.png"))
    _print_table(summary)
    print(f"wrote {out}")
    return summary


def _plot(scenario, envs, results, path):
    from lecrop_torchrl.viz.topdown import plot_topdown

    task = envs[0].base_env.task
    runs = []
    for i, (env, r) in enumerate(zip(envs, results, strict=True)):
        t = env.base_env.task
        fails = [(f["x"] if t.direction > 0 else scenario.row_length - f["x"], scenario.lane_center(t.lane))
                 for f in r.failures]
        runs.append((r.path, fails, f"run {i + 1} ({'fwd' if t.direction > 0 else 'rev'})"))
    plot_topdown(scenario, task.field, path, lane=task.lane, runs=runs)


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
