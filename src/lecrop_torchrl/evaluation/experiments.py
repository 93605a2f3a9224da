"""The paper's experiments as independent navigation jobs, run serially, on worker processes or on Ray.

A :class:`Job` is one traversal of one row by one method under the field protocol. Jobs carry their
own seed (env, torch and numpy RNG are re-seeded at the start of each, after the worker's policy is
built), so a job's result does not depend on which worker ran it or in which order: the same config
gives the same ``metrics.json``. ``recipes/navigate.py`` drives its runs as jobs too (``workers=``), each
recording its own ``.rrd`` part when asked (``Job.rrd``).

Backends: ``serial``; ``process`` (``concurrent.futures.ProcessPoolExecutor`` with the ``spawn`` start
method: MuJoCo's EGL context does not survive ``fork``); ``ray`` (Ray tasks, ``ray.init(address=...)``
for a cluster, a local one with ``num_cpus=workers`` otherwise). Each worker keeps the policies it
built (the backbone and the agent load once per worker, not once per run).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import json
import os
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from lecrop_torchrl.io import write_json_atomic

__all__ = ["EXPERIMENTS", "Job", "cached_commits", "job_perception", "job_weights", "jobs_for", "prepare_job", "run_job", "run_jobs"]

#: experiment -> (scenario files, methods, runs key); ``failures`` re-uses the field and gap runs. The gap runs
#: are pooled across the flowering and harvested stages, as in the paper (the same row in both looks).
EXPERIMENTS = {
    "field": (("tasks/field_flowering.yaml",), ("cfpp", "crow", "lecropfollow"), "field"),
    "harvested": (("tasks/field_harvested.yaml",), ("lecropfollow",), "harvested"),
    "gap": (("tasks/gap_row.yaml", "tasks/gap_row_harvested.yaml"),
            ("cfpp", "cfpp_sampling", "crow", "lecropfollow_prior", "lecropfollow_h1", "lecropfollow"), "gap"),
}


@dataclasses.dataclass(frozen=True)
class Job:
    """One run: ``method`` drives ``scenario`` (lane ``lane``, ``direction`` ±1) from ``seed``."""

    experiment: str
    method: str
    scenario: str
    index: int
    seed: int
    lane: int
    direction: int
    overrides: tuple[tuple[str, Any], ...] = ()
    perception: str | None = None
    max_steps: int = 20000
    agent: str | None = None  # agent checkpoint for the lecropfollow* methods (None: the shipped one)
    options: tuple[tuple[str, Any], ...] = ()  # further keyword options of the method's policy factory
    rrd: str | None = None  # record this run to a rerun file (one part for :func:`~lecrop_torchrl.viz.rerun_log.merge_runs`)
    threads: int = 1  # torch and Mesa (llvmpipe) threads
    backbone: str | None = None  # RowFollowNet weights for backbone perception (None: the shipped ones)


def jobs_for(experiment: str, *, root: str, runs: int, seed: int, overrides: dict[str, Any] | None = None,
             methods: Iterable[str] | None = None, perception: str | None = None,
             max_steps: int = 20000, agent: str | None = None,
             agent_options: dict[str, Any] | None = None, backbone: str | None = None,
             method_options: dict[str, dict[str, Any]] | None = None) -> list[Job]:
    """The jobs of one experiment: ``runs`` per method, alternating directions, cycling the scenario's lanes.

    With several scenario files (the gap's two stages), runs take them in turn by pairs (``F F H H F ...``), so
    that each file gets both directions; 15 gap runs are 8 flowering and 7 harvested.

    ``agent``: an agent checkpoint the ``lecropfollow*`` methods load instead of the shipped one;
    ``agent_options``: further options of their policy factory (e.g. ``{"choice": "mean"}``);
    ``method_options``: options of any method's policy factory by method name (e.g. ``{"crow": {"outer_rows":
    True}}``), over its package config.
    """
    from lecrop_torchrl.envs import load_scenario

    if experiment not in EXPERIMENTS:
        raise ValueError(f"experiment={experiment!r}: expected one of {sorted(EXPERIMENTS)}")
    scenario_files, default_methods, _ = EXPERIMENTS[experiment]
    paths = [os.path.join(root, f) for f in scenario_files]
    scenarios = [load_scenario(p, **(overrides or {})) for p in paths]
    ov = tuple(sorted((overrides or {}).items()))
    agent_opts = tuple(sorted((agent_options or {}).items()))
    out = []
    for method in methods or default_methods:
        learned = method.startswith("lecropfollow")
        opts = {**(dict(agent_opts) if learned else {}), **((method_options or {}).get(method) or {})}
        opts = tuple(sorted(opts.items()))
        for i in range(runs):
            k = (i // 2) % len(paths)
            out.append(Job(experiment, method, paths[k], i, seed + i, scenarios[k].lanes[i % len(scenarios[k].lanes)],
                           -1 if i % 2 else 1, ov, perception, int(max_steps),
                           agent if learned else None, opts, backbone=backbone))
    return out


_POLICIES: dict[str, tuple[Any, Any]] = {}


def policy_for(method: str, **options: Any):
    """``make_policy(method, **options)``, built once per process (the backbone and the agent load once)."""
    from lecrop_torchrl.evaluation.methods import make_policy

    key = json.dumps([method, options], sort_keys=True, default=str)
    if key not in _POLICIES:
        _POLICIES[key] = make_policy(method, **options)
    return _POLICIES[key]


def _policy(job: Job):
    """The job's policy and method spec (:func:`policy_for` its method and options)."""
    return policy_for(job.method, **{**dict(job.options), **({"checkpoint": job.agent} if job.agent else {})})


def map_processes(fn, items: list, workers: int):
    """``(index, fn(item))`` for every item: in this process and in order for ``workers`` <= 1, else as they finish
    on ``workers`` spawned processes (spawned, not forked: each builds its own renderer and networks). No pool is
    started for no items."""
    if workers <= 1:
        for i, item in enumerate(items):
            yield i, fn(item)
        return
    if not items:
        return
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
        futures = {pool.submit(fn, item): i for i, item in enumerate(items)}
        for fut in as_completed(futures):
            yield futures[fut], fut.result()


def prepare_job(job: Job, *, pixels: bool = False):
    """The job's seeded policy and its env: ``(policy, scenario, env)``; ``pixels`` also returns the camera frame."""
    # one core per run: Mesa's llvmpipe would otherwise start a render thread per CPU in every worker
    os.environ.setdefault("LP_NUM_THREADS", str(job.threads))
    import torch

    from lecrop_torchrl.envs import load_scenario, make_env
    from lecrop_torchrl.evaluation.methods import start_run

    torch.set_num_threads(job.threads)
    # seeded after the policy is built: building it (random init before the weights load) draws from the RNG,
    # and only a worker's first job builds it
    policy, spec = _policy(job)
    torch.manual_seed(job.seed)
    np.random.seed(job.seed % 2**32)
    start_run(policy, job.seed)  # the policy is built once per process: its state and noise restart with each job
    scenario = load_scenario(job.scenario, **dict(job.overrides))
    env = make_env(scenario, perception=job_perception(job), lidar=spec.lidar, seed=job.seed, lane=job.lane,
                   direction=job.direction, max_steps=None, pixels=pixels, backbone=job.backbone)
    return policy, scenario, env


def run_job(job: Job) -> dict[str, Any]:
    """Run one job in this process; returns the run record (JSON-ready) plus its path for plots."""
    from lecrop_torchrl.evaluation.field_protocol import run_field_protocol

    t0 = time.perf_counter()
    policy, scenario, env = prepare_job(job, pixels=job.rrd is not None and job_perception(job) != "none")
    with contextlib.ExitStack() as stack:
        on_step = None
        if job.rrd is not None:
            from lecrop_torchrl.viz.rerun_log import RolloutRecorder

            recorder = stack.enter_context(RolloutRecorder(job.rrd))
            recorder.start_run(job.index, env)
            on_step = recorder.log_step
        result = run_field_protocol(env, policy, max_steps=job.max_steps, on_step=on_step)
    record = result.to_json()
    record.update(experiment=job.experiment, method=job.method, index=job.index, seed=job.seed,
                  scenario=scenario.name, row_length=scenario.row_length)
    path = result.path if result.path is not None and len(result.path) else np.zeros((0, 2))
    record["path"] = path[:: max(1, len(path) // 400)].round(3).tolist()  # thinned, for the figures
    env.close()
    record["compute_s"] = round(time.perf_counter() - t0, 1)  # this run's wall-clock in its worker (not in metrics)
    return record


def _tqdm(total: int, desc: str):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="run", dynamic_ncols=True)


def _job_file(cache_dir: Path, job: Job) -> Path:
    return cache_dir / f"{job.experiment}-{job.method}-{job.index:02d}-s{job.seed}.json"


def job_perception(job: Job) -> str:
    """The perception ``job`` runs with: its own override, else its method's."""
    from lecrop_torchrl.evaluation.methods import METHODS

    return job.perception or METHODS[job.method].perception


def job_weights(job: Job) -> list[Path]:
    """The weight files ``job`` reads: the backbone's for backbone perception, the agent's for LeCropFollow."""
    from lecrop_torchrl.envs import load_scenario
    from lecrop_torchrl.paths import AGENT_CHECKPOINT, BACKBONE_DIR, ROOT

    if job.backbone:
        backbone = Path(job.backbone)
    else:  # the world's own backbone (the *_clean worlds name theirs), else the shipped one
        named = load_scenario(job.scenario, **dict(job.overrides)).backbone
        backbone = ROOT / named if named else BACKBONE_DIR
    backbone = backbone if backbone.is_dir() else backbone.parent
    files = sorted(backbone.glob("*.pt")) if job_perception(job) == "backbone" else []
    if job.method.startswith("lecropfollow"):
        files.append(Path(job.agent) if job.agent else AGENT_CHECKPOINT)
    return files


@functools.cache
def _file_sha256(path: Path, mtime_ns: int, size: int) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


#: the methods whose noise restarts with each run (``methods.start_run``); before, it ran on across a process's runs.
#: The key only keeps the runs stored before that change from being re-used, so a method added since needs no
#: entry here: no run of it was stored the old way.
NOISE_PER_RUN = ("crow", "cfpp_sampling")


def _run_options(job: Job) -> tuple[tuple[str, Any], ...]:
    """The policy options a run used, as its cache key names them.

    A LeCropFollow run's elite rule and CROW's ``outer_rows`` are spelt out even when the job leaves them to
    the policy's default, so a changed default never re-uses old runs; the values every run stored before the
    option existed used (TD-MPC2's draw, the lane's rows only) are left out, so those runs keep their keys.
    """
    options = dict(job.options)
    if job.method == "crow":
        # CROW's fallback to the next rows out is spelt out too; every run stored before the option existed fitted
        # the lane's rows only, so that value is left out and those runs keep their keys
        from lecrop_torchrl.baselines.common import load_config

        options.setdefault("outer_rows", bool(load_config("crow")["outer_rows"]))
        if not options["outer_rows"]:
            del options["outer_rows"]
    if job.method.startswith("lecropfollow"):
        from lecrop_torchrl.planning.lecropfollow import DEFAULT_CHOICE

        options.setdefault("choice", DEFAULT_CHOICE)
        if options["choice"] == "gumbel":
            del options["choice"]
    return tuple(sorted(options.items()))


def _job_key(job: Job) -> dict[str, Any]:
    """The job's fields, a digest of the weights it reads and one of the robot's dynamics: a run is re-used
    only for the same weights and robot, so a new agent re-runs the LeCropFollow jobs and keeps the baselines'
    runs, and a changed robot re-runs them all."""
    from lecrop_torchrl.envs.crop_row import dynamics_digest

    key = dataclasses.asdict(dataclasses.replace(job, options=_run_options(job)))
    for name, default in (("agent", None), ("options", ()), ("threads", 1), ("backbone", None)):
        if key[name] == default:
            del key[name]  # the defaults keep the keys of runs stored before these fields existed
    del key["rrd"]  # where a recording goes does not change the run
    if job.method in NOISE_PER_RUN:
        key["noise"] = "per_run"  # runs stored while the noise ran on across a process's runs are re-driven
    h = hashlib.sha256()
    for f in job_weights(job):
        st = f.stat() if f.is_file() else None
        h.update(f.name.encode() + (_file_sha256(f.resolve(), st.st_mtime_ns, st.st_size) if st else "missing").encode())
    key["weights"] = h.hexdigest()[:16]
    key["robot"] = dynamics_digest()
    return json.loads(json.dumps(key))  # tuples -> lists, as read back from JSON


def _cached(cache_dir: Path | None, job: Job) -> dict[str, Any] | None:
    """The stored record of ``job`` if ``cache_dir`` holds one written for exactly this job."""
    if cache_dir is None or job.rrd is not None:
        return None  # a job that records is always run: its recording is part of what it makes
    path = _job_file(cache_dir, job)
    try:
        stored = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return stored["record"] if stored.get("job") == _job_key(job) else None


def _store(cache_dir: Path | None, job: Job, record: dict[str, Any], commit: str | None) -> None:
    if cache_dir is None:
        return
    path = _job_file(cache_dir, job)
    write_json_atomic({"job": _job_key(job), "record": record, "commit": commit}, path, indent=None)


def cached_commits(cache_dir: str | os.PathLike, jobs: list[Job]) -> dict[str, int]:
    """How many of ``jobs``' cached runs each commit ran (``"unknown"`` for runs stored without one)."""
    counts: dict[str, int] = {}
    for job in jobs:
        try:
            commit = json.loads(_job_file(Path(cache_dir), job).read_text()).get("commit") or "unknown"
        except (OSError, ValueError):
            continue
        counts[commit] = counts.get(commit, 0) + 1
    return counts


def run_jobs(jobs: list[Job], *, backend: str = "process", workers: int = 2,
             ray_address: str | None = None, cache_dir: str | os.PathLike | None = None,
             commit: str | None = None) -> list[dict[str, Any]]:
    """Run ``jobs`` on ``backend``; results come back in job order.

    With ``cache_dir`` every finished run is written there at once (one JSON per job, atomically, with
    ``commit``, the code that ran it), and a job whose record is already there (same job fields, same
    weights: :func:`_job_key`) is not run again: an interrupted evaluation resumes where it stopped, and
    new agent weights re-run only the jobs that read them. :func:`cached_commits` says which code ran them.
    """
    if backend not in ("serial", "process", "ray"):
        raise ValueError(f"backend={backend!r}: expected serial, process or ray")
    cache = Path(cache_dir) if cache_dir is not None else None
    if cache is not None:
        cache.mkdir(parents=True, exist_ok=True)
    results: list[dict[str, Any] | None] = [_cached(cache, job) for job in jobs]
    todo = [i for i, r in enumerate(results) if r is None]
    reused = len(jobs) - len(todo)
    bar = _tqdm(len(jobs), f"{len(jobs)} runs on {backend} x{workers if backend != 'serial' else 1}"
                + (f" ({reused} from {cache})" if reused else ""))
    bar.update(reused)

    def finish(i: int, record: dict[str, Any]) -> None:
        results[i] = record
        _store(cache, jobs[i], record, commit)
        bar.update(1)

    try:
        if backend in ("serial", "process"):
            for k, record in map_processes(run_job, [jobs[i] for i in todo], 1 if backend == "serial" else workers):
                finish(todo[k], record)
        elif not todo:
            pass  # everything came from the cache: start no Ray
        else:
            import ray

            started = False
            if not ray.is_initialized():
                ray.init(address=ray_address, num_cpus=None if ray_address else workers,
                         include_dashboard=False, log_to_driver=False)
                started = True
            try:
                remote = ray.remote(num_cpus=1)(run_job)
                pending = {remote.remote(jobs[i]): i for i in todo}
                while pending:
                    done, _ = ray.wait(list(pending), num_returns=1)
                    for ref in done:
                        finish(pending.pop(ref), ray.get(ref))
            finally:
                if started:
                    ray.shutdown()
    finally:
        bar.close()
    return results  # type: ignore[return-value]
