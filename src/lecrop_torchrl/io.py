"""Atomic file writes: a reader (or a resumed run) never sees half a file.

Everything is written to a temporary file in the destination's folder and moved into place with
``os.replace`` (atomic on one file system); on any error the temporary file is removed.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any


def _default_file_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


_FILE_MODE = _default_file_mode()


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str = ".tmp") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it replaces ``path``, on error it is removed.

    ``suffix`` lets writers that choose a format from the file name (``np.savez`` appends ``.npz``) keep it.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, _FILE_MODE)  # mkstemp makes the file private (0600); outputs get the usual mode
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text_atomic(text: str, path: str | os.PathLike) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def write_json_atomic(data: Any, path: str | os.PathLike, *, indent: int | None = 2) -> Path:
    """JSON to ``path``; ``indent=None`` for compact files (run caches)."""
    return write_text_atomic(json.dumps(data, indent=indent), path)


def torch_save_atomic(obj: Any, path: str | os.PathLike) -> Path:
    import torch

    with atomic_path(path) as tmp:
        torch.save(obj, tmp)
    return Path(path)


class ChecksumError(ValueError):
    """A weights file does not match the sha256 its manifest records."""


def sha256_file(path: str | os.PathLike) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def verify_manifest_sha256(weights: str | os.PathLike) -> bool:
    """Check ``weights`` against the ``manifest.json`` beside it, where that manifest records its sha256.

    A manifest describes one weights file: ``manifest["weights"]`` names it (``model.pt`` when absent) and
    ``manifest["sha256"]`` is its digest. Returns whether a digest was checked; raises :class:`ChecksumError`
    (naming both files) when the file differs from what was shipped.
    """
    weights = Path(weights)
    manifest_path = weights.parent / "manifest.json"
    if not manifest_path.is_file():
        return False
    try:
        manifest = json.loads(manifest_path.read_text())
    except ValueError as err:
        raise ChecksumError(f"{manifest_path} is not valid JSON ({err}); cannot verify {weights}") from err
    if manifest.get("weights", "model.pt") != weights.name or "sha256" not in manifest:
        return False
    found = sha256_file(weights)
    if found != manifest["sha256"]:
        raise ChecksumError(f"{weights} does not match its manifest {manifest_path}: sha256 {found[:12]}... "
                            f"instead of {manifest['sha256'][:12]}... (the file was changed or replaced)")
    return True
