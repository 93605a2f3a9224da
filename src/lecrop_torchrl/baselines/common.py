"""Shared pieces of the geometric baselines: tuned-config loading and the perception default.

Tuning values live in ``baselines/config/<method>.yaml`` (shipped as package data); a factory loads its
file, deep-merges keyword overrides (``navigate.py method_options={controller: {horizon: 20}}``) and
rejects keys the file does not define, naming the file and the key.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import yaml

CONFIG_DIR = Path(__file__).resolve().parent / "config"


def _merge(base: dict, over: dict, where: str, source: Path) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if k not in out:
            raise KeyError(f"{source}: unknown option {where}{k!r}; known: {sorted(out)}")
        if isinstance(out[k], dict) and isinstance(v, dict):
            out[k] = _merge(out[k], v, f"{where}{k}.", source)
        elif out[k] is None or isinstance(v, dict) == isinstance(out[k], dict):
            out[k] = v
        else:
            raise TypeError(f"{source}: option {where}{k!r} must be a mapping, got {v!r}")
    return out


def load_config(name: str, config: str | Path | None = None, **overrides: Any) -> dict[str, Any]:
    """The config of baseline ``name`` (``config`` = another YAML path) with ``overrides`` merged in."""
    path = Path(config) if config is not None else CONFIG_DIR / f"{name}.yaml"
    if not path.is_file():
        raise FileNotFoundError(f"baseline config {path} not found")
    with open(path) as f:
        data = yaml.safe_load(f)
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping at the top level")
    return _merge(data, overrides, "", path)


def backbone_available() -> bool:
    """Whether the trained RowFollowNet weights are present (``checkpoints/rowfollownet/model.pt``)."""
    from lecrop_torchrl.paths import BACKBONE_DIR

    return (BACKBONE_DIR / "model.pt").is_file()


def default_visual_perception() -> str:
    """``"backbone"`` (the paper's setting) when its weights exist, else ``"analytic"``."""
    return "backbone" if backbone_available() else "analytic"


def warn_if_no_backbone(method: str) -> None:
    if not backbone_available():
        from lecrop_torchrl.paths import BACKBONE_DIR

        print(f"WARNING: {method}: RowFollowNet weights not found at {BACKBONE_DIR / 'model.pt'}; the method's "
              f"default perception is 'analytic' (surrogate heatmaps) instead of the paper's 'backbone'. "
              f"Pass perception=backbone once the weights exist.", flush=True)
