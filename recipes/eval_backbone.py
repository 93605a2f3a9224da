"""Held-out errors of RowFollowNet weights on a rendered data set, per stage and condition.

    python recipes/eval_backbone.py data=outputs/backbone_data_realism weights=checkpoints/rowfollownet out=outputs/eval_bb.json

Compares backbones on the same frames (e.g. the shipped one on renders of a new field): keypoint error (heatmap
pixels), heading and offset error of the keypoint geometry, per-channel entropy (``perception/metrics.py``).
"""

from __future__ import annotations

import hydra
import torch
from omegaconf import DictConfig, OmegaConf

from lecrop_torchrl.io import sha256_file, write_json_atomic
from lecrop_torchrl.perception.backbone import load_backbone
from lecrop_torchrl.perception.dataset import load_split
from lecrop_torchrl.perception.metrics import format_metrics, heatmap_metrics
from lecrop_torchrl.perception.training import predict
from lecrop_torchrl.provenance import provenance


@hydra.main(config_path="config", config_name="eval_backbone", version_base="1.3")
def main(cfg: DictConfig) -> None:
    torch.set_num_threads(int(cfg.threads))
    try:
        data = load_split(cfg.data, cfg.split, tuple(cfg.stages))
    except FileNotFoundError as err:
        raise SystemExit(f"eval_backbone: {err}") from err
    model = load_backbone(cfg.weights)
    metrics = heatmap_metrics(predict(model, data["images"], bf16=False), data)
    print(f"{cfg.weights} on {cfg.data} ({cfg.split}, {len(data['images'])} frames)")
    print(format_metrics(metrics))
    if cfg.out:
        model_path = cfg.weights if str(cfg.weights).endswith(".pt") else f"{cfg.weights}/model.pt"
        write_json_atomic({"metrics": metrics, "weights": str(cfg.weights), "weights_sha256": sha256_file(model_path),
                           "provenance": provenance(OmegaConf.to_container(cfg, resolve=True))}, cfg.out)
        print(f"wrote {cfg.out}")


if __name__ == "__main__":
    main()
