"""The agent's training loop: TD-MPC2 (world model + batched MPPI planner) on crop_row or a dm_control task.

Per agent step: collect one transition with the planner (``torchrl.collectors.Collector``, random actions for
the first ``agent.seed_steps``: uniform, or biased with ``seed_drift > 0``) → hold it in the episode writer
(whole episodes go to the replay buffer) → every ``checkpoint_every`` env steps write ``checkpoint.pt``
atomically → updates (``agent.seed_steps`` pre-training updates once, then ``utd`` per step) → periodic
evaluation on ``eval_episodes`` envs planned in one batch.

A checkpoint is always taken *between* collection and update, so a resume first runs the updates of the
checkpointed step with the saved RNG, buffer, optimisers and target nets: the next update is the one the
uninterrupted run made. The episode in progress at the checkpoint is dropped (the simulator state is not
saved) and a fresh episode starts. Where the policy and value learn from imagined latent rollouts: see
:mod:`lecrop_torchrl.world_model.learner`.

``recipes/train_agent.py`` is the hydra entry point (``recipes/config/train_agent.yaml`` documents every key).
"""

from __future__ import annotations

import csv
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
from torchrl.collectors import Collector
from torchrl.data import TensorDictReplayBuffer
from torchrl.envs import EnvBase, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type

from lecrop_torchrl.allocator import keep_freed_memory
from lecrop_torchrl.io import write_json_atomic
from lecrop_torchrl.planning import BatchedTdMpc2Planner
from lecrop_torchrl.training.envs import env_factory, eval_env_factory, make_eval_env
from lecrop_torchrl.training.replay import EpisodeWriter, make_buffer
from lecrop_torchrl.training.seed_actions import BiasedRandomActionEnv
from lecrop_torchrl.world_model import (
    AgentConfig,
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


@torch.no_grad()
def episode_returns(env: EnvBase, policy: Callable, *, max_steps: int) -> list[float]:
    """Return of the first episode of each env of a batched ``env`` (deterministic planner)."""
    n = env.batch_size[0] if env.batch_size else 1
    returns = torch.zeros(n)
    running = torch.ones(n, dtype=torch.bool)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.reset()
        for _ in range(max_steps):
            td = policy(td)
            td, td_next = env.step_and_maybe_reset(td)
            reward = td["next", "reward"].reshape(n)
            returns += torch.where(running, reward, torch.zeros_like(reward))
            running &= ~td["next", "done"].reshape(n)
            td = td_next
            if not running.any():
                break
    return returns.tolist()


def make_logger(kind: str, out: Path):
    """A TorchRL logger writing under ``out``: ``csv``, ``tensorboard`` or ``wandb`` (offline)."""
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

    return tqdm(total=total, initial=initial, unit="step", dynamic_ncols=True,
                mininterval=2.0 if sys.stderr.isatty() else 30.0)


class AgentTraining:
    """One training run of ``cfg`` (the hydra config as a plain dict): build, resume if asked, :meth:`run`.

    ``make_env`` (``seed -> env``) overrides ``cfg.env`` (tests use a toy env). ``buffer``: a replay buffer to
    continue filling instead of a fresh one (``summary["buffer"]`` of an earlier run in the same process; a
    resumed checkpoint's own buffer, when it holds one, still wins).
    """

    def __init__(self, cfg: dict[str, Any], make_env: Callable[[int], EnvBase] | None = None,
                 buffer: TensorDictReplayBuffer | None = None) -> None:
        torch.set_num_threads(int(cfg.get("threads", 1)))
        if cfg.get("keep_freed_memory", True):
            keep_freed_memory()
        self.cfg = cfg
        self.seed = int(cfg["seed"])
        torch.manual_seed(self.seed)
        self.out = Path(cfg["out"])
        self.out.mkdir(parents=True, exist_ok=True)
        self.ckpt_path = self.out / "checkpoint.pt"
        self.agent_cfg = AgentConfig.from_dict(cfg["agent"], where="agent config")
        factory = make_env or env_factory(cfg)
        self.eval_factory = eval_env_factory(cfg, factory)
        self.repeat = int(cfg["env"].get("action_repeat", 1))
        self.total_steps = int(cfg["steps"])
        self.eval_every = max(1, int(cfg["eval_every"]))
        self.ckpt_every = max(1, int(cfg["checkpoint_every"]))
        self.max_eval_steps = int(cfg.get("eval_max_steps", 1000))

        self.payload = read_checkpoint(cfg["resume"]) if cfg.get("resume") else None  # clear error if missing/corrupt
        env = factory(self.seed)
        obs_dim = env.observation_spec["observation"].shape[-1]
        action_dim = env.action_spec.shape[-1]
        self.agent = TdMpc2Agent(self.agent_cfg, obs_dim, action_dim)
        bf16 = bool(cfg.get("bf16", False))
        self.learner = TdMpc2Learner(self.agent, bf16=bf16)
        self.planner = BatchedTdMpc2Planner(self.agent, expose_plan=False, bf16=bf16)
        self.eval_planner = BatchedTdMpc2Planner(self.agent, expose_plan=False, bf16=bf16)
        drift = float(cfg.get("seed_drift") or 0.0)
        if drift > 0:
            env = BiasedRandomActionEnv(env, self.planner.make_tensordict_primer(), drift=drift)
        elif isinstance(env, TransformedEnv):
            env = env.append_transform(self.planner.make_tensordict_primer())
        else:
            env = TransformedEnv(env, self.planner.make_tensordict_primer())
        self.env = env
        if buffer is None:
            buffer = make_buffer(int(self.agent_cfg.buffer_size), self.agent_cfg.horizon, self.agent_cfg.batch_size,
                                 storage=cfg.get("buffer_storage", "memory"), scratch_dir=str(self.out / "buffer"))
        self.buffer = buffer
        self.writer = EpisodeWriter(buffer)
        self.counters = {"agent_step": 0, "sim_step": 0, "updates": 0, "episodes": 0, "pretrained": 0}
        self.history: list[dict[str, float]] = []
        self.evals: list[dict[str, float]] = []
        if self.payload is not None:
            self._restore()
        self.logger = make_logger(cfg.get("logger", "csv"), self.out)
        self.eval_csv = self.out / "eval.csv"
        # (re)write from the checkpoint's eval history: rows logged after the checkpoint are dropped, the
        # resumed run re-does them
        with self.eval_csv.open("w", newline="") as f:
            w = csv.DictWriter(f, EVAL_FIELDS)
            w.writeheader()
            w.writerows(self.evals)
        self.eval_env: EnvBase | None = None
        self.prior_wall_s = float(self.payload["extra"].get("wall_s", 0.0)) if self.payload is not None else 0.0
        self.t0 = time.time()
        self.started_at = self.counters["agent_step"]  # keep_best: only weights this invocation trained
        self.bar = None

    def _restore(self) -> None:
        cfg, payload = self.cfg, self.payload
        load_checkpoint(cfg["resume"], self.agent, self.learner, restore_rng=False)
        self.counters.update(payload["counters"])
        if "buffer" in payload["extra"]:
            self.buffer.load_state_dict(payload["extra"]["buffer"])
        elif len(self.buffer):
            print(f"train_agent: resuming {cfg['resume']} with the {len(self.buffer)} transitions of the buffer "
                  "handed in", file=sys.stderr)
        else:
            print(f"train_agent: {cfg['resume']} holds no replay buffer (save_buffer=false): "
                  "resuming with an empty buffer, updates wait for the next finished episode", file=sys.stderr)
        self.evals = list(payload["extra"].get("evals", []))
        self.writer.episodes = self.counters["episodes"]

    def _wall_s(self) -> float:
        """Wall-clock time of the whole run, summed over resumes (for the shipped agent's manifest)."""
        return self.prior_wall_s + time.time() - self.t0

    def save(self) -> None:
        extra: dict[str, Any] = {"evals": self.evals, "config": self.cfg, "wall_s": self._wall_s()}
        if self.cfg.get("save_buffer", True):
            extra["buffer"] = self.buffer.state_dict()
        save_checkpoint(self.ckpt_path, self.agent, self.learner, counters=self.counters, extra=extra)

    def update(self, step: int) -> None:
        """The updates of agent step ``step``: none while seeding, the pre-training burst once, then ``utd``."""
        if step < self.agent_cfg.seed_steps or len(self.buffer) == 0:
            return
        n = int(self.cfg.get("utd", 1))
        if not self.counters["pretrained"]:
            n = int(self.cfg.get("pretrain_updates") or self.agent_cfg.seed_steps)
            self.counters["pretrained"] = 1
        for _ in range(n):
            try:
                metrics = self.learner.update(self.buffer.sample())
            except NonFiniteLossError as err:
                raise TrainingDiverged(
                    f"stopping at agent step {step}: {err}. Last good checkpoint: "
                    f"{self.ckpt_path if self.ckpt_path.exists() else 'none written yet'}"
                ) from err
            self.counters["updates"] += 1
            self.history.append({"agent_step": step, **metrics})
        for k, v in metrics.items():
            self.logger.log_scalar(f"train/{k}", v, step=self.counters["agent_step"])

    def maybe_evaluate(self, step: int) -> None:
        if step % self.eval_every and step != self.total_steps:
            return
        if self.eval_env is None:
            self.eval_env = make_eval_env(self.eval_factory, int(self.cfg["eval_episodes"]), self.seed + 10_000,
                                          self.eval_planner.make_tensordict_primer)
        returns = torch.tensor(episode_returns(self.eval_env, self.eval_planner, max_steps=self.max_eval_steps))
        row = {
            "step": step,
            "sim_step": step * self.repeat,
            "return_mean": float(returns.mean()),
            "return_std": float(returns.std()) if len(returns) > 1 else 0.0,
            "return_min": float(returns.min()),
            "return_max": float(returns.max()),
            "episodes": len(returns),
            "wall_s": round(time.time() - self.t0, 1),
        }
        self.evals.append(row)
        with self.eval_csv.open("a", newline="") as f:
            csv.DictWriter(f, EVAL_FIELDS).writerow(row)
        self.logger.log_scalar("eval/return", row["return_mean"], step=step)
        fresh = [e["return_mean"] for e in self.evals if e["step"] > self.started_at]
        if self.cfg.get("keep_best", False) and fresh and row["return_mean"] >= max(fresh):
            # model selection on the training world's own evaluation, or on the validation world that
            # eval_overrides makes of it (never on a test scenario)
            save_checkpoint(self.out / "best.pt", self.agent, None, counters=self.counters,
                            extra={"evals": self.evals, "config": self.cfg, "wall_s": self._wall_s()})
        if self.bar is not None:
            self.bar.write(f"eval @ {step} steps: {row['return_mean']:.1f} ± {row['return_std']:.1f}")

    def run(self) -> dict[str, Any]:
        """Train to ``cfg.steps`` env steps; returns a summary (also written to ``summary.json``)."""
        counters = self.counters
        self.bar = _progress(self.total_steps, counters["agent_step"], bool(self.cfg.get("progress", True)))
        if self.payload is not None and counters["agent_step"]:
            # finish the checkpointed iteration: its updates (with the saved RNG) and eval
            set_rng_state(self.payload["rng"])
            self.update(counters["agent_step"])
            self.maybe_evaluate(counters["agent_step"])
        if counters["agent_step"] < self.total_steps:
            self._collect_and_learn()
        if self.bar is not None:
            self.bar.close()
        summary = {
            "out": str(self.out),
            "checkpoint": str(self.ckpt_path),
            "counters": dict(counters),
            "evals": self.evals,
            "wall_s": time.time() - self.t0,
            "total_wall_s": self._wall_s(),
        }
        write_json_atomic(summary, self.out / "summary.json", indent=1)
        summary["history"] = self.history
        summary["buffer"] = self.buffer
        return summary

    def _collect_and_learn(self) -> None:
        counters = self.counters
        collector = Collector(
            self.env,
            self.planner,
            frames_per_batch=1,
            total_frames=-1,
            init_random_frames=max(0, self.agent_cfg.seed_steps - counters["agent_step"]),
        )
        try:
            for data in collector:
                counters["agent_step"] += 1
                counters["sim_step"] += self.repeat
                step = counters["agent_step"]
                for ret in self.writer.add(data):
                    counters["episodes"] += 1
                    self.logger.log_scalar("train/episode_return", ret, step=step)
                if step % self.ckpt_every == 0 or step >= self.total_steps:
                    self.save()
                if step >= self.total_steps and self.cfg.get("stop_before_update", False):
                    break
                self.update(step)
                self.maybe_evaluate(step)
                if self.bar is not None:
                    self.bar.update(1)
                    self.bar.set_postfix(episodes=counters["episodes"],
                                         sps=f"{step / max(time.time() - self.t0, 1e-9):.1f}", refresh=False)
                if step >= self.total_steps:
                    break
        finally:
            collector.shutdown()


def train_agent(cfg: dict[str, Any], make_env: Callable[[int], EnvBase] | None = None,
                buffer: TensorDictReplayBuffer | None = None) -> dict[str, Any]:
    """Train according to ``cfg`` and return the summary (see :class:`AgentTraining`)."""
    return AgentTraining(cfg, make_env, buffer).run()


__all__ = ["EVAL_FIELDS", "AgentTraining", "TrainingDiverged", "episode_returns", "make_logger", "train_agent"]
