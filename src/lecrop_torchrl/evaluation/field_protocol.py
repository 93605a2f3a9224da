"""The paper's field protocol: drive a row to its end; on a collision, count it, reset the robot to the
lane centre at that point and continue. Returns per-run records and the aggregate summary."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import torch
from torchrl.envs.utils import step_mdp

from lecrop_torchrl.envs.crop_row import COLLISION_KINDS
from lecrop_torchrl.evaluation.failures import FailureRules, Telemetry, classify
from lecrop_torchrl.robot import CONTROL_TIMESTEP


@dataclasses.dataclass
class RunResult:
    """One traversal of a row under the field protocol."""

    collisions: int
    max_dist_without_collision: float
    distance: float
    failures: list[dict[str, Any]]
    steps: int
    completed: bool
    direction: int = 1
    lane: int = 0
    path: np.ndarray | None = None  # [T, 2] world (x, y) of the robot, for plots (not in the JSON)

    def to_json(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        out.pop("path")
        return out

    @classmethod
    def from_record(cls, record: dict[str, Any]) -> RunResult:
        """The result inside a run record (:meth:`to_json` plus other keys; ``path`` as a list of points)."""
        fields = {f.name for f in dataclasses.fields(cls)} - {"path"}
        path = record.get("path")
        return cls(**{k: record[k] for k in fields}, path=None if path is None else np.asarray(path, float))


def run_field_protocol(env, policy, *, max_steps: int = 20000, on_step=None,
                       rules: FailureRules | None = None) -> RunResult:
    """Drive ``env`` with ``policy`` (a TensorDict -> TensorDict callable writing ``action``) to the row end.

    ``env`` must be a crop-row env built with ``max_steps=None``; ``on_step(td)`` is called with every
    transition (e.g. for rerun logging). A collision (``terminated``) is recorded at the along-row position
    where it happened, with its cause (:func:`~lecrop_torchrl.evaluation.failures.classify` on the
    telemetry of the preceding ``rules.window_s``), and the env is reset there with ``spawn_x``;
    ``truncated`` (row end) ends the run.
    """
    rules = rules or FailureRules()
    td = env.reset()
    start = clear_start = float(td["info", "x_along_row"])
    failures, path, max_clear, steps, completed = [], [], 0.0, 0, False
    base = getattr(env, "base_env", env)
    telemetry = Telemetry(round(rules.window_s / CONTROL_TIMESTEP), base.scenario.row_spacing)
    with torch.no_grad():
        while steps < max_steps:
            td = env.step(policy(td))
            steps += 1
            nxt = td["next"]
            telemetry.record(td)
            if on_step is not None:
                on_step(td)
            along = float(nxt["info", "x_along_row"])
            path.append(nxt["info", "pose"][:2].cpu().numpy())
            if bool(nxt["terminated"]):
                kind = COLLISION_KINDS[int(nxt["info", "collision_kind"])]
                cause = classify(telemetry.arrays(), along - clear_start, dt=CONTROL_TIMESTEP, rules=rules)
                failures.append({"x": round(along, 3), "kind": kind, "step": steps, "in_gap": _in_gap(nxt),
                                 "cause": cause["mode"], "group": cause["group"], "evidence": cause["evidence"]})
                max_clear = max(max_clear, along - clear_start)
                clear_start = along
                telemetry.clear()
                td = env.reset(spawn_x=along)
            elif bool(nxt["done"]):
                completed = True
                break
            else:
                td = step_mdp(td)
    end = along if steps else start
    max_clear = max(max_clear, end - clear_start)
    return RunResult(collisions=len(failures), max_dist_without_collision=round(max_clear, 3),
                     distance=round(end - start, 3), failures=failures, steps=steps, completed=completed,
                     direction=base.task.direction, lane=base.task.lane, path=np.array(path))


def _in_gap(nxt) -> bool:
    return bool(nxt["info", "in_gap"].any())


def summarize(runs: list[RunResult], **meta: Any) -> dict[str, Any]:
    """Aggregate figures of a set of runs, plus the per-run records."""
    col = np.array([r.collisions for r in runs], float)
    clear = np.array([r.max_dist_without_collision for r in runs], float)
    return {
        **meta,
        "runs": [r.to_json() for r in runs],
        "num_runs": len(runs),
        "mean_collisions": float(col.mean()) if len(runs) else float("nan"),
        "std_collisions": float(col.std(ddof=1)) if len(runs) > 1 else 0.0,
        "success_rate": float((col == 0).mean()) if len(runs) else float("nan"),
        "mean_max_dist_without_collision": float(clear.mean()) if len(runs) else float("nan"),
        "max_dist_without_collision": float(clear.max()) if len(runs) else float("nan"),
        "completed_runs": int(sum(r.completed for r in runs)),
    }
