"""The failure-mode classifier on constructed telemetry: each of the paper's rules fires where it should."""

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
