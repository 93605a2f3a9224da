"""``bench.py section=backbone``: RowFollowNet ms per frame, batch 1 and 16, fp32 vs bf16 autocast, and the
bf16 path's agreement with fp32 (argmax keypoints, heatmap-pixel distance)."""

from __future__ import annotations

import statistics
import time

import numpy as np
import torch

from lecrop_torchrl.paths import BACKBONE_DIR
from lecrop_torchrl.perception.analytic import heatmap_argmax
from lecrop_torchrl.perception.backbone import RowFollowNet, load_backbone


def _ms_per_frame(model, x, bf16: bool, repeats: int) -> float:
    times = []
    with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
        model(x)
        for _ in range(repeats):
            t0 = time.perf_counter()
            model(x)
            times.append((time.perf_counter() - t0) * 1e3 / len(x))
    return statistics.median(times)


def measure(options: dict) -> dict:
    torch.set_num_threads(int(options.get("threads", 2)))
    repeats = int(options.get("repeats", 5))
    weights = BACKBONE_DIR / "model.pt"
    model = load_backbone(weights) if weights.is_file() else RowFollowNet(width=32, head=48).eval()
    gen = torch.Generator().manual_seed(0)
    out = {"weights": str(weights) if weights.is_file() else "random init (no shipped weights)",
           "threads": torch.get_num_threads(), "ms_per_frame": {}}
    for batch in (1, 16):
        x = torch.randint(0, 255, (batch, 224, 320, 3), dtype=torch.uint8, generator=gen)
        for bf16 in (False, True):
            out["ms_per_frame"][f"batch{batch}_{'bf16' if bf16 else 'fp32'}"] = round(_ms_per_frame(model, x, bf16, repeats), 2)
    x = torch.randint(0, 255, (16, 224, 320, 3), dtype=torch.uint8, generator=gen)
    with torch.no_grad():
        h32 = model(x).numpy()
        with torch.autocast("cpu", dtype=torch.bfloat16):
            h16 = model(x).float().numpy()
    diff = np.linalg.norm(heatmap_argmax(h32) - heatmap_argmax(h16), axis=-1) / 4
    out["bf16_vs_fp32_argmax_px"] = {"median": float(np.median(diff)), "max": float(diff.max())}
    out["fps_batch1_best"] = round(1e3 / min(out["ms_per_frame"]["batch1_fp32"], out["ms_per_frame"]["batch1_bf16"]), 1)
    return out


def table(r: dict) -> str:
    lines = [f"RowFollowNet ({r['weights']}), {r['threads']} threads"]
    for k, v in r["ms_per_frame"].items():
        lines.append(f"  {k:<14} {v:>8.2f} ms/frame  ({1e3 / v:.1f} frames/s)")
    lines.append(f"  bf16 vs fp32 argmax distance [heatmap px]: median {r['bf16_vs_fp32_argmax_px']['median']:.2f}, "
                 f"max {r['bf16_vs_fp32_argmax_px']['max']:.2f}")
    return "\n".join(lines)
