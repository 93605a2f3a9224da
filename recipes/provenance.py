"""The git commit a recipe's outputs record (manifests, reports)."""

from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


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
