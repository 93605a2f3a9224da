"""Speed benchmarks, figures measured side by side in one run (never timing assertions in tests).

    python recipes/bench.py section=env out=bench_env.json

Sections live in ``recipes/bench_<section>.py`` with ``run(options) -> dict`` and ``table(dict) -> str``
(``format_table`` in ``bench_agent``).
Benchmark alone: a second heavy process on 2 cores slows torch calls 10x or more.
"""

from __future__ import annotations

import importlib
import os
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import hydra
import torch
from omegaconf import DictConfig, OmegaConf

SECTIONS = ("env", "agent", "backbone", "eval", "deploy")
#: sections whose logic lives in the library (lecrop_torchrl.bench.<section>)
LIBRARY_SECTIONS = ("deploy",)


def _machine() -> dict:
    return {"platform": platform.platform(), "processor": platform.processor(), "cpus": os.cpu_count(),
            "torch": torch.__version__, "threads": torch.get_num_threads(), "time": time.strftime("%Y-%m-%d %H:%M:%S")}


@hydra.main(config_path="config", config_name="bench", version_base="1.3")
def main(cfg: DictConfig) -> None:
    options = OmegaConf.to_container(cfg, resolve=True)
    names = SECTIONS if cfg.section == "all" else (cfg.section,)
    results = {}
    for name in names:
        if name not in SECTIONS:
            raise SystemExit(f"unknown section {name!r}; choose from {SECTIONS} or 'all'")
        try:
            module = importlib.import_module(f"lecrop_torchrl.bench.{name}" if name in LIBRARY_SECTIONS
                                             else f"bench_{name}")
        except ModuleNotFoundError as err:
            raise SystemExit(f"section {name!r} is not available yet ({err})") from None
        results[name] = module.run(options)
        table = getattr(module, "table", None) or module.format_table
        print(table(results[name]))
    results["machine"] = _machine()
    if cfg.out:
        from lecrop_torchrl.io import write_json_atomic

        write_json_atomic(results, cfg.out)
        print(f"wrote {cfg.out}")


if __name__ == "__main__":
    main()
