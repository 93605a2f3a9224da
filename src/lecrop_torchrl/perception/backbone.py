"""RowFollowNet: a ResNet-18 encoder with an upsampling head -> 3 spatial distributions at 56x80.

The paper (after CropFollow++) uses a ResNet-18 backbone whose output heatmap has a vanishing-point, a
left-row and a right-row channel. PyPI's torchvision does not import beside this machine's CPU torch and no
pretrained weights can be downloaded, so the ResNet-18 is written here (the standard BasicBlock layout,
[2, 2, 2, 2] blocks, 64-512 channels) and trained from scratch by ``recipes/train_backbone.py``.

The head is a small feature pyramid: layer4 is upsampled step by step and merged with layer3, layer2,
layer1 and the stem (lateral 1x1 convs), ending at the stem's resolution. With the CPU-default input of
112x160 (the 224x320 camera image downsampled 2x) the stem runs at 56x80, exactly the heatmap grid; any
other input size is resized to it. Each channel is a spatial softmax, so it sums to 1 like the surrogate.
"""

from __future__ import annotations

from pathlib import Path

import torch
import torch.nn.functional as F
from tensordict import TensorDictBase
from torch import nn

from lecrop_torchrl.io import (
    ChecksumError,
    sha256_file,
    torch_save_atomic,
    verify_manifest_sha256,
    write_json_atomic,
)
from lecrop_torchrl.perception.analytic import HEATMAP_SHAPE
from lecrop_torchrl.perception.heatmap_transform import HeatmapTransform

IMAGENET_MEAN = (0.485, 0.456, 0.406)  # the usual RGB statistics; the net is trained with them
IMAGENET_STD = (0.229, 0.224, 0.225)


def preprocess_images(images: torch.Tensor, input_size: tuple[int, int], mean: torch.Tensor | None = None,
                      std: torch.Tensor | None = None) -> torch.Tensor:
    """[B,H,W,3] or [B,3,H,W] uint8/float -> normalised float [B,3,h,w] at ``input_size`` (area resize).

    RowFollowNet's own pre-processing, as a function so that a runtime without the torch network (the ONNX
    backbone of :mod:`lecrop_torchrl.deploy`) feeds it the same input. ``mean`` / ``std`` default to the
    ImageNet statistics the net is trained with.
    """
    mean = torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1) if mean is None else mean
    std = torch.tensor(IMAGENET_STD).view(1, 3, 1, 1) if std is None else std
    x = images
    if x.shape[-1] == 3 and x.shape[-3] != 3:
        x = x.movedim(-1, -3)
    x = x.float()
    if images.dtype == torch.uint8:
        x = x / 255.0
    if tuple(x.shape[-2:]) != tuple(input_size):
        x = F.interpolate(x, size=tuple(input_size), mode="area")
    return (x - mean) / std


class BasicBlock(nn.Module):
    """Two 3x3 convs with batch norm and an identity (or 1x1 projected) shortcut."""

    def __init__(self, cin: int, cout: int, stride: int = 1):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(cout)
        self.down = None
        if stride != 1 or cin != cout:
            self.down = nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False), nn.BatchNorm2d(cout))

    def forward(self, x):
        y = F.relu(self.bn1(self.conv1(x)), inplace=True)
        y = self.bn2(self.conv2(y))
        return F.relu(y + (x if self.down is None else self.down(x)), inplace=True)


class ResNet18(nn.Module):
    """ResNet-18 feature extractor returning the stem and the four stage outputs."""

    def __init__(self, width: int = 64):
        super().__init__()
        w = width
        self.stem = nn.Sequential(nn.Conv2d(3, w, 7, 2, 3, bias=False), nn.BatchNorm2d(w), nn.ReLU(inplace=True))
        self.pool = nn.MaxPool2d(3, 2, 1)
        chans = [w, w, 2 * w, 4 * w, 8 * w]
        self.layers = nn.ModuleList(
            nn.Sequential(BasicBlock(chans[i], chans[i + 1], 1 if i == 0 else 2), BasicBlock(chans[i + 1], chans[i + 1]))
            for i in range(4))
        self.channels = chans

    def forward(self, x) -> list[torch.Tensor]:
        feats = [self.stem(x)]
        y = self.pool(feats[0])
        for layer in self.layers:
            y = layer(y)
            feats.append(y)
        return feats


class RowFollowNet(nn.Module):
    """Image [B,3,H,W] (uint8 or float in [0,1]) -> log-heatmap logits [B,3,56,80]."""

    def __init__(self, width: int = 64, head: int = 64, input_size: tuple[int, int] = (112, 160)):
        super().__init__()
        self.config = {"width": width, "head": head, "input_size": list(input_size)}
        self.input_size = tuple(input_size)
        self.encoder = ResNet18(width)
        self.lateral = nn.ModuleList(nn.Conv2d(c, head, 1) for c in self.encoder.channels)
        self.smooth = nn.ModuleList(
            nn.Sequential(nn.Conv2d(head, head, 3, 1, 1, bias=False), nn.BatchNorm2d(head), nn.ReLU(inplace=True))
            for _ in self.encoder.channels[:-1])
        self.out = nn.Conv2d(head, HEATMAP_SHAPE[0], 1)
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)

    def preprocess(self, images: torch.Tensor) -> torch.Tensor:
        """[B,H,W,3] or [B,3,H,W] uint8/float -> normalised float [B,3,h,w] at the net's input size."""
        return preprocess_images(images, self.input_size, self.mean, self.std)

    def logits(self, x: torch.Tensor) -> torch.Tensor:
        """Normalised input [B,3,h,w] -> logits [B,3,56,80]."""
        feats = self.encoder(x)
        y = self.lateral[-1](feats[-1])
        for i in range(len(feats) - 2, -1, -1):
            skip = self.lateral[i](feats[i])
            y = self.smooth[i](skip + F.interpolate(y, size=skip.shape[-2:], mode="nearest"))
        y = self.out(y)
        if tuple(y.shape[-2:]) != HEATMAP_SHAPE[1:]:
            y = F.interpolate(y, size=HEATMAP_SHAPE[1:], mode="bilinear", align_corners=False)
        return y

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """Images -> heatmap [B,3,56,80], a spatial softmax per channel."""
        logits = self.logits(self.preprocess(images))
        return logits.flatten(-2).softmax(-1).view_as(logits)


class CheckpointError(RuntimeError):
    """A backbone checkpoint is missing, unreadable or does not match the model."""


def save_backbone(model: RowFollowNet, path: str | Path, manifest: dict) -> Path:
    """Write weights (``model.pt``) and ``manifest.json`` into ``path`` atomically (temp file + rename)."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    torch_save_atomic({"config": model.config, "state_dict": model.state_dict()}, path / "model.pt")
    digest = sha256_file(path / "model.pt")
    manifest = {**manifest, "sha256": digest, "config": {**manifest.get("config", {}), "model": model.config}}
    write_json_atomic(manifest, path / "manifest.json")
    return path / "model.pt"


def load_backbone(path: str | Path, device="cpu") -> RowFollowNet:
    """Load a :class:`RowFollowNet` from ``model.pt`` (or a folder holding it); clear errors name the path."""
    path = Path(path)
    weights = path / "model.pt" if path.is_dir() else path
    if not weights.is_file():
        raise CheckpointError(f"backbone weights not found: {weights} (train them with recipes/train_backbone.py)")
    try:
        verify_manifest_sha256(weights)
    except ChecksumError as err:
        raise CheckpointError(str(err)) from None
    try:
        blob = torch.load(weights, map_location=device, weights_only=True)
        model = RowFollowNet(**{k: tuple(v) if k == "input_size" else v for k, v in blob["config"].items()})
        model.load_state_dict(blob["state_dict"])
    except Exception as err:  # noqa: BLE001 - any failure here means the file is not a usable checkpoint
        raise CheckpointError(f"backbone weights at {weights} are corrupt or do not match RowFollowNet: {err}") from None
    return model.to(device).eval()


class BackboneHeatmap(HeatmapTransform):
    """``pixels`` [..., 224, 320, 3] uint8 -> ``heatmap`` [..., 3, 56, 80] with a frozen RowFollowNet.

    Runs without gradients, batched over any leading dims; ``bf16=True`` uses CPU autocast (AMX-BF16
    where available; see ``recipes/bench.py section=backbone`` for the speed and the accuracy check).
    """

    def __init__(self, model: RowFollowNet, bf16: bool = False):
        super().__init__(in_keys=["pixels"], out_keys=["heatmap"])
        self.model = model.eval()
        for p in self.model.parameters():
            p.requires_grad_(False)
        self.bf16 = bf16

    @classmethod
    def from_checkpoint(cls, path, device="cpu", bf16: bool = False) -> BackboneHeatmap:
        return cls(load_backbone(path, device), bf16=bf16)

    @torch.no_grad()
    def heatmap(self, pixels: torch.Tensor) -> torch.Tensor:
        batch = pixels.shape[:-3]
        x = pixels.reshape(-1, *pixels.shape[-3:])
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=self.bf16 and x.device.type == "cpu"):
            h = self.model(x)
        return h.float().reshape(*batch, *HEATMAP_SHAPE)

    def _call(self, tensordict: TensorDictBase) -> TensorDictBase:
        tensordict.set("heatmap", self.heatmap(tensordict.get("pixels")))
        return tensordict
