"""The shipped LeCropFollow agent from nothing: analytic pre-training, backbone fine-tuning, ship.

    python recipes/train_lecropfollow.py [seed=1] [ship_to=null]
    python recipes/train_lecropfollow.py <the same overrides> resume=true    # go on from <out>/checkpoint.pt

Runs the training loop (:mod:`lecrop_torchrl.training.loop`) twice on ``recipes/config/lecropfollow.yaml`` (the cylinder world
only): phase 1 on analytic heatmaps, phase 2 resumed on the frozen backbone's heatmaps with
``keep_best=true``; then :func:`~lecrop_torchrl.training.shipping.ship_agent` writes ``phase 2``'s best weights and the manifest to
``ship_to``. ``resume=true`` goes on from the run's checkpoint in whichever phase it was taken
(:func:`~lecrop_torchrl.training.phases.resume_plan`): a killed phase resumes exactly, a finished phase 1 starts
phase 2. Why two phases: in our runs the agent drove whole 500-step training episodes after 400 steps
on analytic heatmaps (eval return 198 +- 8) but not after 3-5 k steps trained on the backbone from scratch
(25-40); see ``docs/agent.md`` and ``docs/results/lecropfollow_training/``.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import torch
from hydra import compose, initialize_config_dir
from omegaconf import DictConfig, OmegaConf

from lecrop_torchrl.training import train_agent
from lecrop_torchrl.training.phases import resume_plan
from lecrop_torchrl.training.shipping import ship_agent

CONFIG = Path(__file__).resolve().parent / "config"


def _phase(overrides: list[str]) -> dict:
    with initialize_config_dir(config_dir=str(CONFIG), version_base="1.3"):
        return OmegaConf.to_container(compose("lecropfollow", overrides=overrides), resolve=True)


def _common(cfg: DictConfig) -> list[str]:
    return [f"seed={cfg.seed}", f"out={cfg.out}", f"threads={cfg.threads}", *cfg.get("overrides", [])]


def _finetune(cfg: DictConfig, pretrain_steps: int, resume_buffer: bool = False) -> list[str]:
    """Phase 2's overrides: resumed from the run's checkpoint; with phase 1's, without the buffer it may hold.
    Its keep_best window is the whole phase (every evaluation after phase 1), however often it was resumed."""
    return [*cfg.finetune, f"resume={Path(cfg.out) / 'checkpoint.pt'}", f"resume_buffer={str(resume_buffer).lower()}",
            f"keep_best_since={pretrain_steps}"]


def train_lecropfollow(cfg: DictConfig) -> dict:
    common = _common(cfg)
    t0 = time.time()
    ckpt = Path(cfg.out) / "checkpoint.pt"
    pretrain_steps = int(_phase(common + list(cfg.pretrain))["steps"])
    if cfg.get("resume"):  # go on from the run's checkpoint, in whichever phase it was taken
        plan = resume_plan(ckpt, pretrain_steps, int(_phase(common + list(cfg.finetune))["steps"]))
        todo = [k for k in ("phase1", "phase2") if plan[k] is not None]
        print(f"train_lecropfollow: resume=true, {ckpt} at agent step {plan['at']}: running {todo or 'nothing'}")
    else:
        plan = {"phase1": {"resume": None}, "phase2": {"resume_buffer": False}}
    carried = None
    if plan["phase1"] is not None:
        resume1 = [f"resume={plan['phase1']['resume']}"] if plan["phase1"]["resume"] else []
        phase1 = train_agent(_phase(common + list(cfg.pretrain) + resume1))
        # carry_buffer: phase 2 goes on filling phase 1's buffer, handed over in memory (analytic transitions
        # beside the backbone ones), instead of starting empty; without it phase 1's buffer is freed here, before
        # phase 2 allocates its own. Phase 1's checkpoint may hold its buffer too (save_buffer=true, for an exact
        # resume of phase 1 itself): phase 2 never loads it from there (resume_buffer=false).
        carried = phase1["buffer"] if cfg.get("carry_buffer", False) else None
        del phase1
    elif cfg.get("carry_buffer", False) and plan["phase2"] is not None:
        plan["phase2"]["resume_buffer"] = True  # phase 1 ended before: its buffer is in its checkpoint, if saved
    if plan["phase2"] is not None:
        summary = train_agent(_phase(common + _finetune(cfg, pretrain_steps, plan["phase2"]["resume_buffer"])), buffer=carried)
    else:
        summary = {"evals": torch.load(ckpt, weights_only=False, mmap=True)["extra"].get("evals", [])}
    out = {"wall_s": round(time.time() - t0, 1), "evals": summary["evals"], "out": cfg.out}
    if cfg.ship_to:
        manifest = ship_agent(Path(cfg.out), Path(cfg.ship_to), [], "best.pt")
        out["shipped"] = {k: manifest[k] for k in ("weights", "env_steps", "wall_clock_s", "commit")}
    print(json.dumps(out, indent=1))
    return out


def main(argv: list[str] | None = None) -> None:
    """``key=value`` overrides of ``recipes/config/train_lecropfollow.yaml`` (hydra's compose API: the two
    phases compose ``lecropfollow.yaml`` themselves, which ``@hydra.main`` would not allow).

    ``--cfg job`` (as for the hydra recipes) prints the configuration and both phases' resolved training
    configurations, and trains nothing.
    """
    args = list(sys.argv[1:] if argv is None else argv)
    dry = "--cfg" in args
    if dry:
        at = args.index("--cfg")
        del args[at:at + 2]
    with initialize_config_dir(config_dir=str(CONFIG), version_base="1.3"):
        cfg = compose("train_lecropfollow", overrides=args)
    if dry:
        pretrain = _phase(_common(cfg) + list(cfg.pretrain))
        phases = {"pretrain": pretrain, "finetune": _phase(_common(cfg) + _finetune(cfg, int(pretrain["steps"])))}
        print(OmegaConf.to_yaml({"train_lecropfollow": OmegaConf.to_container(cfg, resolve=True), **phases}))
        return
    train_lecropfollow(cfg)


if __name__ == "__main__":
    main()
