"""Where the project's files live: scenario files and shipped checkpoints (one place, not a ``parents[3]`` each)."""

from __future__ import annotations

from pathlib import Path

#: The checkout (``src/lecrop_torchrl/`` is two levels below it; an editable install keeps it so).
ROOT = Path(__file__).resolve().parents[2]
#: Scenario files (``tasks/*.yaml``); ``crop_row``'s suite registers one task per file.
TASKS_DIR = ROOT / "tasks"
CHECKPOINTS_DIR = ROOT / "checkpoints"
#: The shipped RowFollowNet backbone (``model.pt`` + ``manifest.json``).
BACKBONE_DIR = CHECKPOINTS_DIR / "rowfollownet"
#: The shipped LeCropFollow agent.
AGENT_CHECKPOINT = CHECKPOINTS_DIR / "lecropfollow" / "agent.pt"
#: The agent configurations the recipes compose (``recipes/config/agent/<name>.yaml``); the benchmarks time them.
AGENT_CONFIGS = ROOT / "recipes" / "config" / "agent"
