"""Carry a training run to the next machine: its output folder packed into committed parts, and back.

    python recipes/carry_run.py action=pack run=outputs/train_agent/lecropfollow-s0 dest=runs/lecropfollow-s0
    python recipes/carry_run.py action=unpack dest=runs/lecropfollow-s0 run=outputs/train_agent/lecropfollow-s0
    python recipes/train_lecropfollow.py <the run's overrides> resume=true

``pack`` writes ``dest/part-NNN`` (each under 25 MB) and ``dest/carry.json`` (sha256 of every part);
``unpack`` checks them all before writing ``run`` (:mod:`lecrop_torchrl.training.carry`).
"""

from __future__ import annotations

import hydra
from omegaconf import DictConfig, OmegaConf

from lecrop_torchrl.provenance import provenance
from lecrop_torchrl.training.carry import CarryError, pack_run, unpack_run


@hydra.main(config_path="config", config_name="carry_run", version_base="1.3")
def main(cfg: DictConfig) -> None:
    try:
        if cfg.action == "pack":
            m = pack_run(cfg.run, cfg.dest, part_bytes=int(cfg.part_mb * 10**6),
                         provenance=provenance(OmegaConf.to_container(cfg, resolve=True)))
            print(f"carry_run: packed {len(m['files'])} files of {cfg.run} into {len(m['parts'])} parts "
                  f"({m['bytes'] / 1e6:.1f} MB) in {cfg.dest}")
        elif cfg.action == "unpack":
            m = unpack_run(cfg.dest, cfg.run, overwrite=bool(cfg.overwrite))
            print(f"carry_run: unpacked {len(m['files'])} files into {cfg.run} (packed {m['packed_at']}); "
                  "resume with the run's command and resume=true")
        else:
            raise SystemExit(f"carry_run: action must be pack or unpack, got {cfg.action!r}")
    except CarryError as err:
        raise SystemExit(str(err)) from None


if __name__ == "__main__":
    main()
