"""Render RowFollowNet training data (flowering + harvested) and the out-of-distribution cylinders set.

    python recipes/make_backbone_data.py out=outputs/backbone_data seed=0
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import hydra  # noqa: E402
from omegaconf import DictConfig, OmegaConf  # noqa: E402

from lecrop_torchrl.perception.dataset import DataConfig, render_dataset  # noqa: E402


@hydra.main(config_path="config", config_name="make_backbone_data", version_base="1.3")
def main(cfg: DictConfig) -> None:
    raw = OmegaConf.to_container(cfg, resolve=True)
    raw.pop("hydra", None)
    raw = {k: tuple(v) if isinstance(v, list) else v for k, v in raw.items()}
    print(f"wrote {render_dataset(DataConfig(**raw))}")


if __name__ == "__main__":
    main()
