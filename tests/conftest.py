import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

from pathlib import Path  # noqa: E402

import pytest  # noqa: E402
import torch  # noqa: E402

torch.set_num_threads(int(os.environ.get("LECROP_TEST_THREADS", max(1, min(2, os.cpu_count() or 1)))))
ROOT = Path(__file__).resolve().parents[1]
TASKS = ROOT / "tasks"
SCENARIOS = ["train_cylinders", "field_flowering", "field_harvested", "gap_row"]


@pytest.fixture
def tasks_dir() -> Path:
    return TASKS
