"""The environments an agent trains and is evaluated on: a dm_control suite task or a crop_row scenario."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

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

from lecrop_torchrl.envs import make_env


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
    """The crop_row env of ``env_cfg`` (``scenario``, ``perception``, scenario ``overrides``) with an ``is_init`` flag."""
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
