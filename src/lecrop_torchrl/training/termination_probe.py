"""Can a collision be read from what the agent sees? Fresh heads fitted beside the agent's own termination head.

The agent's head ``c(d(h(o), a))`` is trained inside the world-model loss on slices of the replay buffer. Whether
its failure to fire is a failure of that training or of the information is told apart here, on held-out
episodes, by heads fitted afresh on three inputs of decreasing processing:

- ``latent_next``: the agent's predicted next latent ``d(h(o), a)``, the head's own input (encoder and dynamics
  frozen);
- ``latent_action``: ``[h(o), a]``, the encoder's latent and the action (is the collision in ``h(o)`` at all?);
- ``observation``: ``[o, a]``, the raw heatmaps and proprioception (is it in the observation at all?).

Each is fitted with the weighted BCE the agent uses (``sampling="uniform"``) or on batches that hold as many
collisions as other transitions (``sampling="balanced"``). The transitions come from the cylinder world driven with
a perturbed random policy (:func:`collect`, failure-rich) or from a checkpoint's own replay buffer
(:func:`buffer_transitions`: the agent's own state distribution; its head trained on those very episodes, so its
scores there are in-sample and only the fresh heads are held out).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from tensordict import TensorDict
from torch import nn
from torchrl.envs.utils import step_mdp

from lecrop_torchrl.training.metrics import termination_scores
from lecrop_torchrl.world_model.layers import make_mlp

__all__ = ["Transitions", "buffer_transitions", "collect", "fit_head", "held_out", "probe_heads"]

#: the inputs a fresh head can be fitted on (see the module's docstring)
INPUTS = ("latent_next", "latent_action", "observation")
SAMPLINGS = ("uniform", "balanced")


class Transitions(dict):
    """``observation`` [N, D], ``action`` [N, A], ``ended`` [N, 1] (float), ``episode`` [N] (NumPy ints)."""


def collect(env, n: int, max_heading_deg: float, rng: np.random.Generator) -> Transitions:
    """``n`` transitions of perturbed random driving (random start heading and offset, a steering bias per
    episode with noise): most episodes end in a collision within ~70 steps."""
    obs, act, term, episode = [], [], [], []
    ep = 0
    while len(obs) < n:
        td = env.reset(spawn_x=float(rng.uniform(2, 20)), spawn_offset=float(rng.uniform(-0.15, 0.15)),
                       spawn_heading=float(np.radians(rng.uniform(-max_heading_deg, max_heading_deg))))
        bias = rng.uniform(-0.6, 0.6)
        for _ in range(200):
            td["action"] = torch.tensor([rng.uniform(0.3, 1.0), np.clip(bias + rng.normal(0, 0.3), -1, 1)],
                                        dtype=torch.float32)
            obs.append(td["observation"].clone())
            act.append(td["action"])
            episode.append(ep)
            td = env.step(td)
            term.append(bool(td["next", "terminated"]))
            if bool(td["next", "done"]):
                break
            td = step_mdp(td)
        ep += 1
    return Transitions(observation=torch.stack(obs), action=torch.stack(act),
                       ended=torch.tensor(term, dtype=torch.float32)[:, None], episode=np.array(episode))


def buffer_transitions(payload: dict[str, Any], *, where: str = "checkpoint") -> Transitions:
    """The transitions of a training checkpoint's replay buffer (``payload["extra"]["buffer"]``, as
    ``training.replay.buffer_state`` saves it), numbered by episode in the order they were written."""
    state = payload.get("extra", {}).get("buffer")
    if state is None:
        raise ValueError(f"{where} holds no replay buffer (it was trained with save_buffer=false)")
    st = state["_storage"]
    n = int(st.get("_len", 0))
    if not isinstance(st.get("_storage"), dict) or n == 0:
        raise ValueError(f"{where}: its replay buffer is empty or not on in-memory storage")
    if n >= int(st.get("compact_capacity", n + 1)):
        raise ValueError(f"{where}: its replay buffer has wrapped; episodes can no longer be told apart in order")
    td = TensorDict().load_state_dict(st["_storage"], strict=False)[:n]
    done = td["next", "done"].reshape(-1)
    episode = np.concatenate([[0], np.cumsum(done.numpy()[:-1])]).astype(int)
    return Transitions(observation=td["observation"].float(), action=td["action"].float(),
                       ended=td["next", "terminated"].reshape(-1, 1).float(), episode=episode)


def held_out(episode: np.ndarray, every: int = 3) -> torch.Tensor:
    """The held-out transitions [N] (bool): those of every ``every``-th episode."""
    return torch.from_numpy(np.isin(episode, np.unique(episode)[::every]))


def fit_head(x: torch.Tensor, y: torch.Tensor, *, hidden: list[int], lr: float, updates: int, batch_size: int,
             pos_weight: float, sampling: str, weight_decay: float = 0.0, seed: int = 0) -> nn.Module:
    """A TD-MPC2 MLP ``x -> logit`` fitted with ``BCE(pos_weight)``; ``sampling="balanced"``: every batch is half
    ended transitions (drawn with replacement), half others, and the BCE is unweighted."""
    if sampling not in SAMPLINGS:
        raise ValueError(f"sampling={sampling!r}: expected one of {SAMPLINGS}")
    gen = torch.Generator().manual_seed(int(seed))
    torch.manual_seed(int(seed))
    head = make_mlp(x.shape[-1], 1, hidden)
    opt = torch.optim.AdamW(head.parameters(), lr=lr, weight_decay=weight_decay)
    pos, neg = torch.nonzero(y[:, 0] > 0.5).reshape(-1), torch.nonzero(y[:, 0] <= 0.5).reshape(-1)
    if sampling == "balanced" and not (len(pos) and len(neg)):
        raise ValueError("fit_head: balanced sampling needs both ended and other transitions")
    weight = torch.tensor(1.0 if sampling == "balanced" else float(pos_weight))
    for _ in range(int(updates)):
        if sampling == "balanced":
            half = batch_size // 2
            idx = torch.cat([pos[torch.randint(0, len(pos), (half,), generator=gen)],
                             neg[torch.randint(0, len(neg), (batch_size - half,), generator=gen)]])
        else:
            idx = torch.randint(0, len(x), (min(batch_size, len(x)),), generator=gen)
        loss = F.binary_cross_entropy_with_logits(head(x[idx]), y[idx], pos_weight=weight)
        opt.zero_grad()
        loss.backward()
        opt.step()
    return head.eval()


def probe_heads(agent, data: Transitions, *, inputs: list[str], samplings: list[str], updates: int,
                pos_weight: float, fp_budget: float, test_every: int = 3, weight_decay: float = 0.0,
                seed: int = 0) -> dict[str, dict[str, float]]:
    """Scores on the held-out episodes (every ``test_every``-th) of the agent's own head and of a fresh head per
    input x sampling, fitted on the other episodes. Keys: ``agent_head`` and ``<input>/<sampling>``."""
    for name in inputs:
        if name not in INPUTS:
            raise ValueError(f"input {name!r}: expected one of {INPUTS}")
    obs, act, ended, episode = data["observation"], data["action"], data["ended"], data["episode"]
    with torch.no_grad():
        z = torch.cat([agent.world_model.encoder.module(obs[i:i + 4096]) for i in range(0, len(obs), 4096)])
        z_next = agent.world_model.dynamics.module(torch.cat([z, act], -1))
        own = agent.termination.module(z_next)
    features = {"latent_next": z_next, "latent_action": torch.cat([z, act], -1),
                "observation": torch.cat([obs, act], -1)}
    test = held_out(episode, test_every)
    cfg = agent.cfg
    hidden = [cfg.mlp_dim] * (cfg.mlp_depth - 1)
    out = {"agent_head": termination_scores(torch.sigmoid(own[test]), ended[test], fp_budget)}
    for name in inputs:
        x = features[name]
        for sampling in samplings:
            head = fit_head(x[~test], ended[~test], hidden=hidden, lr=cfg.lr, updates=updates,
                            batch_size=cfg.batch_size, pos_weight=pos_weight, sampling=sampling,
                            weight_decay=weight_decay, seed=seed)
            with torch.no_grad():
                p = torch.sigmoid(head(x[test]))
            out[f"{name}/{sampling}"] = termination_scores(p, ended[test], fp_budget)
    return out
