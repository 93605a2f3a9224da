"""Keep freed heap memory inside the process (glibc), so that training's large activations are not faulted in anew.

glibc's ``malloc`` serves blocks above ``M_MMAP_THRESHOLD`` (128 KiB at start, raised dynamically up to
32 MiB) with a fresh ``mmap`` and hands the top of the heap back to the kernel once more than
``M_TRIM_THRESHOLD`` of it is free. A TD-MPC2 update on heatmap observations allocates and frees tens of
MB of activations and gradients each time ([256, 3, 13442] observations, [5, 768, 512] Q activations), so
their pages are mapped and zero-filled again on every update; with both thresholds raised the page faults
nearly vanish and the update gets faster (``docs/performance.md``; ``recipes/bench.py section=agent
keep_freed_memory=false`` runs without it). PyTorch's
CPU tuning guides get the same effect by preloading jemalloc or tcmalloc; the environment variables ``MALLOC_MMAP_THRESHOLD_`` / ``MALLOC_TRIM_THRESHOLD_`` work too but
must be set before the process starts. This module sets the same two parameters with ``mallopt`` from
inside a running recipe instead. The price: memory freed by the process stays in its resident set.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import sys

__all__ = ["keep_freed_memory"]

# <malloc.h>: mallopt parameter numbers
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3


@functools.cache  # a process-wide setting: apply it once
def keep_freed_memory(threshold_bytes: int = 1 << 30) -> bool:
    """Serve blocks below ``threshold_bytes`` from the heap and never trim it below that; returns whether it applied.

    ``False`` (and nothing changes) where the C library is not glibc (macOS, musl) or refuses the values.
    """
    if threshold_bytes <= 0:
        raise ValueError(f"keep_freed_memory: threshold_bytes must be positive, got {threshold_bytes}")
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    value = min(int(threshold_bytes), 2**31 - 1)  # mallopt takes a C int
    return bool(mallopt(_M_MMAP_THRESHOLD, value)) and bool(mallopt(_M_TRIM_THRESHOLD, value))
