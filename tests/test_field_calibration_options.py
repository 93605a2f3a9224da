"""Per-method policy options in the calibration's runs (e.g. CROW with the next rows out as a fallback)."""

import pytest
from conftest import ROOT


def test_method_options_reach_their_method_only_and_its_policy():
    from lecrop_torchrl.evaluation.experiments import _policy as job_policy
    from lecrop_torchrl.evaluation.field_calibration import level_jobs

    jobs = level_jobs({}, root=str(ROOT), field_runs=0, gap_runs=2, method_options={"crow": {"outer_rows": False}})
    by = {m: [j for j in jobs if j.method == m] for m in ("cfpp", "crow")}
    assert all(j.options == () for j in by["cfpp"])
    assert all(j.options == (("outer_rows", False),) for j in by["crow"])
    plain = level_jobs({}, root=str(ROOT), field_runs=0, gap_runs=2, methods=["crow"])
    assert all(j.options == () for j in plain)  # no options: the runs (and their cache keys) as before
    policy, _ = job_policy(by["crow"][0])
    assert policy.module.tracker.outer_rows is False  # over the package default (true)
    assert job_policy(plain[0])[0].module.tracker.outer_rows is True


def test_an_unknown_method_option_names_the_key():
    from lecrop_torchrl.baselines.crow import crow_policy

    with pytest.raises((KeyError, ValueError), match="outer_row"):
        crow_policy(outer_row=True)


def test_crow_runs_name_the_fallback_so_a_changed_default_never_reuses_old_runs():
    from lecrop_torchrl.baselines.common import load_config
    from lecrop_torchrl.evaluation.experiments import _job_key, jobs_for

    default = load_config("crow")["outer_rows"]
    plain = jobs_for("gap", root=str(ROOT), runs=1, seed=0, methods=["crow"])[0]
    off = jobs_for("gap", root=str(ROOT), runs=1, seed=0, methods=["crow"],
                   method_options={"crow": {"outer_rows": False}})[0]
    on = jobs_for("gap", root=str(ROOT), runs=1, seed=0, methods=["crow"],
                  method_options={"crow": {"outer_rows": True}})[0]
    assert "options" not in _job_key(off)  # the lane's rows only: the key of every run stored before the option
    assert _job_key(on)["options"] == [["outer_rows", True]]
    assert _job_key(plain) == (_job_key(on) if default else _job_key(off))


def test_experiment_overrides_reach_their_protocol_only():
    """A level's per-protocol fields reach that protocol's runs and no other; a field run's screen length still
    wins; a misspelt protocol is named."""
    from lecrop_torchrl.evaluation.field_calibration import level_jobs

    thin = {"degraded": [{"row": "right", "missing_plant_prob": 0.9, "start": 6.1, "end": 14.8}]}
    jobs = level_jobs({"lateral_jitter": 0.05}, root=str(ROOT), field_runs=1, gap_runs=2, methods=["cfpp"],
                      row_length=25.0, experiment_overrides={"gap": thin, "field": {"row_length": 10.0}})
    by = {e: [dict(j.overrides) for j in jobs if j.experiment == e] for e in ("field", "harvested", "gap")}
    assert all(o["lateral_jitter"] == 0.05 for e in by for o in by[e])
    assert all("degraded" in o for o in by["gap"]) and not any("degraded" in o for o in by["field"] + by["harvested"])
    assert [o["row_length"] for o in by["field"] + by["harvested"]] == [25.0, 25.0]
    with pytest.raises(ValueError, match="gaps"):
        level_jobs({}, root=str(ROOT), experiment_overrides={"gaps": thin})
