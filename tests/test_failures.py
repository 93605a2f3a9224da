"""The failure-mode classifier on constructed telemetry: each of the paper's rules fires where it should."""

import math

import numpy as np
import pytest

from lecrop_torchrl.evaluation.failures import FailureRules, classify, group_of

N = 40  # 2 s at 20 Hz


def _tel(omega=None, roll_pitch=None, saturation=None, heading=None, entropy=None):
    return {
        "omega": np.zeros(N) if omega is None else np.asarray(omega, float),
        "roll_pitch_deg": np.full(N, 2.0) if roll_pitch is None else np.asarray(roll_pitch, float),
        "saturation": np.full(N, 0.3) if saturation is None else np.asarray(saturation, float),
        "perceived_heading_deg": np.full(N, 3.0) if heading is None else np.asarray(heading, float),
        "entropy": np.full(N, 3.2) if entropy is None else np.asarray(entropy, float),
    }


def test_perception_error_small_corrections_far_from_spawn():
    out = classify(_tel(omega=np.full(N, 0.05)), 20.0)
    assert out["mode"] == "perception" and out["group"] == "semantic"


def test_occlusion_needs_uncertainty_and_heading_spike():
    heading = np.full(N, 3.0)
    heading[30] = 60.0
    assert classify(_tel(omega=np.full(N, 0.05), heading=heading, entropy=np.full(N, 5.5)), 20.0)["mode"] == "occlusion"
    # the spike alone (sharp heatmaps) is not an occlusion
    assert classify(_tel(omega=np.full(N, 0.05), heading=heading), 20.0)["mode"] == "perception"


def test_actuation_by_saturation_or_omega_variance():
    assert classify(_tel(omega=np.full(N, 0.5), saturation=np.full(N, 1.0)), 20.0)["mode"] == "actuation"
    zigzag = 0.9 * np.sign(np.sin(np.arange(N)))
    out = classify(_tel(omega=zigzag), 20.0)
    assert out["mode"] == "actuation" and out["group"] == "physical"
    assert out["evidence"]["omega_std"] > 0.6


def test_bad_start_and_terrain():
    assert classify(_tel(omega=np.full(N, 0.05)), 3.0)["mode"] == "bad_start"
    rp = np.full(N, 2.0)
    rp[10] = 30.0
    assert classify(_tel(omega=np.full(N, 0.05), roll_pitch=rp), 20.0)["mode"] == "terrain"


def test_unexplained_is_other_and_lidar_methods_skip_occlusion():
    assert classify(_tel(omega=np.full(N, 0.4)), 20.0)["mode"] == "other"
    nan = np.full(N, np.nan)
    out = classify(_tel(omega=np.full(N, 0.05), heading=nan, entropy=nan), 20.0)
    assert out["mode"] == "perception" and out["evidence"]["mean_entropy"] is None
    assert group_of("other") == "other"


@pytest.mark.parametrize("field,value,mode", [("bad_start_m", 100.0, "bad_start"), ("bad_start_m", 19.9, "perception"),
                                              ("terrain_deg", 1.9, "terrain"), ("terrain_deg", 2.1, "perception")])
def test_thresholds_are_configurable(field, value, mode):
    """The same failure (20 m from the spawn, 2 deg of roll/pitch) changes verdict where a threshold passes it."""
    assert classify(_tel(omega=np.full(N, 0.05)), 20.0)["mode"] == "perception"  # the default rules
    assert classify(_tel(omega=np.full(N, 0.05)), 20.0, rules=FailureRules(**{field: value}))["mode"] == mode


def _turning_path(turn_deg: float, direction: int = 1, respawn_at: int | None = None) -> np.ndarray:
    """2.5 cm per step along the row (``direction``), then 20 steps at ``turn_deg`` to it; optionally a 0.5 m
    jump sideways (a respawn) at step ``respawn_at``."""
    heading = np.r_[np.zeros(60), np.full(20, math.radians(turn_deg))]
    d = 0.025 * np.stack([direction * np.cos(heading), np.sin(heading)], axis=1)
    if respawn_at is not None:
        d[respawn_at] = [0.0, 0.5]
    return np.cumsum(d, axis=0)


def test_robot_heading_before_a_collision_from_the_recorded_path():
    """The robot's own heading over the window before a collision, from a path thinned as the run files are:
    a 60° turn reads 60° (either driving direction); outside the window it is not seen; a respawn's jump is
    not a heading."""
    from lecrop_torchrl.evaluation.failures import path_heading_before

    for direction in (1, -1):
        path = _turning_path(60.0, direction)
        assert path_heading_before(path, 1, 80, direction, 40) == pytest.approx(60.0, abs=0.1)
        assert path_heading_before(path[::2], 2, 80, direction, 40) == pytest.approx(60.0, abs=0.1)
        assert path_heading_before(path, 1, 55, direction, 40) == pytest.approx(0.0, abs=0.1)  # before the turn
    jumped = _turning_path(0.0, respawn_at=50)
    assert path_heading_before(jumped, 1, 80, 1, 40) == pytest.approx(0.0, abs=0.1)


def test_heading_readings_count_the_occlusion_rule_under_both_readings():
    """A collision after a 60° turn with diffuse heatmaps is occlusion under the robot's reading only when the
    perceived heading stayed small; LiDAR runs (no heatmap) count the robot's spike but never occlusion."""
    from lecrop_torchrl.evaluation.failures import heading_readings

    path = _turning_path(60.0).round(3).tolist()

    def record(method, entropy, perceived):
        ev = {"mean_entropy": entropy, "max_abs_perceived_heading_deg": perceived}
        return {"method": method, "steps": 80, "direction": 1, "path": path,
                "failures": [{"step": 80, "evidence": ev}]}

    table = heading_readings([record("cam", 4.8, 10.0), record("cam", 3.3, 50.0), record("lidar", None, None)])
    cam, lidar = table["cam"], table["lidar"]
    assert (cam["collisions"], cam["uncertain"], cam["perceived_spike"], cam["robot_spike"]) == (2, 1, 1, 2)
    assert (cam["occlusion_perceived"], cam["occlusion_robot"]) == (0, 1)
    assert (lidar["robot_spike"], lidar["occlusion_robot"], lidar["with_heatmap"]) == (1, 0, 0)
    # the run files round the path to 1 mm: at 2.5 cm per step that is up to ~2.3° on one step
    assert cam["robot_heading_deg"]["max"] == pytest.approx(60.0, abs=3.0)


def test_failure_readings_recipe_reads_run_files_and_names_a_folder_without_them(tmp_path):
    """The recipe tabulates a folder of run files (the JSON it writes holds the counts) and refuses an empty
    folder by name."""
    import json
    import subprocess
    import sys

    from lecrop_torchrl.paths import ROOT

    runs = tmp_path / "runs"
    runs.mkdir()
    ev = {"mean_entropy": 4.8, "max_abs_perceived_heading_deg": 10.0}
    record = {"experiment": "gap", "method": "cam", "steps": 80, "direction": 1,
              "path": _turning_path(60.0).round(3).tolist(), "failures": [{"step": 80, "evidence": ev}]}
    (runs / "gap-cam-00-s0.json").write_text(json.dumps({"record": record}))
    out = tmp_path / "readings.json"
    recipe = str(ROOT / "recipes/failure_readings.py")
    done = subprocess.run([sys.executable, recipe, f"runs={runs}", f"out={out}"], capture_output=True, text=True,
                          cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert json.loads(out.read_text())["methods"]["cam"]["occlusion_robot"] == 1
    empty = tmp_path / "empty"
    empty.mkdir()
    done = subprocess.run([sys.executable, recipe, f"runs={empty}"], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode != 0 and str(empty) in done.stderr
