"""Train the TD-MPC2 agent (world model + batched MPPI planner) on crop_row or a dm_control task.

Examples::

    python recipes/train_agent.py env=dmc task=cartpole-balance agent=cpu
    python recipes/train_agent.py env=crop_row env.scenario=tasks/training_world.yaml agent=paper
    python recipes/train_agent.py resume=outputs/train_agent/<run>/checkpoint.pt

Loop per agent step: collect one transition with the planner (``torchrl.collectors.Collector``,
random actions for the first ``agent.seed_steps``: uniform, or drifting with ``seed_drift > 0``) → hold it in the episode writer (whole
episodes go to the replay buffer) → every ``checkpoint_every`` env steps write
``checkpoint.pt`` atomically → updates (``agent.seed_steps`` pre-training updates once,
then ``utd`` per step) → periodic evaluation on ``eval_episodes`` envs planned in one batch.

A checkpoint is always taken *between* collection and update, so ``resume=`` first runs the
updates of the checkpointed step with the saved RNG, buffer, optimisers and target nets:
the next update is the one the uninterrupted run made. The episode in progress at the
checkpoint is dropped (the simulator state is not saved) and a fresh episode starts.
Where the policy/value learn from imagined latent rollouts ("Dyna-style"): see
``lecrop_torchrl.world_model.learner``.
"""

from __future__ import annotations

import csv
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

from agent_utils import (
    DriftingSeedEnv,
    EpisodeWriter,
    env_factory,
    eval_env_factory,
    evaluate,
    make_buffer,
    make_eval_env,
)
from torchrl.collectors import Collector
from torchrl.data import TensorDictReplayBuffer
from torchrl.envs import EnvBase, TransformedEnv

from lecrop_torchrl.allocator import keep_freed_memory
from lecrop_torchrl.planning import BatchedTdMpc2Planner
from lecrop_torchrl.world_model import (
    AgentConfig,
    CheckpointError,
    NonFiniteLossError,
    TdMpc2Agent,
    TdMpc2Learner,
    load_checkpoint,
    read_checkpoint,
    save_checkpoint,
)
from lecrop_torchrl.world_model.checkpoint import set_rng_state

#: ``step``: env.step calls (TD-MPC2's and TorchRL's count; dm_control's action repeat happens inside one);
#: ``sim_step``: simulator control steps = step x action repeat
EVAL_FIELDS = ["step", "sim_step", "return_mean", "return_std", "return_min", "return_max", "episodes", "wall_s"]


class TrainingDiverged(RuntimeError):
    """A loss became non-finite; the message names the last good checkpoint."""


def _make_logger(kind: str, out: Path):
    if kind == "csv":
        from torchrl.record.loggers.csv import CSVLogger

        return CSVLogger(exp_name="logs", log_dir=str(out))
    if kind == "tensorboard":
        from torchrl.record.loggers.tensorboard import TensorboardLogger

        return TensorboardLogger(exp_name="logs", log_dir=str(out))
    if kind == "wandb":
        from torchrl.record.loggers.wandb import WandbLogger

        return WandbLogger(exp_name=out.name, save_dir=str(out), offline=True)
    raise ValueError(f"logger={kind!r}: expected csv, tensorboard or wandb")


def _progress(total: int, initial: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="step", dynamic_ncols=True, mininterval=2.0 if sys.stderr.isatty() else 30.0)


def run(
    cfg: dict[str, Any],
    make_env: Callable[[int], EnvBase] | None = None,
    buffer: TensorDictReplayBuffer | None = None,
) -> dict[str, Any]:
    """Train according to ``cfg`` (the hydra config as a plain dict); returns a summary.

    ``make_env`` (``seed -> env``) overrides ``cfg.env`` (tests use a toy env). ``buffer``: a replay
    buffer to continue filling instead of a fresh one (``summary["buffer"]`` of an earlier ``run`` in
    the same process; a resumed checkpoint's own buffer, when it holds one, still wins).
    """
    torch.set_num_threads(int(cfg.get("threads", 1)))
    if cfg.get("keep_freed_memory", True):
        keep_freed_memory()
    seed = int(cfg["seed"])
    torch.manual_seed(seed)
    out = Path(cfg["out"])
    out.mkdir(parents=True, exist_ok=True)
    ckpt_path = out / "checkpoint.pt"
    agent_cfg = AgentConfig.from_dict(cfg["agent"], where="agent config")
    factory = make_env or env_factory(cfg)
    eval_factory = eval_env_factory(cfg, factory)
    repeat = int(cfg["env"].get("action_repeat", 1))
    total_agent_steps = int(cfg["steps"])
    eval_every = max(1, int(cfg["eval_every"]))
    ckpt_every = max(1, int(cfg["checkpoint_every"]))
    max_eval_steps = int(cfg.get("eval_max_steps", 1000))

    payload = None
    if cfg.get("resume"):
        payload = read_checkpoint(cfg["resume"])  # clear error if missing/corrupt

    env = factory(seed)
    obs_dim = env.observation_spec["observation"].shape[-1]
    action_dim = env.action_spec.shape[-1]
    agent = TdMpc2Agent(agent_cfg, obs_dim, action_dim)
    fast = bool(cfg.get("fast", False))
    learner = TdMpc2Learner(agent, bf16=fast)
    planner = BatchedTdMpc2Planner(agent, expose_plan=False, bf16=fast)
    eval_planner = BatchedTdMpc2Planner(agent, expose_plan=False, bf16=fast)
    drift = float(cfg.get("seed_drift") or 0.0)
    if drift > 0:
        env = DriftingSeedEnv(env, planner.make_tensordict_primer(), drift=drift)
    elif isinstance(env, TransformedEnv):
        env = env.append_transform(planner.make_tensordict_primer())
    else:
        env = TransformedEnv(env, planner.make_tensordict_primer())
    if buffer is None:
        buffer = make_buffer(
            int(agent_cfg.buffer_size), agent_cfg.horizon, agent_cfg.batch_size,
            storage=cfg.get("buffer_storage", "memory"), scratch_dir=str(out / "buffer"),
        )
    writer = EpisodeWriter(buffer)
    counters = {"agent_step": 0, "sim_step": 0, "updates": 0, "episodes": 0, "pretrained": 0}
    history: list[dict[str, float]] = []
    evals: list[dict[str, float]] = []

    if payload is not None:
        load_checkpoint(cfg["resume"], agent, learner, restore_rng=False)
        counters.update(payload["counters"])
        if "buffer" in payload["extra"]:
            buffer.load_state_dict(payload["extra"]["buffer"])
        elif len(buffer):
            print(f"train_agent: resuming {cfg['resume']} with the {len(buffer)} transitions of the buffer handed in",
                  file=sys.stderr)
        else:
            print(f"train_agent: {cfg['resume']} holds no replay buffer (save_buffer=false): "
                  "resuming with an empty buffer, updates wait for the next finished episode", file=sys.stderr)
        evals = list(payload["extra"].get("evals", []))
        writer.episodes = counters["episodes"]

    logger = _make_logger(cfg.get("logger", "csv"), out)
    eval_csv = out / "eval.csv"
    # (re)write from the checkpoint's eval history: rows logged after the checkpoint are dropped,
    # the resumed run re-does them
    with eval_csv.open("w", newline="") as f:
        w = csv.DictWriter(f, EVAL_FIELDS)
        w.writeheader()
        w.writerows(evals)
    eval_env = None
    prior_wall_s = float(payload["extra"].get("wall_s", 0.0)) if payload is not None else 0.0
    t0 = time.time()

    def save() -> None:
        # wall-clock time of the whole run, summed over resumes (for the shipped agent's manifest)
        extra: dict[str, Any] = {"evals": evals, "config": cfg, "wall_s": prior_wall_s + time.time() - t0}
        if cfg.get("save_buffer", True):
            extra["buffer"] = buffer.state_dict()
        save_checkpoint(ckpt_path, agent, learner, counters=counters, extra=extra)

    def updates(step: int) -> None:
        if step < agent_cfg.seed_steps or len(buffer) == 0:
            return
        n = int(cfg.get("utd", 1))
        if not counters["pretrained"]:
            n = int(cfg.get("pretrain_updates") or agent_cfg.seed_steps)
            counters["pretrained"] = 1
        for _ in range(n):
            try:
                metrics = learner.update(buffer.sample())
            except NonFiniteLossError as err:
                raise TrainingDiverged(
                    f"stopping at agent step {step}: {err}. Last good checkpoint: "
                    f"{ckpt_path if ckpt_path.exists() else 'none written yet'}"
                ) from err
            counters["updates"] += 1
            history.append({"agent_step": step, **metrics})
        for k, v in metrics.items():
            logger.log_scalar(f"train/{k}", v, step=counters["agent_step"])

    def maybe_eval(step: int) -> None:
        nonlocal eval_env
        if step % eval_every and step != total_agent_steps:
            return
        if eval_env is None:
            eval_env = make_eval_env(eval_factory, int(cfg["eval_episodes"]), seed + 10_000,
                                     eval_planner.make_tensordict_primer)
        returns = torch.tensor(evaluate(eval_env, eval_planner, max_steps=max_eval_steps))
        row = {
            "step": step,
            "sim_step": step * repeat,
            "return_mean": float(returns.mean()),
            "return_std": float(returns.std()) if len(returns) > 1 else 0.0,
            "return_min": float(returns.min()),
            "return_max": float(returns.max()),
            "episodes": len(returns),
            "wall_s": round(time.time() - t0, 1),
        }
        evals.append(row)
        with eval_csv.open("a", newline="") as f:
            csv.DictWriter(f, EVAL_FIELDS).writerow(row)
        logger.log_scalar("eval/return", row["return_mean"], step=step)
        fresh = [e["return_mean"] for e in evals if e["step"] > started_at]
        if cfg.get("keep_best", False) and fresh and row["return_mean"] >= max(fresh):
            # model selection on the training world's own evaluation, or on the validation world that
            # eval_overrides makes of it (never on a test scenario)
            save_checkpoint(out / "best.pt", agent, None, counters=counters,
                            extra={"evals": evals, "config": cfg, "wall_s": prior_wall_s + time.time() - t0})
        if bar is not None:
            bar.write(f"eval @ {step} steps: {row['return_mean']:.1f} ± {row['return_std']:.1f}")

    started_at = counters["agent_step"]  # keep_best: only weights this invocation trained
    bar = _progress(total_agent_steps, counters["agent_step"], bool(cfg.get("progress", True)))
    if payload is not None and counters["agent_step"]:
        # finish the checkpointed iteration: its updates (with the saved RNG) and eval
        set_rng_state(payload["rng"])
        updates(counters["agent_step"])
        maybe_eval(counters["agent_step"])
    done = counters["agent_step"] >= total_agent_steps
    if not done:
        collector = Collector(
            env,
            planner,
            frames_per_batch=1,
            total_frames=-1,
            init_random_frames=max(0, agent_cfg.seed_steps - counters["agent_step"]),
        )
        try:
            for data in collector:
                counters["agent_step"] += 1
                counters["sim_step"] += repeat
                step = counters["agent_step"]
                for ret in writer.add(data):
                    counters["episodes"] += 1
                    logger.log_scalar("train/episode_return", ret, step=step)
                if step % ckpt_every == 0 or step >= total_agent_steps:
                    save()
                if step >= total_agent_steps and cfg.get("stop_before_update", False):
                    break
                updates(step)
                maybe_eval(step)
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(episodes=counters["episodes"], sps=f"{step / max(time.time() - t0, 1e-9):.1f}", refresh=False)
                if step >= total_agent_steps:
                    break
        finally:
            collector.shutdown()
    if bar is not None:
        bar.close()
    summary = {
        "out": str(out),
        "checkpoint": str(ckpt_path),
        "counters": dict(counters),
        "evals": evals,
        "wall_s": time.time() - t0,
        "total_wall_s": prior_wall_s + time.time() - t0,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    summary["history"] = history
    summary["buffer"] = buffer
    return summary


def main() -> None:
    """Hydra entry point (``recipes/config/train_agent.yaml``)."""
    import hydra
    from omegaconf import OmegaConf

    @hydra.main(version_base="1.3", config_path="config", config_name="train_agent")
    def _main(cfg) -> None:
        try:
            summary = run(OmegaConf.to_container(cfg, resolve=True))
        except (TrainingDiverged, CheckpointError, ValueError) as err:
            print(f"train_agent: {err}", file=sys.stderr)
            raise SystemExit(1) from err
        last = summary["evals"][-1] if summary["evals"] else None
        print(json.dumps({"counters": summary["counters"], "last_eval": last, "out": summary["out"]}))

    _main()


if __name__ == "__main__":
    main()
