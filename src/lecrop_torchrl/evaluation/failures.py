"""Automatic failure-mode classification of collisions from telemetry (the paper's Sec. V-D rules).

The paper attributes every collision by hand from onboard telemetry; we apply its stated rules to the
telemetry of the steps before each collision (:class:`Telemetry`, recorded by the field protocol):

* **bad start** — the collision came less than ``bad_start_m`` (5 m) after the spawn or the last reset;
* **terrain** — an IMU roll/pitch spike above ``terrain_deg`` (25°) in the window;
* **occlusion** — high-uncertainty perception (mean row-channel spatial entropy above
  ``uncertainty_nats``) *and* a heading spike of the perceived heading above ``heading_spike_deg`` (45°);
* **actuation** — wheel saturation above ``saturation`` or angular-rate commands varying more than
  ``omega_std`` (0.6 rad/s, standard deviation over the window);
* **perception** — minimal corrective control: ``|ω|`` stayed below ``perception_omega`` (0.2 rad/s) over
  the last ``perception_window_s`` before the collision;
* anything else is ``other`` (we do not force a label the rules do not give).

The rules are checked in that order (the first that fires names the cause). Perception and occlusion
are **semantic** failures, actuation, bad start and terrain **physical** ones.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from typing import Any

import numpy as np

from lecrop_torchrl.geometry.keypoints import pose_from_keypoints
from lecrop_torchrl.perception.analytic import heatmap_argmax, spatial_entropy

__all__ = ["FAILURE_MODES", "PHYSICAL", "SEMANTIC", "FailureRules", "Telemetry", "classify", "group_of",
           "heading_readings", "path_heading_before"]

FAILURE_MODES = ("perception", "occlusion", "actuation", "bad_start", "terrain", "other")
SEMANTIC = ("perception", "occlusion")
PHYSICAL = ("actuation", "bad_start", "terrain")


@dataclasses.dataclass(frozen=True)
class FailureRules:
    """Thresholds of the classifier (paper values where the paper gives one)."""

    window_s: float = 2.0  # telemetry looked at before a collision
    perception_window_s: float = 1.0
    perception_omega: float = 0.2  # rad/s (paper)
    heading_spike_deg: float = 45.0  # perceived heading (paper)
    uncertainty_nats: float = 4.5  # mean row-channel spatial entropy (ours; sharp rows ~3.2 nats)
    saturation: float = 0.98  # wheel torque saturation fraction (ours)
    omega_std: float = 0.6  # rad/s (paper: "high-variance control outputs (>0.6 rad/s)")
    bad_start_m: float = 5.0  # (paper)
    terrain_deg: float = 25.0  # roll/pitch (paper)


def group_of(mode: str) -> str:
    """``"semantic"``, ``"physical"`` or ``"other"``."""
    return "semantic" if mode in SEMANTIC else "physical" if mode in PHYSICAL else "other"


class Telemetry:
    """Ring buffer of per-step telemetry for the last ``window_s`` seconds.

    Per step: commanded ω (rad/s), |roll|, |pitch| (deg), max wheel saturation, the perceived heading from
    the argmax keypoints (deg; NaN without a heatmap) and the mean row-channel entropy (nats; NaN without).
    """

    FIELDS = ("omega", "roll_pitch_deg", "saturation", "perceived_heading_deg", "entropy")

    def __init__(self, steps: int, row_spacing: float = 0.75) -> None:
        self.buf: deque[tuple[float, ...]] = deque(maxlen=int(steps))
        self.row_spacing = float(row_spacing)

    def clear(self) -> None:
        self.buf.clear()

    def record(self, td) -> None:
        """Append one transition's telemetry (``td`` from ``env.step``; the heatmap the action was chosen on)."""
        nxt = td.get("next")
        omega = float(nxt["info", "command"][1])
        rp = float(np.degrees(np.abs(nxt["info", "roll_pitch"].cpu().numpy())).max())
        sat = float(nxt["info", "wheel_saturation"].max())
        heading, ent = math.nan, math.nan
        heatmap = td.get("heatmap", None)
        if heatmap is not None:
            hm = heatmap.float().cpu().numpy()
            ent = float(spatial_entropy(hm)[1:].mean())
            heading = math.degrees(pose_from_keypoints(heatmap_argmax(hm), self.row_spacing)[0])
        self.buf.append((omega, rp, sat, heading, ent))

    def arrays(self) -> dict[str, np.ndarray]:
        data = np.array(self.buf, float).reshape(-1, len(self.FIELDS))
        return {k: data[:, i] for i, k in enumerate(self.FIELDS)}


def classify(tel: dict[str, np.ndarray], distance_since_spawn: float, *, dt: float = 0.05,
             rules: FailureRules | None = None) -> dict[str, Any]:
    """Cause of one collision from the telemetry window ``tel`` (arrays, oldest first); returns the mode,
    its group and the evidence figures."""
    rules = rules or FailureRules()
    omega = np.asarray(tel["omega"], float)
    n_recent = max(1, int(round(rules.perception_window_s / dt)))
    evidence = {
        "distance_since_spawn": float(distance_since_spawn),
        "max_roll_pitch_deg": float(np.nanmax(tel["roll_pitch_deg"])) if len(omega) else 0.0,
        "max_saturation": float(np.nanmax(tel["saturation"])) if len(omega) else 0.0,
        "omega_std": float(omega.std()) if len(omega) > 1 else 0.0,
        "recent_max_abs_omega": float(np.abs(omega[-n_recent:]).max()) if len(omega) else 0.0,
    }
    heading = np.asarray(tel["perceived_heading_deg"], float)
    ent = np.asarray(tel["entropy"], float)
    has_heatmap = len(ent) > 0 and np.isfinite(ent).any()
    evidence["mean_entropy"] = float(np.nanmean(ent)) if has_heatmap else None
    evidence["max_abs_perceived_heading_deg"] = float(np.nanmax(np.abs(heading))) if has_heatmap else None
    if distance_since_spawn < rules.bad_start_m:
        mode = "bad_start"
    elif evidence["max_roll_pitch_deg"] > rules.terrain_deg:
        mode = "terrain"
    elif (has_heatmap and evidence["mean_entropy"] > rules.uncertainty_nats
          and evidence["max_abs_perceived_heading_deg"] > rules.heading_spike_deg):
        mode = "occlusion"
    elif evidence["max_saturation"] > rules.saturation or evidence["omega_std"] > rules.omega_std:
        mode = "actuation"
    elif evidence["recent_max_abs_omega"] < rules.perception_omega:
        mode = "perception"
    else:
        mode = "other"
    return {"mode": mode, "group": group_of(mode), "evidence": evidence}


def path_heading_before(path: np.ndarray, stride: int, step: int, direction: int, window_steps: int,
                        max_step_m: float = 0.08) -> float:
    """Largest |heading| (deg) of the robot's own motion against the row direction over the ``window_steps``
    steps up to ``step`` (1-based), from a run record's thinned ``path`` (every ``stride``-th pose; NaN when
    the window holds no motion). Moves longer than ``max_step_m`` per step are respawns, not motion.

    The paper's occlusion rule asks for "heading spikes (>45°)" without saying whose heading; the classifier
    reads the perceived one (from the keypoints). This is the other reading, the robot's, for comparison.
    """
    path = np.asarray(path, float)
    i1 = (step - 1) // stride
    i0 = max(0, (step - 1 - window_steps) // stride)
    seg = path[i0:i1 + 1]
    if len(seg) < 2:
        return math.nan
    d = np.diff(seg, axis=0)
    length = np.hypot(d[:, 0], d[:, 1])
    moving = (length > 0.005 * stride) & (length < max_step_m * stride)  # still, or jumped at a respawn
    if not moving.any():
        return math.nan
    return float(np.degrees(np.abs(np.arctan2(d[moving, 1], d[moving, 0] * direction))).max())


def heading_readings(records: list[dict], *, dt: float = 0.05, rules: FailureRules | None = None) -> dict:
    """Per method, how many collisions the occlusion rule would take under each reading of its heading spike:
    the perceived heading (what :func:`classify` uses) and the robot's own (:func:`path_heading_before`), each
    with the rule's uncertainty condition. ``records`` are run records (``record`` of an evaluation run JSON)."""
    rules = rules or FailureRules()
    window = round(rules.window_s / dt)
    out: dict[str, dict] = {}
    for r in records:
        stride = max(1, int(r["steps"]) // 400)  # as experiments.run_job thins the path it records
        m = out.setdefault(r["method"], {"collisions": 0, "with_heatmap": 0, "uncertain": 0,
                                         "perceived_spike": 0, "robot_spike": 0, "occlusion_perceived": 0,
                                         "occlusion_robot": 0, "robot_heading_deg": []})
        for f in r["failures"]:
            ev = f["evidence"]
            m["collisions"] += 1
            robot = path_heading_before(r["path"], stride, int(f["step"]), int(r["direction"]), window) \
                if r.get("path") else math.nan
            m["robot_heading_deg"].append(robot)
            spike = bool(robot > rules.heading_spike_deg)
            m["robot_spike"] += spike
            if ev.get("mean_entropy") is None:
                continue  # no heatmap (LiDAR): no uncertainty to read
            m["with_heatmap"] += 1
            uncertain = ev["mean_entropy"] > rules.uncertainty_nats
            perceived = ev["max_abs_perceived_heading_deg"] > rules.heading_spike_deg
            m["uncertain"] += uncertain
            m["perceived_spike"] += perceived
            m["occlusion_perceived"] += uncertain and perceived
            m["occlusion_robot"] += uncertain and spike
    for m in out.values():
        h = np.array(m.pop("robot_heading_deg"), float)
        h = h[np.isfinite(h)]
        m["robot_heading_deg"] = ({"median": float(np.median(h)), "p90": float(np.percentile(h, 90)),
                                   "max": float(h.max())} if len(h) else None)
    return out
