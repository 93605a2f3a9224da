"""The front camera's auto-exposure: each frame's gain moves towards the one that brings its mean brightness to a
target, as a camera's exposure control does (it adapts over a few frames, and bright sun flecks or a dark canopy
push the frame's other pixels dark or bright).

The gain is in log space: ``log g <- log g + rate * (log(target / mean) - log g)`` after each frame, clipped to
``[1/4, 4]``; the frame is scaled by the gain *before* the update and saturates at 255. An episode's first frame
comes from a camera that was already on: the gain settles on it first. With ``target`` 0 the
exposure is fixed (gain 1, the frame untouched).
"""

from __future__ import annotations

import math

import numpy as np

GAIN_RANGE = (0.25, 4.0)
SETTLE_FRAMES = 12  # adaptation steps on the first frame of an episode (a camera already running)


class AutoExposure:
    """Stateful per-frame gain; :meth:`reset` at each episode start (a camera that starts at gain 1)."""

    def __init__(self, target: float, rate: float = 0.5) -> None:
        if not 0.0 <= target < 1.0:
            raise ValueError(f"exposure target {target} must be in [0, 1) (0: fixed exposure)")
        self.target, self.rate = float(target), float(rate)
        self.log_gain = 0.0

    def reset(self) -> None:
        """A new episode: the camera has been running before it, so the first frame's gain is already settled."""
        self.log_gain, self._settle = 0.0, True

    def __call__(self, frame: np.ndarray) -> np.ndarray:
        if self.target == 0.0:
            return frame
        if getattr(self, "_settle", True):
            self._settle = False
            for _ in range(SETTLE_FRAMES):
                self._adapt(frame)
        gain = math.exp(self.log_gain)
        out = frame if gain == 1.0 else np.clip(frame.astype(np.float32) * gain, 0, 255).astype(np.uint8)
        self._adapt(frame)
        return out

    def _adapt(self, frame: np.ndarray) -> None:
        mean = max(float(frame.mean()) / 255.0, 1e-3)  # the sensor's raw exposure of this frame
        wanted = math.log(self.target / mean)
        lo, hi = (math.log(g) for g in GAIN_RANGE)
        self.log_gain = min(max(self.log_gain + self.rate * (wanted - self.log_gain), lo), hi)
