import collections
import os
from pathlib import Path

import pytest
import torch

torch.set_num_threads(int(os.environ.get("LECROP_TEST_THREADS", max(1, min(2, os.cpu_count() or 1)))))
ROOT = Path(__file__).resolve().parents[1]
TASKS = ROOT / "tasks"
SCENARIOS = ["train_cylinders", "field_flowering", "field_harvested", "gap_row", "gap_row_harvested",
             "field_flowering_clean", "field_harvested_clean", "gap_row_clean", "gap_row_harvested_clean"]


@pytest.fixture
def tasks_dir() -> Path:
    return TASKS


def rrd_entities(path) -> tuple[dict[str, int], dict[str, int]]:
    """Rows per entity of a rerun recording, and the last ``step`` of each entity that is not static."""
    import rerun.chunk

    rows: collections.Counter = collections.Counter()
    last: dict[str, int] = {}
    for chunk in rerun.chunk.RrdReader(str(path)).stream():
        entity = str(chunk.entity_path)
        rows[entity] += chunk.num_rows
        if not chunk.is_static:
            last[entity] = max(last.get(entity, -1), max(chunk.to_record_batch().column("step").to_pylist()))
    return dict(rows), last
