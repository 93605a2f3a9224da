"""The agent's training loop: TD-MPC2 (world model + batched MPPI planner) on crop_row or a dm_control task.

Per agent step: collect one transition with the planner (``torchrl.collectors.Collector``, random actions for
the first ``agent.seed_steps``: uniform, or biased with ``seed_drift > 0``) → hold it in the episode writer
(whole episodes go to the replay buffer) → at the first episode end after every ``checkpoint_every`` env steps
write ``checkpoint.pt`` atomically → updates (``agent.seed_steps`` pre-training updates once, then ``utd`` per
step) → periodic evaluation on ``eval_episodes`` envs planned in one batch, with the curves
(``eval.csv``, ``curves.png``).

Exact resume. A checkpoint is taken *between* collection and update, and at an episode boundary: it holds
the weights, target nets, optimisers, the replay buffer (with its sampler's generator), the torch / NumPy /
Python RNG states and the env's own generators as they were before the reset that began the next episode
(:mod:`~lecrop_torchrl.training.resume`). A resume puts the env's generators back before its collector resets
the env (so it draws the episode the uninterrupted run drew), restores the global RNG, runs the updates and the
evaluation of the checkpointed step and goes on: the run continues as the uninterrupted one would have, update
for update (``tests/test_train_agent.py``). Evaluations draw from forked RNGs on envs reseeded each time, so they
change nothing of the training stream. The final checkpoint (``steps`` reached) may fall inside an episode: one
resumed from it to train further drops that episode (the simulator state is not saved). Where the policy and
value learn from imagined latent rollouts: see :mod:`lecrop_torchrl.world_model.learner`.

``recipes/train_agent.py`` is the hydra entry point (``recipes/config/train_agent.yaml`` documents every key).
"""

from __future__ import annotations

import csv
import functools
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
from torchrl.collectors import Collector
from torchrl.data import TensorDictReplayBuffer
from torchrl.envs import EnvBase, Transform, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type

from lecrop_torchrl.allocator import keep_freed_memory
from lecrop_torchrl.io import write_json_atomic
from lecrop_torchrl.planning import BatchedTdMpc2Planner
from lecrop_torchrl.training.curves import plot_training_curves
from lecrop_torchrl.training.envs import env_factory, eval_env_factory, make_eval_env
from lecrop_torchrl.training.episode_log import EpisodeLog, regenerate
from lecrop_torchrl.training.replay import EpisodeWriter, buffer_state, load_buffer_state, make_buffer
from lecrop_torchrl.training.resume import EnvRngSnapshot, find_rngs, set_rng_states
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
from lecrop_torchrl.world_model.checkpoint import rng_state, set_rng_state

#: ``step``: env.step calls (TD-MPC2's and TorchRL's count; dm_control's action repeat happens inside one);
#: ``sim_step``: simulator control steps = step x action repeat
#: ``length_mean``, ``terminated``: eval episodes' mean length and the fraction ended by a termination
#: (crop_row: a collision); ``q_return_corr``: corr(Q(z, a), realised discounted return) over the eval steps
#: whose return is known (``q_return_steps``: ended by a termination or far from a cut, see episode_stats);
#: ``term_recall`` / ``term_false_pos``: the termination head's p(ended) > 0.5 on the ending / other eval
#: transitions (episodic agents); ``train_*``: the training episodes finished since the previous row
EVAL_FIELDS = ["step", "sim_step", "return_mean", "return_std", "return_min", "return_max", "episodes", "wall_s",
               "length_mean", "terminated", "q_return_corr", "q_return_steps", "term_recall", "term_false_pos",
               "train_return", "train_length", "train_terminated", "train_episodes"]


class TrainingDiverged(RuntimeError):
    """A loss became non-finite; the message names the last good checkpoint."""


@torch.no_grad()
def episode_stats(env: EnvBase, policy: Callable, *, max_steps: int, agent: TdMpc2Agent | None = None,
                  discount: float = 0.99, return_tolerance: float = 0.05, keep_steps: bool = False,
                  info_keys: tuple[str, ...] = ()) -> dict[str, Any]:
    """The first episode of each env of a batched ``env`` (deterministic planner).

    Returns ``returns``, ``lengths``, ``terminated`` (lists, one entry per env) and, with ``agent``, the value
    diagnostics: ``q_return_corr``, the Pearson correlation of the ensemble's mean ``Q(h(o), a)`` of the
    executed action with the discounted return that followed it, over the steps whose return is known
    (``q_return_steps`` of them), and ``term_recall`` / ``term_false_pos`` (the termination head's
    ``p(ended | d(h(o), a)) > 0.5`` on the transitions that ended the episode by a termination / on the others;
    NaN where there are none or the agent has no head).

    A return is known after a step if its episode ended by a termination, or if the episode was cut (a time
    limit, or ``max_steps`` here) so far on that the discount to the cut is at most ``return_tolerance``. Q
    bootstraps through a cut, so near one the sum of the rewards left before it is not what Q estimates: a
    perfect Q of a row driven to the limit stays flat while that sum falls to one reward, and counting those
    steps drags the correlation to about zero whatever Q knows (``return_tolerance=1`` counts every step).

    ``keep_steps`` (with ``agent``) adds ``steps``: one row per step of those episodes, as tensors ``latent``
    ``h(o)``, ``action``, ``q``, ``ret`` (the discounted return that followed), ``known``, ``ended`` (the step that ended its episode by a
    termination), ``episode`` (the env's index) and each of ``info_keys`` (``("info", key)`` of the observation
    acted on, e.g. crop_row's ground-truth ``offset``), for probes that read the value from other inputs
    (:mod:`~lecrop_torchrl.training.value_probe`).
    """
    n = env.batch_size[0] if env.batch_size else 1
    returns, lengths = torch.zeros(n), torch.zeros(n)
    terminated = torch.zeros(n, dtype=torch.bool)
    running = torch.ones(n, dtype=torch.bool)
    steps: list[tuple[torch.Tensor, ...]] = []  # (running, reward, ended, terminated, q, p_end) per step
    kept: list[dict[str, torch.Tensor]] = []  # keep_steps: latent, action and info of each step
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.reset()
        for _ in range(max_steps):
            td = policy(td)
            q = p_end = torch.full((n,), float("nan"))
            if agent is not None:
                z = agent.encoder(td["observation"].reshape(n, -1).float())
                a = td["action"].reshape(n, -1).float()
                q = agent.q_ensemble.reduce_values(z, a, reduction="avg").reshape(n)
                if agent.termination is not None:
                    z_next = agent.world_model.dynamics.module(torch.cat([z, a], -1))
                    p_end = torch.sigmoid(agent.termination.module(z_next)).reshape(n)
                if keep_steps:
                    kept.append({"latent": z, "action": a,
                                 **{k: td["info", k].reshape(n, -1).float() for k in info_keys}})
            td, td_next = env.step_and_maybe_reset(td)
            reward = td["next", "reward"].reshape(n)
            term = td["next", "terminated"].reshape(n) & running
            ended = td["next", "done"].reshape(n) & running
            steps.append((running.clone(), reward, ended, term, q, p_end))
            returns += torch.where(running, reward, torch.zeros_like(reward))
            lengths += running.float()
            terminated |= term
            running &= ~td["next", "done"].reshape(n)
            td = td_next
            if not running.any():
                break
    out: dict[str, Any] = {"returns": returns.tolist(), "lengths": lengths.tolist(),
                           "terminated": terminated.tolist()}
    if agent is None:
        return out
    ret = torch.zeros(n)  # discounted return that followed each step, episode by episode
    left = torch.ones(n)  # discount from the step to its episode's cut (0 once the episode terminated)
    qs, rets, ends, ps, known = [], [], [], [], []
    for alive, reward, ended, term, q, p_end in reversed(steps):
        ret = reward + discount * torch.where(ended, torch.zeros_like(ret), ret)
        left = torch.where(term, torch.zeros_like(left), torch.where(ended, torch.ones_like(left), left)) * discount
        qs.append(q[alive]), rets.append(ret[alive]), ends.append(term[alive]), ps.append(p_end[alive])
        known.append((left <= return_tolerance)[alive])
    q, ret, end, p, known = torch.cat(qs), torch.cat(rets), torch.cat(ends), torch.cat(ps), torch.cat(known)
    if keep_steps:  # the rows in the order of q and ret above: the steps backwards, the envs in order per step
        rows = [(step_rows, alive) for step_rows, (alive, *_) in zip(reversed(kept), reversed(steps), strict=True)]
        out["steps"] = {k: torch.cat([r[k][alive] for r, alive in rows]) for k in kept[0]} if kept else {}
        out["steps"].update(q=q, ret=ret, known=known, ended=end,
                            episode=torch.cat([torch.arange(n)[alive] for _, alive in rows]))
    q_k, ret_k = q[known], ret[known]
    ok = q_k.numel() > 2 and float(q_k.std()) > 1e-9 and float(ret_k.std()) > 1e-9
    out["q_return_corr"] = float(torch.corrcoef(torch.stack([q_k, ret_k]))[0, 1]) if ok else float("nan")
    out["q_return_steps"] = int(known.sum())
    hit = p > 0.5
    out["term_recall"] = float(hit[end].float().mean()) if end.any() and not p.isnan().all() else float("nan")
    out["term_false_pos"] = float(hit[~end].float().mean()) if (~end).any() and not p.isnan().all() else float("nan")
    return out


def episode_returns(env: EnvBase, policy: Callable, *, max_steps: int) -> list[float]:
    """Return of the first episode of each env of a batched ``env`` (deterministic planner)."""
    return episode_stats(env, policy, max_steps=max_steps)["returns"]


def collection_env(env: EnvBase, primer: Transform, drift: float) -> TransformedEnv:
    """``env`` as the collector steps it: with the planner's primer (its warm start), and the drifting seed
    actions of ``seed_drift > 0`` (:class:`~.seed_actions.BiasedRandomActionEnv`)."""
    if drift > 0:
        return BiasedRandomActionEnv(env, primer, drift=drift)
    if isinstance(env, TransformedEnv):
        return env.append_transform(primer)
    return TransformedEnv(env, primer)


def _remote_env(factory: Callable[[int], EnvBase], seed: int, primer: Transform, drift: float) -> TransformedEnv:
    """A Ray worker's env (built in the worker: a MuJoCo env does not travel between processes)."""
    return collection_env(factory(seed), primer, drift)


#: ``collector`` config keys and their defaults (``recipes/config/train_agent.yaml``)
COLLECTOR_DEFAULTS = {"kind": "sync", "workers": 2, "address": None, "worker_memory_gb": 2.0}


def collector_config(cfg: dict[str, Any] | None) -> dict[str, Any]:
    """The ``collector`` section with its defaults; a clear error for an unknown key or kind."""
    cfg = dict(cfg or {})
    unknown = sorted(set(cfg) - set(COLLECTOR_DEFAULTS))
    if unknown:
        raise ValueError(f"collector: unknown key(s) {unknown}; expected {sorted(COLLECTOR_DEFAULTS)}")
    out = {**COLLECTOR_DEFAULTS, **cfg}
    if out["kind"] not in ("sync", "ray"):
        raise ValueError(f"collector.kind={out['kind']!r}: expected 'sync' or 'ray'")
    if int(out["workers"]) < 1:
        raise ValueError(f"collector.workers={out['workers']!r}: expected >= 1")
    return out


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
        self.drift = float(cfg.get("seed_drift") or 0.0)
        self.factory = factory
        env = collection_env(env, self.planner.make_tensordict_primer(), self.drift)
        self.collector_cfg = collector_config(cfg.get("collector"))
        self.rng_snapshot = EnvRngSnapshot(find_rngs(env))
        self.env = env.append_transform(self.rng_snapshot)
        if buffer is None:
            buffer = make_buffer(int(self.agent_cfg.buffer_size), self.agent_cfg.horizon, self.agent_cfg.batch_size,
                                 storage=cfg.get("buffer_storage", "memory"), scratch_dir=str(self.out / "buffer"),
                                 dtype=str(cfg.get("buffer_dtype", "float32")), seed=self.seed)
        self.buffer = buffer
        self.writer = EpisodeWriter(buffer)
        self.episode_log = EpisodeLog()  # what re-makes the buffer (save_buffer=replay)
        if len(buffer) or self.collector_cfg["kind"] != "sync":
            self.episode_log.complete = False  # transitions it never saw, or episodes stepped in Ray workers
        self.counters = {"agent_step": 0, "sim_step": 0, "updates": 0, "episodes": 0, "pretrained": 0}
        self.history: list[dict[str, float]] = []
        self.evals: list[dict[str, float]] = []
        self.train_episodes: list[dict[str, float]] = []  # finished since the last evaluation row
        self._checkpoint_due = False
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
        self.started_at = self.counters["agent_step"]  # this invocation's first step (its steps/s)
        self.best_since = self._best_since()
        self.bar = None

    def _best_since(self) -> int:
        """keep_best's window: evaluations after this env step compete for ``best.pt``.

        ``cfg.keep_best_since`` when given (``train_lecropfollow.py`` sets phase 2's to phase 1's length); else
        the window of the checkpoint this run resumes, when it was taken in the same phase (the same ``steps``),
        so that a resumed phase keeps the best of its evaluations before the interruption; else (a new phase,
        or a run from nothing) this invocation's first step: only weights it trained.
        """
        if self.cfg.get("keep_best_since") is not None:
            return int(self.cfg["keep_best_since"])
        extra = self.payload["extra"] if self.payload is not None else {}
        same_phase = int(extra.get("config", {}).get("steps", -1)) == int(self.cfg["steps"])
        if same_phase and extra.get("keep_best_since") is not None:
            return int(extra["keep_best_since"])
        if same_phase and self.cfg.get("keep_best", False):
            print(f"train_agent: {self.cfg['resume']} does not say where its keep_best window began: only this "
                  "run's evaluations compete for best.pt (set keep_best_since to the phase's first step)",
                  file=sys.stderr)
        return int(self.counters["agent_step"])

    def _restore(self) -> None:
        cfg, payload = self.cfg, self.payload
        load_checkpoint(cfg["resume"], self.agent, self.learner, restore_rng=False)
        self.counters.update(payload["counters"])
        extra, wanted = payload["extra"], cfg.get("resume_buffer", True)
        if "episode_log" in extra and wanted:
            self.episode_log.load_state_dict(extra["episode_log"])
        if "buffer" in extra and wanted:
            load_buffer_state(self.buffer, extra["buffer"])
        elif "buffer_meta" in extra and wanted:
            self._remake_buffer(extra["buffer_meta"])
        elif ("buffer" in extra or "buffer_meta" in extra) and not len(self.buffer):
            print(f"train_agent: resume_buffer=false: {cfg['resume']}'s replay buffer is left out, the run "
                  "begins with an empty one", file=sys.stderr)
        elif len(self.buffer):
            print(f"train_agent: resuming {cfg['resume']} with the {len(self.buffer)} transitions of the buffer "
                  "handed in", file=sys.stderr)
        else:
            print(f"train_agent: {cfg['resume']} holds no replay buffer (save_buffer=false): "
                  "resuming with an empty buffer, updates wait for the next finished episode", file=sys.stderr)
        if len(self.buffer) and "episode_log" not in extra:
            self.episode_log.complete = False  # a checkpoint from before episode logs
        self.evals = list(payload["extra"].get("evals", []))
        self.train_episodes = list(payload["extra"].get("train_episodes", []))
        self.writer.episodes = self.counters["episodes"]
        if payload["extra"].get("env_rng") is None and self.counters["agent_step"] < self.total_steps:
            print(f"train_agent: {cfg['resume']} was taken inside an episode (the run's final checkpoint): "
                  "that episode is dropped and a fresh one starts", file=sys.stderr)

    def _remake_buffer(self, meta: dict[str, Any]) -> None:
        """Re-drive the checkpoint's episode log (``save_buffer=replay``) into the empty buffer, then put the
        buffer's sampler and writer state back (:mod:`~lecrop_torchrl.training.episode_log`)."""
        from tqdm import tqdm

        where = f"checkpoint {self.cfg['resume']}"
        if len(self.buffer):
            raise ValueError(f"{where}: its buffer is to be re-made, but a buffer of {len(self.buffer)} transitions "
                             "was handed in")
        env = self.factory(self.seed)
        bar = tqdm(total=self.episode_log.steps, desc="re-making the replay buffer", unit="step",
                   disable=not bool(self.cfg.get("progress", True)), dynamic_ncols=True)
        try:
            regenerate(self.episode_log, env, self.writer, where=where, progress=bar.update)
        finally:
            bar.close()
            env.close()
        if len(self.buffer) != int(meta["_storage"]["_len"]):
            raise ValueError(f"{where}: re-made {len(self.buffer)} transitions, the run had {meta['_storage']['_len']}")
        state = self.buffer.state_dict()
        state.update({k: v for k, v in meta.items() if k != "_storage"})
        self.buffer.load_state_dict(state)

    def _restore_env_rng(self) -> None:
        """Put the env's generators where they were before the reset that began the checkpoint's next episode.

        One reset first: state an env draws once and keeps (crop_row's field of a scenario without
        ``randomize``) is drawn by a fresh env's first reset from its seed, as the uninterrupted run drew it.
        """
        states = self.payload["extra"].get("env_rng") if self.payload is not None else None
        if states is None:
            return
        self.env.reset()
        set_rng_states(self.rng_snapshot.rngs, states, where=f"checkpoint {self.cfg['resume']}")

    def _wall_s(self) -> float:
        """Wall-clock time of the whole run, summed over resumes (for the shipped agent's manifest)."""
        return self.prior_wall_s + time.time() - self.t0

    def save(self) -> None:
        """Write ``checkpoint.pt``; exact to resume from when no episode is in progress (``env_rng`` set)."""
        # a Ray worker's env generators stay in the worker: its resume starts fresh episodes
        at_boundary = not self.writer.in_progress and self.collector_cfg["kind"] == "sync"
        extra: dict[str, Any] = {"evals": self.evals, "train_episodes": self.train_episodes, "config": self.cfg,
                                 "wall_s": self._wall_s(), "keep_best_since": self.best_since,
                                 "env_rng": self.rng_snapshot.before_reset if at_boundary else None}
        mode = self.cfg.get("save_buffer", True)
        if self.episode_log.complete:
            extra["episode_log"] = self.episode_log.state_dict()  # a few MB at most: always kept
        if mode == "replay":
            if not self.episode_log.complete:
                raise ValueError("save_buffer=replay: the episode log does not cover this run's buffer (a buffer "
                                 "handed in, a Ray collector, or a resume from inside an episode); use "
                                 "save_buffer=true")
            state = self.buffer.state_dict()
            extra["buffer_meta"] = {**{k: v for k, v in state.items() if k != "_storage"},
                                    "_storage": {"_len": len(self.buffer)}}  # the transitions: re-made at resume
        elif mode:
            extra["buffer"] = buffer_state(self.buffer)  # the written transitions only (not the capacity)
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

    def _evaluate(self) -> dict[str, Any]:
        """The evaluation episodes, on forked RNGs: the same episodes (envs reseeded) and the same planner
        noise at every evaluation, and the training RNG stream left as it was."""
        if self.eval_env is None:
            self.eval_env = make_eval_env(self.eval_factory, int(self.cfg["eval_episodes"]), self.seed + 10_000,
                                          self.eval_planner.make_tensordict_primer)
        saved = rng_state()
        try:
            torch.manual_seed(self.seed + 20_000)
            self.eval_env.set_seed(self.seed + 10_000)
            return episode_stats(self.eval_env, self.eval_planner, max_steps=self.max_eval_steps, agent=self.agent,
                                 discount=float(self.agent_cfg.discount))
        finally:
            set_rng_state(saved)

    def maybe_evaluate(self, step: int, due: bool | None = None) -> None:
        """Evaluate where ``due`` (default: ``step`` is a multiple of ``eval_every``) or at the last step."""
        due = step % self.eval_every == 0 if due is None else due
        if not due and step < self.total_steps:
            return
        stats = self._evaluate()
        returns = torch.tensor(stats["returns"])
        train = self.train_episodes
        mean = (lambda k: sum(e[k] for e in train) / len(train) if train else float("nan"))  # noqa: E731
        row = {
            "step": step,
            "sim_step": step * self.repeat,
            "return_mean": float(returns.mean()),
            "return_std": float(returns.std()) if len(returns) > 1 else 0.0,
            "return_min": float(returns.min()),
            "return_max": float(returns.max()),
            "episodes": len(returns),
            "wall_s": round(time.time() - self.t0, 1),
            "length_mean": sum(stats["lengths"]) / len(returns),
            "terminated": sum(stats["terminated"]) / len(returns),
            **{k: round(stats[k], 4) for k in ("q_return_corr", "term_recall", "term_false_pos")},
            "q_return_steps": stats.get("q_return_steps", 0),
            "train_return": mean("return"), "train_length": mean("length"), "train_terminated": mean("terminated"),
            "train_episodes": len(train),
        }
        self.train_episodes = []
        self.evals.append(row)
        with self.eval_csv.open("a", newline="") as f:
            csv.DictWriter(f, EVAL_FIELDS).writerow(row)
        plot_training_curves(self.evals, self.out / "curves.png", title=str(self.out.name))
        for k in ("return_mean", "length_mean", "terminated", "q_return_corr", "term_recall"):
            self.logger.log_scalar("eval/return" if k == "return_mean" else f"eval/{k}", row[k], step=step)
        fresh = [e["return_mean"] for e in self.evals if e["step"] > self.best_since]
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
        collector = None
        if counters["agent_step"] < self.total_steps:
            # the collector resets the env when it is built: with the env's generators as they were before the
            # uninterrupted run's reset of that episode
            self._restore_env_rng()
            self.rng_snapshot.unclaimed.clear()  # the resets that begin episodes come from the collector on
            collector = self._make_collector()
        try:
            if self.payload is not None and counters["agent_step"]:
                # finish the checkpointed iteration: its updates (with the saved RNG) and eval
                set_rng_state(self.payload["rng"])
                self.update(counters["agent_step"])
                self.maybe_evaluate(counters["agent_step"])
            if collector is not None:
                self._collect_and_learn(collector)
        finally:
            if collector is not None:
                collector.shutdown()
            if self.eval_env is not None:
                # now, not whenever the garbage collector gets to it: closing a TorchRL batched env resets
                # torch's thread count, which changes the float rounding of whatever runs next in the process
                self.eval_env.close()
                self.eval_env = None
                torch.set_num_threads(int(self.cfg.get("threads", 1)))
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

    def _make_collector(self):
        """TorchRL's ``Collector`` on this process's env (``collector.kind=sync``), or a ``RayCollector`` of
        ``collector.workers`` remote ``Collector``s (``kind=ray``), one env each, stepped in lockstep: a batch
        is one step of every worker's env, the planner's weights sent to the workers before each batch."""
        seeding = max(0, self.agent_cfg.seed_steps - self.counters["agent_step"])
        ccfg = self.collector_cfg
        if ccfg["kind"] == "sync":
            return Collector(self.env, self.planner, frames_per_batch=1, total_frames=-1,
                             init_random_frames=seeding)
        import ray
        from torchrl.collectors.distributed import RayCollector

        n = int(ccfg["workers"])
        primer = self.planner.make_tensordict_primer()
        makers = [functools.partial(_remote_env, self.factory, self.seed + i, primer, self.drift) for i in range(n)]
        remaining = self.total_steps - self.counters["agent_step"]
        init = {"address": ccfg["address"], "include_dashboard": False, "log_to_driver": False}
        if ccfg["address"] is None:
            init["num_cpus"] = n  # a local cluster
        collector = RayCollector(
            makers, self.planner, frames_per_batch=n, total_frames=-(-remaining // n) * n, sync=True,
            num_collectors=n, init_random_frames=-(-seeding // n) * n, update_after_each_batch=True,
            ray_init_config=None if ray.is_initialized() else init,
            remote_configs={"num_cpus": 1, "memory": int(float(ccfg["worker_memory_gb"]) * 1024**3)},
        )
        collector.update_policy_weights_()  # connects the weight sync and sends this run's (resumed) weights
        return collector

    def _collect_and_learn(self, collector) -> None:
        counters = self.counters
        for data in collector:
            n = data.numel()  # one transition per env: 1, or collector.workers
            before = counters["agent_step"]
            counters["agent_step"] += n
            counters["sim_step"] += self.repeat * n
            step = counters["agent_step"]
            log = self.episode_log
            if n == 1 and log.complete:
                if not self.writer.in_progress:
                    log.begin(self.rng_snapshot.claim())
                log.step(data["action"])
            ended = self.writer.add(data)
            if n == 1 and log.complete and ended:
                log.end()
            for episode in ended:
                counters["episodes"] += 1
                self.train_episodes.append(episode)
                self.logger.log_scalar("train/episode_return", episode["return"], step=step)
            self._checkpoint_due |= before // self.ckpt_every < step // self.ckpt_every
            # a due checkpoint waits for the episode's end (an exact resume needs no simulator state)
            if (self._checkpoint_due and not self.writer.in_progress) or step >= self.total_steps:
                self.save()
                self._checkpoint_due = False
            if step >= self.total_steps and self.cfg.get("stop_before_update", False):
                break
            for s in range(before + 1, step + 1):  # one update (utd) per env step
                self.update(s)
            self.maybe_evaluate(step, due=before // self.eval_every < step // self.eval_every)
            if self.bar is not None:
                self.bar.update(n)
                self.bar.set_postfix(episodes=counters["episodes"],
                                     sps=f"{(step - self.started_at) / max(time.time() - self.t0, 1e-9):.1f}",
                                     refresh=False)
            if step >= self.total_steps:
                break


def train_agent(cfg: dict[str, Any], make_env: Callable[[int], EnvBase] | None = None,
                buffer: TensorDictReplayBuffer | None = None) -> dict[str, Any]:
    """Train according to ``cfg`` and return the summary (see :class:`AgentTraining`)."""
    return AgentTraining(cfg, make_env, buffer).run()


__all__ = ["EVAL_FIELDS", "AgentTraining", "TrainingDiverged", "episode_returns", "episode_stats", "make_logger",
           "train_agent"]
