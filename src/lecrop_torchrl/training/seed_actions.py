"""The random actions of the seed steps (before the planner acts): TorchRL's uniform ones, or biased ones that
reach the rows."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase, TransformedEnv


class BiasedRandomActionEnv(TransformedEnv):
    """``TransformedEnv`` whose ``rand_action`` (what TorchRL collectors call for their ``init_random_frames``)
    drifts: each episode draws a bias ``b ~ U(-drift, drift)`` per action dimension and every step acts
    ``clip(b + N(0, noise))``.

    Why: the crop-row env low-pass filters commands (``a~ = 0.3 a + 0.7 a~``), which averages uniform random
    steering out, so uniform seed steps almost never reach a row: 2000 of them ended 10 episodes, and the
    termination head and Q never saw a collision. A steady steering bias drives into the rows within tens of
    steps (or, with a small ``b``, along them). ``rand_action`` is the TorchRL hook for an env's own random
    policy; the bias is redrawn wherever ``is_init`` (``InitTracker``) is set: the env was reset.
    """

    def __init__(self, env: EnvBase, *transforms, drift: float, noise: float = 0.3) -> None:
        super().__init__(env, *transforms)
        if drift <= 0:
            raise ValueError(f"seed_drift must be > 0 (got {drift}); 0 means TorchRL's uniform seed actions")
        self.drift, self.noise = float(drift), float(noise)
        self._bias: torch.Tensor | None = None

    def rand_action(self, tensordict: TensorDictBase | None = None) -> TensorDictBase:
        # the global torch RNG, so that a checkpoint's saved RNG state covers these draws too
        spec = self.full_action_spec[self.action_key]
        if tensordict is None:
            tensordict = self.reset()
        mid, half = (spec.space.high + spec.space.low) / 2, (spec.space.high - spec.space.low) / 2
        bias = mid + (torch.rand(spec.shape) * 2 - 1) * self.drift * half
        is_init = tensordict.get("is_init", None)
        if self._bias is None:
            self._bias = bias
        elif is_init is not None:  # redraw where an episode starts (one row per env of a batched env)
            self._bias = torch.where(is_init.reshape(spec.shape[:-1] + (1,)), bias, self._bias)
        action = self._bias + torch.randn(spec.shape) * self.noise * half
        tensordict.set(self.action_key, torch.clamp(action, spec.space.low, spec.space.high).to(spec.dtype))
        return tensordict
