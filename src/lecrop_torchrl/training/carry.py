"""A training run that outlives its machine: its output folder packed into parts a git repository takes.

A seed of the shipped recipe (40 k env steps) takes about two hours on a 2-core machine, often longer than
the machine is held, and ``outputs/`` does not travel to the next machine. The resume checkpoint does not need the replay
buffer's transitions (``save_buffer=replay`` re-drives them from the episode log), but it still holds the
agent, its target networks and the optimiser's moments, about 37 MB in one file: more than the 25 MB a
repository file may be. :func:`pack_run` writes the run folder as a gzip'd tar split into parts of at most
``part_bytes``, with ``carry.json`` (each part's sha256 and the whole stream's); :func:`unpack_run` checks
every part and the stream before it writes anything back, so a resumed run never starts from a damaged
checkpoint. ``tarfile`` and ``hashlib`` do the work; the split is by hand because neither splits a stream.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import tarfile
import time
from pathlib import Path
from typing import Any

from lecrop_torchrl.io import write_json_atomic

__all__ = ["CarryError", "PART_BYTES", "pack_run", "unpack_run"]

PART_BYTES = 24_000_000  # under the 25 MB (10**6 bytes) a committed file may be
#: never packed: the memmap buffer (GBs; save_buffer=replay re-makes it) and rendered videos
SKIP_DIRS = ("buffer", "videos")
MANIFEST = "carry.json"


class CarryError(RuntimeError):
    """A packed run that cannot be unpacked (a missing or damaged part, a folder in the way)."""


def _files(run_dir: Path) -> list[Path]:
    out = []
    for path in sorted(run_dir.rglob("*")):
        rel = path.relative_to(run_dir)
        if path.is_file() and not any(part in SKIP_DIRS for part in rel.parts[:-1]) \
                and not path.name.startswith("."):  # atomic writers' temporary files
            out.append(rel)
    return out


def pack_run(run_dir: str | os.PathLike, dest: str | os.PathLike, *, part_bytes: int = PART_BYTES,
             provenance: dict[str, Any] | None = None) -> dict[str, Any]:
    """Pack ``run_dir`` into ``dest/part-NNN`` files of at most ``part_bytes`` and ``dest/carry.json``.

    Parts left in ``dest`` by an earlier pack are removed. Returns the manifest.
    """
    run_dir, dest = Path(run_dir), Path(dest)
    if not (run_dir / "checkpoint.pt").is_file():
        raise CarryError(f"pack_run: {run_dir} holds no checkpoint.pt (not a training run's folder?)")
    if part_bytes < 1:
        raise CarryError(f"pack_run: part_bytes must be positive, got {part_bytes}")
    files = _files(run_dir)
    stream = io.BytesIO()
    with tarfile.open(fileobj=stream, mode="w:gz", compresslevel=6) as tar:
        for rel in files:
            tar.add(run_dir / rel, arcname=str(rel), recursive=False)
    data = stream.getvalue()
    dest.mkdir(parents=True, exist_ok=True)
    for old in dest.glob("part-*"):
        old.unlink()
    parts = []
    for i, at in enumerate(range(0, len(data), part_bytes)):
        chunk = data[at:at + part_bytes]
        name = f"part-{i:03d}"
        (dest / name).write_bytes(chunk)
        parts.append({"name": name, "bytes": len(chunk), "sha256": hashlib.sha256(chunk).hexdigest()})
    manifest = {"run": run_dir.name, "files": [str(f) for f in files], "bytes": len(data),
                "sha256": hashlib.sha256(data).hexdigest(), "parts": parts,
                "packed_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"), **({"provenance": provenance} if provenance else {})}
    write_json_atomic(manifest, dest / MANIFEST)
    return manifest


def unpack_run(dest: str | os.PathLike, run_dir: str | os.PathLike, *, overwrite: bool = False) -> dict[str, Any]:
    """Check ``dest``'s parts against ``carry.json`` and write the run's files into ``run_dir``.

    Refuses (:class:`CarryError`, naming the part) a missing, short or altered part before anything is
    written, and a ``run_dir`` that already holds a ``checkpoint.pt`` unless ``overwrite``.
    """
    dest, run_dir = Path(dest), Path(run_dir)
    path = dest / MANIFEST
    if not path.is_file():
        raise CarryError(f"unpack_run: {path} does not exist (pack the run with recipes/carry_run.py action=pack)")
    manifest = json.loads(path.read_text())
    chunks = []
    for part in manifest["parts"]:
        part_path = dest / part["name"]
        if not part_path.is_file():
            raise CarryError(f"unpack_run: {part_path} is missing ({len(manifest['parts'])} parts in {path})")
        chunk = part_path.read_bytes()
        if len(chunk) != part["bytes"] or hashlib.sha256(chunk).hexdigest() != part["sha256"]:
            raise CarryError(f"unpack_run: {part_path} is not the part {path} describes "
                             f"({len(chunk)} bytes, expected {part['bytes']}; sha256 differs)")
        chunks.append(chunk)
    data = b"".join(chunks)
    if hashlib.sha256(data).hexdigest() != manifest["sha256"]:
        raise CarryError(f"unpack_run: the parts in {dest} join into a stream whose sha256 is not {path}'s")
    if (run_dir / "checkpoint.pt").exists() and not overwrite:
        raise CarryError(f"unpack_run: {run_dir / 'checkpoint.pt'} exists; pass overwrite=true to replace the "
                         "run's folder with the packed one")
    run_dir.mkdir(parents=True, exist_ok=True)
    with tarfile.open(fileobj=io.BytesIO(data), mode="r:gz") as tar:
        tar.extractall(run_dir, filter="data")  # "data": no absolute paths, links or devices
    return manifest
