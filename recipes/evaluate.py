"""The paper's experiments in one command: runs in parallel (worker processes or Ray), then tables and figures.

    python recipes/evaluate.py experiment=all out_dir=outputs/eval
    python recipes/evaluate.py experiment=gap runs.gap=5 backend=ray workers=2

Writes ``<out_dir>/report.md``, ``metrics.json``, CSV tables and PNG figures (see
``lecrop_torchrl.evaluation.report``). ``failures`` runs the field and gap experiments and classifies
every collision; ``all`` is field + harvested + gap (+ their failure modes).
"""

from __future__ import annotations

import os
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import hydra  # noqa: E402
from omegaconf import DictConfig, OmegaConf  # noqa: E402
from provenance import git_commit  # noqa: E402

from lecrop_torchrl.envs import load_scenario  # noqa: E402
from lecrop_torchrl.evaluation.experiments import EXPERIMENTS, jobs_for, run_jobs  # noqa: E402
from lecrop_torchrl.evaluation.report import write_outputs  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
EXPANDS = {"all": ("field", "harvested", "gap"), "failures": ("field", "gap")}


def evaluate(cfg: DictConfig) -> dict:
    experiments = EXPANDS.get(cfg.experiment, (cfg.experiment,))
    for e in experiments:
        if e not in EXPERIMENTS:
            raise SystemExit(f"evaluate: experiment={cfg.experiment!r}: expected field, harvested, gap, failures or all")
    overrides = OmegaConf.to_container(cfg.overrides)
    methods = OmegaConf.to_container(cfg.methods)
    jobs = []
    for e in experiments:
        jobs += jobs_for(e, root=str(ROOT), runs=int(cfg.runs[EXPERIMENTS[e][2]]), seed=int(cfg.seed),
                         overrides=overrides, methods=methods.get(e), perception=cfg.perception)
    jobs = [j.__class__(**{**j.__dict__, "max_steps": int(cfg.max_steps_per_run)}) for j in jobs]
    t0 = time.time()
    records = run_jobs(jobs, backend=cfg.backend, workers=int(cfg.workers), ray_address=cfg.ray_address)
    gap_scn = load_scenario(ROOT / EXPERIMENTS["gap"][0], **overrides)
    gap = (gap_scn.gaps[0].start, gap_scn.gaps[0].end) if gap_scn.gaps else None
    meta = {"commit": git_commit(short=True), "seed": int(cfg.seed), "backend": cfg.backend, "workers": int(cfg.workers),
            "wall_s": time.time() - t0, "config": OmegaConf.to_container(cfg)}
    metrics = write_outputs(records, cfg.out_dir, meta=meta, gap=gap if "gap" in experiments else None)
    print(f"{len(records)} runs in {meta['wall_s'] / 60:.1f} min; wrote {Path(cfg.out_dir) / 'report.md'}")
    return metrics


@hydra.main(config_path="config", config_name="evaluate", version_base="1.3")
def main(cfg: DictConfig) -> None:
    evaluate(cfg)


if __name__ == "__main__":
    main()
