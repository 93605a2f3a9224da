"""The replay buffer of whole episodes and the writer that fills it only with finished ones."""

from __future__ import annotations

from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import LazyMemmapStorage, LazyTensorStorage, SliceSampler, TensorDictReplayBuffer
from torchrl.envs import DTypeCastTransform

#: ``buffer_dtype`` names -> the dtype observations are stored in
STORAGE_DTYPES = {"float32": torch.float32, "float16": torch.float16, "bfloat16": torch.bfloat16}
#: observation keys of a stored transition (what ``buffer_dtype`` compresses)
OBS_KEYS = ["observation", ("next", "observation")]

#: Keys stored in the replay buffer (what ``TdMpc2Loss`` and the slice sampler need).
BUFFER_KEYS = [
    "observation",
    "action",
    ("next", "observation"),
    ("next", "reward"),
    ("next", "terminated"),
    ("next", "done"),
]


def make_buffer(
    capacity: int, horizon: int, batch_size: int, *, storage: str = "memory", scratch_dir: str | None = None,
    dtype: str = "float32", seed: int | None = None,
) -> TensorDictReplayBuffer:
    """Replay of whole episodes; samples ``[batch_size, horizon]`` sub-trajectories.

    ``dtype``: what the observations are stored in (``float16`` halves the memory and the checkpoint, and
    keeps 11 significant bits of a heatmap pixel); TorchRL's ``DTypeCastTransform`` casts them on the way
    in (its inverse, at ``extend``) and back to float32 on the way out (at ``sample``). ``seed``: the
    sampler draws from a generator of its own, seeded so, which the buffer's ``state_dict`` carries (a
    resumed run samples what the uninterrupted one did); ``None``: the global torch RNG.

    ``horizon`` transitions carry ``horizon + 1`` observations (``observation`` and
    ``("next", "observation")``), i.e. the H+1-long slices TD-MPC2 trains on. The storage is
    allocated for ``capacity`` transitions at the first write: with the 13442-float crop-row
    observation that is ~107 kB per transition (10.7 GB per 1e5), so ``storage="memmap"``
    (files under ``scratch_dir``) or a smaller ``agent.buffer_size`` is needed there.
    """
    if storage == "memory":
        store = LazyTensorStorage(capacity)
    elif storage == "memmap":
        store = LazyMemmapStorage(capacity, scratch_dir=scratch_dir)
    else:
        raise ValueError(f"buffer_storage={storage!r}: expected 'memory' or 'memmap'")
    if dtype not in STORAGE_DTYPES:
        raise ValueError(f"buffer_dtype={dtype!r}: expected one of {sorted(STORAGE_DTYPES)}")
    transform = None
    if STORAGE_DTYPES[dtype] is not torch.float32:
        transform = DTypeCastTransform(STORAGE_DTYPES[dtype], torch.float32, in_keys=OBS_KEYS, in_keys_inv=OBS_KEYS)
    return TensorDictReplayBuffer(
        storage=store,
        sampler=SliceSampler(
            slice_len=horizon,
            end_key=("next", "done"),
            strict_length=True,
            output_layout="batch_time",
            truncated_key=None,
        ),
        batch_size=batch_size * horizon,
        transform=transform,
        generator=None if seed is None else torch.Generator().manual_seed(int(seed)),
    )


class EpisodeWriter:
    """Holds each env's episode in progress and writes it to the buffer only once it ends.

    TorchRL collectors would otherwise write every frame at once, so the episode in
    progress would get a full share of each uniform slice batch; TD-MPC2's reference code
    adds only finished episodes, which is what this does. A batch of ``n`` transitions is one
    step of ``n`` envs (a ``RayCollector``'s workers): each env's episode is held apart.
    """

    def __init__(self, buffer: TensorDictReplayBuffer) -> None:
        self.buffer = buffer
        self.pending: dict[int, list[TensorDictBase]] = {}
        self.episodes = 0

    @property
    def in_progress(self) -> bool:
        """Whether some env's episode has begun and not ended."""
        return any(self.pending.values())

    def add(self, step: TensorDictBase) -> list[dict[str, float]]:
        """Add one step (batch ``[]``, ``[1]`` or ``[n]``: one transition per env); returns ``{"return",
        "length", "terminated"}`` of each episode it ended."""
        steps = step.reshape(-1).select(*BUFFER_KEYS)
        ended = []
        for i in range(steps.shape[0]):
            transition = steps[i].clone()
            pending = self.pending.setdefault(i, [])
            pending.append(transition)
            if not bool(transition["next", "done"].any()):
                continue
            episode = torch.stack(pending, 0).contiguous()
            self.pending[i] = []
            self.buffer.extend(episode)
            self.episodes += 1
            ended.append({"return": float(episode["next", "reward"].sum()), "length": float(len(episode)),
                          "terminated": float(episode["next", "terminated"].any())})
        return ended


def buffer_state(buffer: TensorDictReplayBuffer) -> dict[str, Any]:
    """The buffer's ``state_dict`` with its storage cut to the transitions written.

    TorchRL's in-memory storage is allocated for its whole capacity at the first write, and its ``state_dict``
    holds all of it, zeros included (2.2 GB at float16 for the 40 000 crop-row transitions, however few are
    written). Until the round-robin writer wraps, the written transitions are the first ``len(buffer)``, so
    those alone are kept (copied: a saved view would carry its whole storage); :func:`load_buffer_state` pads
    them back. A full buffer, or one on another storage, is returned as TorchRL gives it.
    """
    state = buffer.state_dict()
    st = state.get("_storage")
    if not isinstance(st, dict) or not isinstance(st.get("_storage"), dict):
        return state
    stored = TensorDict().load_state_dict(st["_storage"], strict=False)  # the storage's tensors, by reference
    n, capacity = int(st.get("_len", 0)), stored.shape[0] if stored.batch_dims else 0
    if 0 < n < capacity:
        st["_storage"] = stored[:n].clone().state_dict()
        st["compact_capacity"] = int(capacity)
    return state


def load_buffer_state(buffer: TensorDictReplayBuffer, state: dict[str, Any]) -> None:
    """Load a state from :func:`buffer_state` (or TorchRL's own ``state_dict``) into ``buffer``."""
    st = state.get("_storage")
    if isinstance(st, dict) and "compact_capacity" in st:
        st = dict(st)
        capacity = int(st.pop("compact_capacity"))
        stored = TensorDict().load_state_dict(st["_storage"], strict=False)
        rest = capacity - stored.shape[0]
        pad = stored[:1].apply(lambda t: torch.zeros((rest, *t.shape[1:]), dtype=t.dtype), batch_size=[rest])
        st["_storage"] = torch.cat([stored, pad], 0).state_dict()
        state = {**state, "_storage": st}
    buffer.load_state_dict(state)
