"""Train RowFollowNet on the field-like stages only and ship it (weights + manifest with metrics).

    python recipes/make_backbone_data.py
    python recipes/train_backbone.py minutes=40
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import hydra
import torch
from omegaconf import DictConfig, OmegaConf

from lecrop_torchrl.cpu import native_bf16
from lecrop_torchrl.perception.backbone import RowFollowNet, save_backbone
from lecrop_torchrl.perception.dataset import CONDITIONS, condition_of, load_split
from lecrop_torchrl.perception.metrics import format_metrics, heatmap_metrics
from lecrop_torchrl.perception.training import predict, train, use_bf16
from lecrop_torchrl.provenance import git_commit


@hydra.main(config_path="config", config_name="train_backbone", version_base="1.3")
def main(cfg: DictConfig) -> None:
    torch.set_num_threads(cfg.threads)
    train_data = load_split(cfg.data, "train", tuple(cfg.train_stages))
    if cfg.exclude_gap_frames:
        # The paper's RowFollowNet learned from field rows where long gaps are rare; frames whose near-field
        # row evidence is mostly missing stay out of training, so a long gap is out of distribution for it.
        keep = condition_of(train_data["visibility"], train_data["occlusion"]) != CONDITIONS.index("gap")
        print(f"exclude_gap_frames: training on {keep.sum()} of {len(keep)} frames")
        train_data = {k: v[keep] for k, v in train_data.items()}
    heldout = load_split(cfg.data, "heldout", tuple(cfg.eval_stages))
    print(f"train frames {len(train_data['images'])}, held-out frames {len(heldout['images'])}")
    model = RowFollowNet(width=cfg.model.width, head=cfg.model.head, input_size=tuple(cfg.model.input_size))
    bf16 = use_bf16(cfg.bf16)
    print(f"bf16 autocast: {bf16} (bf16={cfg.bf16}, native bf16 on this CPU: {native_bf16()})")
    t0 = time.time()
    history = train(model, train_data, minutes=cfg.minutes, batch_size=cfg.batch_size, lr=cfg.lr,
                    weight_decay=cfg.weight_decay, sigma=cfg.sigma, bf16=bf16, seed=cfg.seed,
                    log=lambda e, loss: print(f"epoch {e}: loss {loss:.4f}"))
    train_s = time.time() - t0
    metrics = heatmap_metrics(predict(model, heldout["images"], bf16=False), heldout)
    print(format_metrics(metrics))
    manifest = {
        "config": OmegaConf.to_container(cfg, resolve=True), "commit": git_commit(),
        "training_seconds": round(train_s, 1), "history": history,
        "train_frames": int(len(train_data["images"])), "heldout_frames": int(len(heldout["images"])),
        "parameters": int(sum(p.numel() for p in model.parameters())),
        "metrics_heldout": metrics,
        "machine": {"cpus": os.cpu_count(), "torch": torch.__version__, "native_bf16": native_bf16(), "bf16_autocast": bf16},
        "data_manifest": json.loads((Path(cfg.data) / "manifest.json").read_text())["config"],
    }
    path = save_backbone(model, cfg.out, manifest)
    print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB) in {train_s / 60:.1f} min of training")


if __name__ == "__main__":
    main()
