"""Training RowFollowNet on rendered frames: spatial cross-entropy to Gaussian keypoint targets."""

from __future__ import annotations

import math
import time

import numpy as np
import torch
import torch.nn.functional as F
from tqdm import tqdm

from lecrop_torchrl.cpu import native_bf16
from lecrop_torchrl.perception.analytic import HEATMAP_SHAPE, IMAGE_TO_HEATMAP
from lecrop_torchrl.perception.backbone import RowFollowNet

_V = torch.arange(HEATMAP_SHAPE[1]) + 0.5
_U = torch.arange(HEATMAP_SHAPE[2]) + 0.5


def use_bf16(setting) -> bool:
    """``bf16`` of the config: ``true`` / ``false``, or ``auto``: only where the CPU multiplies bf16 natively
    (emulated bf16 autocast makes a training step slower than fp32: ``docs/performance.md``)."""
    if setting == "auto":
        return native_bf16()
    if isinstance(setting, bool):
        return setting
    raise ValueError(f"bf16={setting!r}: expected true, false or auto")


def target_heatmaps(keypoints: torch.Tensor, sigma: float) -> torch.Tensor:
    """Normalised Gaussian targets [B,3,56,80] at image-pixel keypoints [B,3,2] (clipped to the grid)."""
    kp = keypoints / IMAGE_TO_HEATMAP
    u = kp[..., 0].clamp(0.5, HEATMAP_SHAPE[2] - 0.5)
    v = kp[..., 1].clamp(0.5, HEATMAP_SHAPE[1] - 0.5)
    gu = torch.exp(-((_U - u[..., None]) ** 2) / (2 * sigma**2))
    gv = torch.exp(-((_V - v[..., None]) ** 2) / (2 * sigma**2))
    g = gv[..., :, None] * gu[..., None, :]
    return g / g.sum((-2, -1), keepdim=True)


def augment(images: torch.Tensor, keypoints: torch.Tensor, gen: torch.Generator):
    """Horizontal flip (mirrors u, swaps the left/right channels) and photometric jitter, on uint8 NHWC."""
    x = images.float() / 255.0
    kp = keypoints.clone()
    flip = torch.rand(len(x), generator=gen) < 0.5
    if flip.any():
        x[flip] = x[flip].flip(-2)
        kp[flip, :, 0] = 320.0 - kp[flip, :, 0]
        kp[flip] = kp[flip][:, [0, 2, 1]]
    b = 1.0 + 0.25 * (torch.rand(len(x), 1, 1, 1, generator=gen) * 2 - 1)
    c = 1.0 + 0.25 * (torch.rand(len(x), 1, 1, 1, generator=gen) * 2 - 1)
    tint = 1.0 + 0.06 * (torch.rand(len(x), 1, 1, 3, generator=gen) * 2 - 1)
    mean = x.mean((1, 2, 3), keepdim=True)
    x = ((x - mean) * c + mean) * b * tint
    return x.clamp(0, 1), kp


def spatial_cross_entropy(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean over batch and channels of -sum(target * log softmax(logits)) over the grid."""
    logp = F.log_softmax(logits.flatten(-2).float(), -1)
    return -(target.flatten(-2) * logp).sum(-1).mean()


@torch.no_grad()
def predict(model: RowFollowNet, images: np.ndarray, batch: int = 64, bf16: bool = False) -> np.ndarray:
    """Heatmaps [N,3,56,80] for uint8 images [N,h,w,3]."""
    model.eval()
    out = []
    for i in range(0, len(images), batch):
        x = torch.from_numpy(images[i:i + batch])
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            out.append(model(x).float().numpy())
    return np.concatenate(out)


def train(model: RowFollowNet, train_data: dict, *, minutes: float, batch_size: int = 32, lr: float = 2e-3,
          weight_decay: float = 1e-4, sigma: float = 1.5, bf16: bool = True, seed: int = 0,
          max_epochs: int = 1000, log=None) -> dict:
    """Train until ``minutes`` or ``max_epochs``; returns a history (loss per epoch, time, steps).

    The learning-rate schedule is a cosine over the *time* budget, so a run always ends annealed.
    """
    torch.manual_seed(seed)
    gen = torch.Generator().manual_seed(seed)
    images = torch.from_numpy(train_data["images"])
    keypoints = torch.from_numpy(train_data["keypoints"]).float()
    opt = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=weight_decay)
    budget, t0 = minutes * 60.0, time.time()
    history, step, n = {"epoch_loss": []}, 0, len(images)
    if n == 0:
        raise ValueError("no training frames")
    batch_size = min(batch_size, n)
    bar = tqdm(total=int(budget), desc="training RowFollowNet", unit="s")
    for epoch in range(max_epochs):
        model.train()
        perm = torch.randperm(n, generator=gen)
        losses = []
        for i in range(0, n - batch_size + 1, batch_size):
            frac = min((time.time() - t0) / budget, 1.0)
            for g in opt.param_groups:
                g["lr"] = lr * (min(1.0, step / 100) * 0.5 * (1 + math.cos(math.pi * frac)))
            idx = perm[i:i + batch_size]
            x, kp = augment(images[idx], keypoints[idx], gen)
            x = (x.permute(0, 3, 1, 2) - model.mean) / model.std
            with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
                logits = model.logits(x)
            loss = spatial_cross_entropy(logits, target_heatmaps(kp, sigma))
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            losses.append(loss.item())
            step += 1
            bar.n = min(int(time.time() - t0), int(budget))
            bar.set_postfix(epoch=epoch, loss=f"{np.mean(losses[-20:]):.3f}")
            if frac >= 1.0:
                break
        history["epoch_loss"].append(float(np.mean(losses)))
        if log is not None:
            log(epoch, history["epoch_loss"][-1])
        if time.time() - t0 >= budget:
            break
    bar.close()
    history.update(steps=step, epochs=len(history["epoch_loss"]), seconds=round(time.time() - t0, 1))
    return history
