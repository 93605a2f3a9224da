"""lecrop_torchrl.allocator: freed heap memory is reused instead of being mapped and faulted in again."""

import subprocess
import sys

import pytest

_PROBE = """
import resource, sys, torch
from lecrop_torchrl.allocator import keep_freed_memory
if sys.argv[1] == "keep":
    assert keep_freed_memory()
faults = lambda: resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(10):  # warm-up: the heap settles at the block's size
    torch.ones(16 * 2**20)  # 64 MiB, above glibc's largest dynamic mmap threshold (32 MiB)
before = faults()
for _ in range(10):
    torch.ones(16 * 2**20)
print(faults() - before)
"""


def _faults(mode: str) -> int:
    proc = subprocess.run([sys.executable, "-c", _PROBE, mode], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return int(proc.stdout.split()[-1])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc mallopt")
def test_keep_freed_memory_stops_refaulting_large_blocks():
    default, kept = _faults("default"), _faults("keep")
    assert default > 1000  # each 64 MiB block freshly mapped: thousands of page faults
    assert kept < default / 10


def test_keep_freed_memory_rejects_a_bad_threshold():
    from lecrop_torchrl.allocator import keep_freed_memory

    with pytest.raises(ValueError, match="must be positive"):
        keep_freed_memory(0)
