"""A run packed into parts comes back byte for byte; a damaged or missing part is refused by name."""

from __future__ import annotations

import os

import pytest

from lecrop_torchrl.training.carry import CarryError, pack_run, unpack_run


def _run(tmp_path):
    run = tmp_path / "outputs" / "run-s0"
    (run / "logs" / "scalars").mkdir(parents=True)
    (run / "buffer").mkdir()
    (run / "checkpoint.pt").write_bytes(os.urandom(5000))  # incompressible, as float weights are
    (run / "best.pt").write_bytes(os.urandom(1200))
    (run / "eval.csv").write_text("agent_step,return\n2000,28.8\n")
    (run / "logs" / "scalars" / "loss.csv").write_text("1,0.5\n")
    (run / "buffer" / "obs.memmap").write_bytes(b"\0" * 100)  # never packed
    (run / ".checkpoint.pt.x.tmp").write_bytes(b"half")         # an atomic writer's temporary file
    return run


def test_pack_unpack_round_trip_in_parts(tmp_path):
    run = _run(tmp_path)
    m = pack_run(run, tmp_path / "runs" / "run-s0", part_bytes=2048)
    assert len(m["parts"]) >= 3 and all(p["bytes"] <= 2048 for p in m["parts"])
    assert sorted(m["files"]) == ["best.pt", "checkpoint.pt", "eval.csv", "logs/scalars/loss.csv"]
    back = tmp_path / "elsewhere" / "run-s0"
    unpack_run(tmp_path / "runs" / "run-s0", back)
    for rel in m["files"]:
        assert (back / rel).read_bytes() == (run / rel).read_bytes()
    assert not (back / "buffer").exists() and not (back / ".checkpoint.pt.x.tmp").exists()
    # a second pack with fewer parts leaves no stale part behind
    m2 = pack_run(run, tmp_path / "runs" / "run-s0", part_bytes=10**6)
    assert sorted(p.name for p in (tmp_path / "runs" / "run-s0").glob("part-*")) == ["part-000"]
    assert len(m2["parts"]) == 1


def test_damaged_missing_part_and_occupied_folder_are_refused(tmp_path):
    run = _run(tmp_path)
    dest = tmp_path / "runs" / "run-s0"
    pack_run(run, dest, part_bytes=2048)
    part = dest / "part-001"
    good = part.read_bytes()
    part.write_bytes(bytes([good[0] ^ 1]) + good[1:])
    with pytest.raises(CarryError, match="part-001 is not the part"):
        unpack_run(dest, tmp_path / "back")
    assert not (tmp_path / "back").exists()  # nothing written before every part checks out
    part.unlink()
    with pytest.raises(CarryError, match="part-001 is missing"):
        unpack_run(dest, tmp_path / "back")
    part.write_bytes(good)
    with pytest.raises(CarryError, match="checkpoint.pt exists"):
        unpack_run(dest, run)
    unpack_run(dest, run, overwrite=True)
    with pytest.raises(CarryError, match="holds no checkpoint.pt"):
        pack_run(tmp_path / "nothing", dest)


def test_committed_runs_match_their_manifests():
    """Every run carried in the repository (``runs/*/carry.json``) has all its parts, each under 25 MB and with the
    sha256 its manifest records: the next machine can resume from it."""
    import json
    from pathlib import Path

    from lecrop_torchrl.io import sha256_file

    root = Path(__file__).resolve().parents[1] / "runs"
    for manifest in sorted(root.glob("*/carry.json")):
        m = json.loads(manifest.read_text())
        assert "checkpoint.pt" in m["files"], manifest
        for part in m["parts"]:
            path = manifest.parent / part["name"]
            assert path.stat().st_size == part["bytes"] < 25e6, path
            assert sha256_file(path) == part["sha256"], path
