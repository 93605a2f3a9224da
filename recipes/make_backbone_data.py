"""Render RowFollowNet training data (flowering + harvested) and the out-of-distribution cylinders set.

    python recipes/make_backbone_data.py out=outputs/backbone_data seed=0
"""

from __future__ import annotations

import hydra
from omegaconf import DictConfig, OmegaConf

from lecrop_torchrl.envs import make_env
from lecrop_torchrl.perception.dataset import DataConfig, render_dataset


@hydra.main(config_path="config", config_name="make_backbone_data", version_base="1.3")
def main(cfg: DictConfig) -> None:
    raw = OmegaConf.to_container(cfg, resolve=True)
    raw.pop("hydra", None)
    raw = {k: tuple(v) if isinstance(v, list) else v for k, v in raw.items()}
    print(f"wrote {render_dataset(DataConfig(**raw), make_env)}")


if __name__ == "__main__":
    main()
