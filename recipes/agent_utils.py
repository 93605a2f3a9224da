"""Helpers for ``recipes/train_agent.py``: env factories, replay buffer, episode writer, evaluation.

Kept out of the library on purpose (recipes may import the library, never the reverse).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import torch
from tensordict import TensorDictBase
from torchrl.data import LazyMemmapStorage, LazyTensorStorage, SliceSampler, TensorDictReplayBuffer
from torchrl.envs import (
    CatTensors,
    Compose,
    DMControlEnv,
    DoubleToFloat,
    EnvBase,
    InitTracker,
    SerialEnv,
    TransformedEnv,
)
from torchrl.envs.utils import ExplorationType, set_exploration_type

#: Keys stored in the replay buffer (what ``TdMpc2Loss`` and the slice sampler need).
BUFFER_KEYS = [
    "observation",
    "action",
    ("next", "observation"),
    ("next", "reward"),
    ("next", "terminated"),
    ("next", "done"),
]


def make_dmc_env(task: str, *, seed: int, action_repeat: int = 2) -> TransformedEnv:
    """dm_control suite task ``"<domain>-<task>"`` with state observations concatenated to ``observation``."""
    if "-" not in task:
        raise ValueError(f"task={task!r}: expected '<domain>-<task>', e.g. 'cartpole-balance'")
    domain, name = task.split("-", 1)
    domain = domain.replace("-", "_")
    name = name.replace("-", "_")
    try:
        base = DMControlEnv(domain, name, frame_skip=action_repeat, from_pixels=False)
    except Exception as err:  # noqa: BLE001
        raise ValueError(f"task={task!r}: dm_control has no such suite task ({err})") from err
    base.set_seed(seed)
    obs_keys = [k for k in base.observation_spec.keys(True, True) if k != "pixels"]
    env = TransformedEnv(
        base, Compose(CatTensors(in_keys=obs_keys, out_key="observation", del_keys=True), DoubleToFloat(), InitTracker())
    )
    return env


def make_crop_row_env(env_cfg: dict[str, Any], *, seed: int) -> EnvBase:
    """The crop_row env from ``lecrop_torchrl.envs.make_env`` (imported lazily: built by issue 2)."""
    from lecrop_torchrl.envs import make_env  # noqa: PLC0415 - optional until the env lands

    overrides = dict(env_cfg.get("overrides") or {})
    env = make_env(env_cfg["scenario"], perception=env_cfg.get("perception", "analytic"), seed=seed, **overrides)
    if "is_init" not in env.observation_spec.keys():
        env = env.append_transform(InitTracker()) if isinstance(env, TransformedEnv) else TransformedEnv(env, InitTracker())
    return env


def env_factory(cfg: dict[str, Any]) -> Callable[[int], EnvBase]:
    """``seed -> env`` for ``cfg.env.name`` in {dmc, crop_row}."""
    env_cfg = cfg["env"]
    name = env_cfg["name"]
    if name == "dmc":
        return lambda seed: make_dmc_env(cfg["task"], seed=seed, action_repeat=int(env_cfg.get("action_repeat", 2)))
    if name == "crop_row":
        return lambda seed: make_crop_row_env(env_cfg, seed=seed)
    raise ValueError(f"env.name={name!r}: expected 'dmc' or 'crop_row'")


def make_buffer(
    capacity: int, horizon: int, batch_size: int, *, storage: str = "memory", scratch_dir: str | None = None
) -> TensorDictReplayBuffer:
    """Replay of whole episodes; samples ``[batch_size, horizon]`` sub-trajectories.

    ``horizon`` transitions carry ``horizon + 1`` observations (``observation`` and
    ``("next", "observation")``), i.e. the H+1-long slices TD-MPC2 trains on. The storage is
    allocated for ``capacity`` transitions at the first write: with the 13442-float crop-row
    observation that is ~107 kB per transition (10.7 GB per 1e5), so ``storage="memmap"``
    (files under ``scratch_dir``) or a smaller ``agent.buffer_size`` is needed there.
    """
    if storage == "memory":
        store = LazyTensorStorage(capacity)
    elif storage == "memmap":
        store = LazyMemmapStorage(capacity, scratch_dir=scratch_dir)
    else:
        raise ValueError(f"buffer_storage={storage!r}: expected 'memory' or 'memmap'")
    return TensorDictReplayBuffer(
        storage=store,
        sampler=SliceSampler(
            slice_len=horizon,
            end_key=("next", "done"),
            strict_length=True,
            output_layout="batch_time",
            truncated_key=None,
        ),
        batch_size=batch_size * horizon,
    )


class DriftingSeedEnv(TransformedEnv):
    """``TransformedEnv`` whose ``rand_action`` (what TorchRL collectors call for their ``init_random_frames``)
    drifts: each episode draws a bias ``b ~ U(-drift, drift)`` per action dimension and every step acts
    ``clip(b + N(0, noise))``.

    Why: the crop-row env low-pass filters commands (``a~ = 0.3 a + 0.7 a~``), which averages uniform random
    steering out, so uniform seed steps almost never reach a row: 2000 of them ended 10 episodes, and the
    termination head and Q never saw a collision. A steady steering bias drives into the rows within tens of
    steps (or, with a small ``b``, along them). ``rand_action`` is the TorchRL hook for an env's own random
    policy; the bias is redrawn wherever ``is_init`` (``InitTracker``) is set: the env was reset.
    """

    def __init__(self, env: EnvBase, *transforms, drift: float, noise: float = 0.3) -> None:
        super().__init__(env, *transforms)
        if drift <= 0:
            raise ValueError(f"seed_drift must be > 0 (got {drift}); 0 means TorchRL's uniform seed actions")
        self.drift, self.noise = float(drift), float(noise)
        self._bias: torch.Tensor | None = None

    def rand_action(self, tensordict: TensorDictBase | None = None) -> TensorDictBase:
        # the global torch RNG, so that a checkpoint's saved RNG state covers these draws too
        spec = self.full_action_spec[self.action_key]
        if tensordict is None:
            tensordict = self.reset()
        mid, half = (spec.space.high + spec.space.low) / 2, (spec.space.high - spec.space.low) / 2
        bias = mid + (torch.rand(spec.shape) * 2 - 1) * self.drift * half
        is_init = tensordict.get("is_init", None)
        if self._bias is None:
            self._bias = bias
        elif is_init is not None:  # redraw where an episode starts (one row per env of a batched env)
            self._bias = torch.where(is_init.reshape(spec.shape[:-1] + (1,)), bias, self._bias)
        action = self._bias + torch.randn(spec.shape) * self.noise * half
        tensordict.set(self.action_key, torch.clamp(action, spec.space.low, spec.space.high).to(spec.dtype))
        return tensordict


class EpisodeWriter:
    """Holds each env's episode in progress and writes it to the buffer only once it ends.

    TorchRL collectors would otherwise write every frame at once, so the episode in
    progress would get a full share of each uniform slice batch; TD-MPC2's reference code
    adds only finished episodes, which is what this does.
    """

    def __init__(self, buffer: TensorDictReplayBuffer) -> None:
        self.buffer = buffer
        self.pending: list[TensorDictBase] = []
        self.episodes = 0

    def add(self, step: TensorDictBase) -> list[float]:
        """Add one transition (batch ``[1]`` or ``[]``); returns the returns of episodes it ended."""
        step = step.reshape(-1)[0].select(*BUFFER_KEYS).clone()
        self.pending.append(step)
        if not bool(step["next", "done"].any()):
            return []
        episode = torch.stack(self.pending, 0).contiguous()
        self.pending = []
        self.buffer.extend(episode)
        self.episodes += 1
        return [float(episode["next", "reward"].sum())]


@torch.no_grad()
def evaluate(env: EnvBase, policy: Callable, *, max_steps: int) -> list[float]:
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


def eval_env_factory(cfg: dict[str, Any], factory: Callable[[int], EnvBase]) -> Callable[[int], EnvBase]:
    """``seed -> env`` of the periodic evaluation: ``factory`` itself, or for crop_row the training scenario
    with ``cfg.eval_overrides`` (scenario fields, e.g. the field's terrain) on top of ``cfg.env.overrides``."""
    extra = dict(cfg.get("eval_overrides") or {})
    if not extra:
        return factory
    if cfg["env"]["name"] != "crop_row":
        raise ValueError(f"eval_overrides={extra}: only env=crop_row evaluates in a changed scenario")
    env_cfg = {**cfg["env"], "overrides": {**(cfg["env"].get("overrides") or {}), **extra}}
    return lambda seed: make_crop_row_env(env_cfg, seed=seed)


def make_eval_env(factory: Callable[[int], EnvBase], n: int, seed: int, primer: Callable[[], Any]) -> EnvBase:
    """``n`` envs stepped together (one batched planner call per step)."""
    env = SerialEnv(n, [(lambda i=i: factory(seed + i)) for i in range(n)])
    return TransformedEnv(env, primer())


def plot_eval_curve(csv_path: str, png_path: str, *, title: str = "", threshold: float | None = None) -> None:
    """Eval return (mean ± std over episodes, min/max band) against env steps (``step``), from ``eval.csv``."""
    import csv as _csv

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with open(csv_path, newline="") as f:
        rows = list(_csv.DictReader(f))
    x = [int(r["step"]) for r in rows]
    mean = [float(r["return_mean"]) for r in rows]
    std = [float(r["return_std"]) for r in rows]
    lo = [float(r["return_min"]) for r in rows]
    hi = [float(r["return_max"]) for r in rows]
    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=120)
    ax.fill_between(x, lo, hi, alpha=0.15, label="min-max")
    ax.fill_between(x, [m - s for m, s in zip(mean, std, strict=True)], [m + s for m, s in zip(mean, std, strict=True)], alpha=0.3, label="±1 std")
    ax.plot(x, mean, marker="o", label=f"eval return (mean of {rows[0]['episodes'] if rows else '?'} episodes)")
    if threshold is not None:
        ax.axhline(threshold, color="k", ls="--", lw=0.8, label=f"{threshold:g}")
    ax.set_xlabel("env steps (env.step calls, as TD-MPC2 and TorchRL count them)")
    ax.set_ylabel("return")
    ax.set_ylim(0, 1000)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=7)
    fig.tight_layout()
    fig.savefig(png_path)
    plt.close(fig)


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description="plot an eval.csv written by train_agent.py")
    parser.add_argument("csv")
    parser.add_argument("png")
    parser.add_argument("--title", default="")
    parser.add_argument("--threshold", type=float, default=None)
    args = parser.parse_args()
    plot_eval_curve(args.csv, args.png, title=args.title, threshold=args.threshold)
