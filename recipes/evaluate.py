"""The paper's experiments in one command: runs in parallel (worker processes or Ray), then tables and figures.

    python recipes/evaluate.py experiment=all out_dir=outputs/eval
    python recipes/evaluate.py experiment=gap runs.gap=5 backend=ray workers=2
    python recipes/evaluate.py experiment=gap agent_checkpoint=outputs/train_agent/<run>/best.pt out_dir=outputs/eval_run

Writes ``<out_dir>/report.md``, ``metrics.json``, CSV tables and PNG figures (see
``lecrop_torchrl.evaluation.report``). ``failures`` runs the field and gap experiments and classifies
every collision; ``all`` is field + harvested + gap (+ their failure modes).

Every finished run is written at once to ``<out_dir>/runs/`` (one JSON each); running the same command
again after an interruption re-uses them (``resume=false`` starts over). A run is re-used only for the
same weights (backbone, agent) as it read: new agent weights re-run the LeCropFollow runs and keep the
baselines'; ``report.md`` names the commits that ran the runs.
"""

from __future__ import annotations

import time
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from lecrop_torchrl.envs import load_scenario
from lecrop_torchrl.evaluation.experiments import EXPERIMENTS, cached_commits, jobs_for, run_jobs
from lecrop_torchrl.evaluation.report import write_outputs
from lecrop_torchrl.paths import ROOT
from lecrop_torchrl.provenance import git_commit, provenance

EXPANDS = {"all": ("field", "harvested", "gap"), "failures": ("field", "gap")}


def run_cache(cache: Path, *, resume: bool) -> Path:
    """``cache`` holding each finished run (keyed by job and the weights it reads); emptied unless ``resume``."""
    stale = [] if resume else list(cache.glob("*.json"))
    if stale:
        print(f"evaluate: resume=false: discarding {len(stale)} cached runs in {cache}")
        for p in stale:
            p.unlink()
    cache.mkdir(parents=True, exist_ok=True)
    return cache


def run_experiments(cfg: DictConfig) -> dict:
    experiments = EXPANDS.get(cfg.experiment, (cfg.experiment,))
    for e in experiments:
        if e not in EXPERIMENTS:
            raise SystemExit(f"evaluate: experiment={cfg.experiment!r}: expected field, harvested, gap, failures or all")
    overrides = OmegaConf.to_container(cfg.overrides)
    methods = OmegaConf.to_container(cfg.methods)
    agent = cfg.get("agent_checkpoint")
    if agent is not None and not Path(agent).is_file():
        raise SystemExit(f"evaluate: agent_checkpoint={agent}: no such checkpoint file")
    jobs = []
    for e in experiments:
        jobs += jobs_for(e, root=str(ROOT), runs=int(cfg.runs[EXPERIMENTS[e][2]]), seed=int(cfg.seed),
                         overrides=overrides, methods=methods.get(e), perception=cfg.perception,
                         max_steps=int(cfg.max_steps_per_run), agent=agent,
                         agent_options=OmegaConf.to_container(cfg.agent_options), backbone=cfg.backbone)
    commit = git_commit(short=True)  # the code that runs the jobs, read before a long run's later commits
    t0 = time.time()
    cache = run_cache(Path(cfg.out_dir) / "runs", resume=bool(cfg.resume))
    records = run_jobs(jobs, backend=cfg.backend, workers=int(cfg.workers), ray_address=cfg.ray_address,
                       cache_dir=cache, commit=commit)
    gap_scn = load_scenario(ROOT / EXPERIMENTS["gap"][0][0], **overrides)  # both stages: one row
    gap = (gap_scn.gaps[0].start, gap_scn.gaps[0].end) if gap_scn.gaps else None
    timed = [r["compute_s"] for r in records if "compute_s" in r]
    meta = {"commit": commit, "seed": int(cfg.seed), "backend": cfg.backend, "workers": int(cfg.workers),
            "wall_s": time.time() - t0, "config": OmegaConf.to_container(cfg),
            "compute_s": {"runs_timed": len(timed), "sum": round(sum(timed), 1)},
            "run_commits": cached_commits(cache, jobs),
            "provenance": provenance(cfg, overrides=overrides, seeds=sorted({job.seed for job in jobs}))}
    metrics = write_outputs(records, cfg.out_dir, meta=meta, gap=gap if "gap" in experiments else None)
    print(f"{len(records)} runs in {meta['wall_s'] / 60:.1f} min; wrote {Path(cfg.out_dir) / 'report.md'}")
    return metrics


@hydra.main(config_path="config", config_name="evaluate", version_base="1.3")
def main(cfg: DictConfig) -> None:
    run_experiments(cfg)


if __name__ == "__main__":
    main()
