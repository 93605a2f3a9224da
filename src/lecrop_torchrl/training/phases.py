"""Where a two-phase run (analytic pre-training, then backbone fine-tuning in the same folder) stands, and how
to go on from its checkpoint: which phase still runs, and resumed from what.

Both phases write ``checkpoint.pt`` in the run's folder; a checkpoint's training config says whose it is (its
``steps``: phase 1 runs to ``pretrain_steps``, phase 2 to ``finetune_steps``, both counted from the run's start).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch


def _checkpoint_steps(path: Path) -> tuple[int, int]:
    """(agent steps done, the steps its phase runs to) of a training checkpoint, read without loading its
    tensors into memory (``mmap``: the buffer may be gigabytes)."""
    try:
        payload = torch.load(path, weights_only=False, mmap=True, map_location="cpu")
        return int(payload["counters"]["agent_step"]), int(payload["extra"]["config"]["steps"])
    except (KeyError, TypeError) as err:
        raise ValueError(f"{path}: not a training checkpoint of train_agent ({err!r} missing)") from err


def resume_plan(checkpoint: str | Path, pretrain_steps: int, finetune_steps: int) -> dict[str, Any]:
    """What to run to finish a two-phase run whose latest checkpoint is ``checkpoint`` (absent: from nothing).

    Returns ``{"phase1": None | {"resume": path}, "phase2": {"resume": path, "resume_buffer": bool} | None,
    "at": agent steps done}``: phase 1 ``None`` = done (or never needed), resumed otherwise; phase 2 starts
    from phase 1's checkpoint without its buffer (a new phase on other heatmaps) or, when the checkpoint is
    phase 2's own, resumes it with its buffer; ``None`` = the run is finished. A finished phase 2 that ran to
    fewer steps than ``finetune_steps`` (the run given a longer budget afterwards) goes on the same way: phase 2
    resumed with its buffer, up to the new budget.
    """
    path = Path(checkpoint)
    if pretrain_steps >= finetune_steps:
        raise ValueError(f"pretrain steps ({pretrain_steps}) must be below the finetune steps ({finetune_steps}): "
                         "both count from the run's start")
    if not path.is_file():
        return {"phase1": {"resume": None}, "phase2": {"resume": str(path), "resume_buffer": False}, "at": 0}
    done, target = _checkpoint_steps(path)
    if target == pretrain_steps:
        phase1 = {"resume": str(path)} if done < pretrain_steps else None
        return {"phase1": phase1, "phase2": {"resume": str(path), "resume_buffer": False}, "at": done}
    if target == finetune_steps:
        phase2 = {"resume": str(path), "resume_buffer": True} if done < finetune_steps else None
        return {"phase1": None, "phase2": phase2, "at": done}
    if pretrain_steps < target < finetune_steps and done >= target:  # a finished phase 2, now trained longer
        return {"phase1": None, "phase2": {"resume": str(path), "resume_buffer": True}, "at": done}
    raise ValueError(f"{path}: its phase runs to {target} steps, neither the pretrain ({pretrain_steps}) nor the "
                     f"finetune ({finetune_steps}) steps of this configuration (a finished phase 2 may only be given more steps)")
