"""LeCropFollow on TorchRL: latent-space planning over row-keypoint heatmaps for crop-row navigation."""

__version__ = "0.1.0"
