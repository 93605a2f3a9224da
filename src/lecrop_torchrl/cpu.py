"""What this CPU can do fast: whether it multiplies bf16 natively (the project's bf16 paths only pay off there)."""

from __future__ import annotations

import functools
import warnings


@functools.cache  # the flags do not change while the process runs: read them once
def native_bf16(cpuinfo: str = "/proc/cpuinfo") -> bool:
    """Whether this CPU multiplies bf16 natively (the ``amx_bf16`` or ``avx512_bf16`` flag; Linux).

    Without it oneDNN emulates bf16 matmuls and the bf16 path is slower than fp32 (``docs/performance.md``).
    """
    try:
        with open(cpuinfo) as f:
            flags = next((line.split(":", 1)[1].split() for line in f if line.startswith("flags")), [])
    except OSError:
        return False
    return "amx_bf16" in flags or "avx512_bf16" in flags


def warn_emulated_bf16(what: str) -> None:
    """Warn that ``what`` runs bf16 on a CPU that emulates it (see :func:`native_bf16`)."""
    if not native_bf16():
        warnings.warn(f"{what}: this CPU has no native bf16 matmuls (no amx_bf16 / avx512_bf16 flag); "
                      "bf16 is emulated and slower than fp32 here", RuntimeWarning, stacklevel=3)
