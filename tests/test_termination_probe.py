"""The termination probe's parts: episodes read back from a saved replay buffer, and a fresh head that learns."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from lecrop_torchrl.training.metrics import termination_scores
from lecrop_torchrl.training.replay import EpisodeWriter, buffer_state, make_buffer
from lecrop_torchrl.training.termination_probe import buffer_transitions, fit_head


def _episode(length: int, collided: bool, obs_value: float) -> TensorDict:
    done = torch.zeros(length, 1, dtype=torch.bool)
    done[-1] = True
    return TensorDict({"observation": torch.full((length, 4), obs_value), "action": torch.zeros(length, 2),
                       "next": {"observation": torch.full((length, 4), obs_value), "reward": torch.ones(length, 1),
                                "terminated": done & collided, "done": done}}, batch_size=[length])


def test_buffer_transitions_numbers_episodes_by_their_done_flags_and_keeps_the_collisions():
    buffer = make_buffer(100, horizon=3, batch_size=4, dtype="float16")
    writer = EpisodeWriter(buffer)
    lengths, collided = [5, 7, 4], [True, False, True]
    for i, (n, c) in enumerate(zip(lengths, collided, strict=True)):
        for step in _episode(n, c, obs_value=float(i)).unbind(0):  # one env's steps, one at a time
            writer.add(step)
    data = buffer_transitions({"extra": {"buffer": buffer_state(buffer)}})
    assert list(np.bincount(data["episode"])) == lengths
    assert data["observation"].dtype == torch.float32
    for i in range(3):  # each episode's rows are its own observations
        assert torch.all(data["observation"][data["episode"] == i] == float(i))
    ends = np.cumsum(lengths) - 1
    assert torch.equal(torch.nonzero(data["ended"][:, 0]).reshape(-1), torch.tensor(ends[[0, 2]]))


def test_buffer_transitions_names_a_checkpoint_without_a_buffer():
    with pytest.raises(ValueError, match="run.pt holds no replay buffer.*save_buffer=false"):
        buffer_transitions({"extra": {}}, where="run.pt")


def test_a_balanced_head_finds_rare_collisions_that_a_feature_predicts():
    # 2 % collisions, flagged by feature 0 with noise: a fresh head must rank them near the top (known answer ~1)
    gen = torch.Generator().manual_seed(0)
    y = (torch.rand(3000, 1, generator=gen) < 0.02).float()
    x = torch.randn(3000, 8, generator=gen)
    x[:, 0] += 3.0 * y[:, 0]
    head = fit_head(x[:2000], y[:2000], hidden=[32], lr=3e-3, updates=300, batch_size=128, pos_weight=1.0,
                    sampling="balanced")
    with torch.no_grad():
        s = termination_scores(torch.sigmoid(head(x[2000:])), y[2000:])
    assert s["auc"] > 0.95 and s["recall_at_fp_budget"] > 0.8
    with pytest.raises(ValueError, match="sampling='often'"):
        fit_head(x, y, hidden=[8], lr=1e-3, updates=1, batch_size=8, pos_weight=1.0, sampling="often")
