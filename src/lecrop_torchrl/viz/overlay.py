"""The paper's Fig. 3 view: the three heatmap channels (VP red, left green, right blue) over the RGB frame."""

from __future__ import annotations

import cv2
import numpy as np


def heatmap_rgb(heatmap: np.ndarray) -> np.ndarray:
    """[3,H,W] distributions -> uint8 RGB image, each channel scaled to its own peak."""
    h = np.asarray(heatmap, np.float32)
    h = h / np.maximum(h.reshape(3, -1).max(1), 1e-12)[:, None, None]
    return (np.clip(h.transpose(1, 2, 0), 0, 1) * 255).astype(np.uint8)


def overlay(rgb: np.ndarray, heatmap: np.ndarray, alpha: float = 0.6) -> np.ndarray:
    """Blend the heatmap (upsampled to the frame size) over ``rgb`` [H,W,3] uint8."""
    hm = cv2.resize(heatmap_rgb(heatmap), (rgb.shape[1], rgb.shape[0]), interpolation=cv2.INTER_LINEAR)
    weight = (hm.max(-1, keepdims=True).astype(np.float32) / 255.0) * alpha
    return (rgb.astype(np.float32) * (1 - weight) + hm.astype(np.float32) * weight).astype(np.uint8)
