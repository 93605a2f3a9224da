"""Speed benchmarks, figures measured side by side in one run (never timing assertions in tests).

    python recipes/bench.py section=env out=bench_env.json

Sections are the modules of ``lecrop_torchrl.bench`` (``measure(options) -> dict``, ``table(dict) -> str``).
Benchmark alone: a second heavy process on 2 cores slows torch calls 10x or more.
"""

from __future__ import annotations

import importlib
import os
import platform
import time

import hydra
import torch
from omegaconf import DictConfig, OmegaConf

from lecrop_torchrl.bench import SECTIONS
from lecrop_torchrl.bench.common import cpu_name
from lecrop_torchrl.io import write_json_atomic
from lecrop_torchrl.provenance import provenance


def _machine() -> dict:
    return {"platform": platform.platform(), "cpu": cpu_name(), "cpus": os.cpu_count(),
            "torch": torch.__version__, "threads": torch.get_num_threads(), "time": time.strftime("%Y-%m-%d %H:%M:%S")}


@hydra.main(config_path="config", config_name="bench", version_base="1.3")
def main(cfg: DictConfig) -> None:
    options = OmegaConf.to_container(cfg, resolve=True)
    names = SECTIONS if cfg.section == "all" else (cfg.section,)
    unknown = [n for n in names if n not in SECTIONS]
    if unknown:
        raise SystemExit(f"bench: unknown section {unknown[0]!r}; choose from {SECTIONS} or 'all'")
    results = {}
    for name in names:
        module = importlib.import_module(f"lecrop_torchrl.bench.{name}")
        results[name] = module.measure(options)
        print(module.table(results[name]))
    results["machine"] = _machine()
    results["provenance"] = provenance(options)
    if cfg.out:
        write_json_atomic(results, cfg.out)
        print(f"wrote {cfg.out}")


if __name__ == "__main__":
    main()
