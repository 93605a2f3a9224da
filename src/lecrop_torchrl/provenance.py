"""What made an output: the commit, the resolved config and the scenario overrides.

Every ``summary.json``, report and manifest records :func:`provenance`, so that two result folders that differ
only by their conditions can be told apart from their own files.
"""

from __future__ import annotations

import platform
import subprocess
import sys
import time
from collections.abc import Mapping
from typing import Any

from lecrop_torchrl.paths import ROOT


def git_commit(*, short: bool = False, mark_dirty: bool = False) -> str:
    """``HEAD`` of the checkout (``"unknown"`` outside git); ``+dirty`` appended for tracked changes if asked."""

    def git(*args: str) -> str:
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()

    try:
        sha = git("rev-parse", *(["--short"] if short else []), "HEAD")
        dirty = mark_dirty and bool(git("status", "--porcelain", "--untracked-files=no"))
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return sha + ("+dirty" if dirty else "")


def provenance(config: Mapping[str, Any] | None = None, *, overrides: Mapping[str, Any] | None = None,
               seeds: Any = None) -> dict[str, Any]:
    """The record an output carries: commit (``+dirty`` when tracked files differ), the command line, the
    resolved ``config``, the scenario ``overrides`` applied on top of the task files, the ``seeds``, and when."""
    record: dict[str, Any] = {
        "commit": git_commit(mark_dirty=True),
        "command": " ".join([sys.argv[0].rsplit("/", 1)[-1], *sys.argv[1:]]),
        "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "python": platform.python_version(),
    }
    if config is not None:
        record["config"] = _plain(config)
    record["scenario_overrides"] = _plain(overrides or {})
    if seeds is not None:
        record["seeds"] = _plain(seeds)
    return record


def _plain(value: Any) -> Any:
    """OmegaConf containers and tuples as plain JSON types."""
    try:
        from omegaconf import DictConfig, ListConfig, OmegaConf

        if isinstance(value, DictConfig | ListConfig):
            return OmegaConf.to_container(value, resolve=True)
    except ImportError:  # pragma: no cover - hydra is a dependency
        pass
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value
