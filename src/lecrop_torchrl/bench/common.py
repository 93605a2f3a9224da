"""Helpers the benchmark sections share: timing and the machine's description."""

from __future__ import annotations

import platform
import statistics
import time
from pathlib import Path


def median_ms(fn, reps: int, warmup: int = 2) -> float:
    """Median ms per call of ``fn`` over ``reps`` calls, after ``warmup`` untimed ones."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t) * 1e3)
    return statistics.median(times)


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()
