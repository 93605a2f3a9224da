"""Recipes end to end with small settings: navigate (oracle), view_scenario, probe_perception."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT, rrd_entities


def _run(*args, cwd):
    return subprocess.run([sys.executable, *args], cwd=cwd, capture_output=True, text=True, timeout=600)


@pytest.mark.slow
def test_navigate_oracle_crosses_the_gap(tmp_path):
    out = tmp_path / "nav"
    proc = _run(str(ROOT / "recipes" / "navigate.py"), f"scenario={ROOT / 'tasks' / 'gap_row_clean.yaml'}", "method=oracle",
                "runs=2", f"out={out}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["num_runs"] == 2
    assert summary["success_rate"] == 1.0 and summary["mean_collisions"] == 0.0
    for run in summary["runs"]:
        assert run["completed"] and run["distance"] > 20.0
        assert set(run) >= {"collisions", "max_dist_without_collision", "distance", "failures"}
    assert {r["direction"] for r in summary["runs"]} == {1, -1}
    assert (out / "trajectory.png").stat().st_size > 10_000
    assert "success rate 100.0%" in proc.stdout
    made = summary["provenance"]  # what made it: the commit, the resolved config, no scenario overrides, the seeds
    assert made["commit"] != "" and made["config"]["runs"] == 2 and made["config"]["method"] == "oracle"
    assert made["scenario_overrides"] == {} and made["seeds"] == [0, 1]


@pytest.mark.slow
def test_navigate_on_worker_processes_drives_the_same_runs(tmp_path):
    """Runs carry their own seeds: two workers give the serial summary and the same recording, step for step."""
    summaries, recordings = [], []
    for workers in (1, 2):
        out = tmp_path / f"w{workers}"
        proc = _run(str(ROOT / "recipes" / "navigate.py"), f"scenario={ROOT / 'tasks' / 'train_cylinders.yaml'}",
                    "method=lecropfollow", "perception=analytic", "runs=2", f"workers={workers}",
                    "+overrides.row_length=2.5", "plot=false", f"out={out}", f"rrd={out / 'r.rrd'}", cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr[-2000:]
        summary = json.loads((out / "summary.json").read_text())
        assert summary["workers"] == workers and summary["choice"] == "mean"  # the paper's elite mean by default
        assert summary["provenance"]["scenario_overrides"] == {"row_length": 2.5}
        summaries.append({k: v for k, v in summary.items() if k not in ("workers", "wall_time_s", "provenance")})
        recordings.append(rrd_entities(out / "r.rrd"))
        assert not list(out.glob(".r.rrd*"))  # the per-run parts are gone
    assert summaries[0] == summaries[1]
    assert recordings[0] == recordings[1]
    rows, last = recordings[0]
    steps = sum(r["steps"] for r in summaries[0]["runs"])
    assert rows["/world/robot"] == steps and last["/world/robot"] == steps - 1  # the step timeline counts on
    assert rows["/world/plants"] == 1 and {"/world/path/run_0", "/world/path/run_1"} <= set(rows)


def test_navigate_counts_collisions_and_resets(tmp_path):
    """A policy that always turns left collides repeatedly; the protocol resets and reaches the row end."""
    import torch

    from lecrop_torchrl.envs import make_env
    from lecrop_torchrl.evaluation.field_protocol import run_field_protocol

    env = make_env(ROOT / "tasks" / "train_cylinders.yaml", perception="none", max_steps=None, row_length=12.0)

    def left(td):
        td["action"] = torch.tensor([1.0, 0.6])
        return td

    r = run_field_protocol(env, left, max_steps=3000)
    assert r.collisions >= 2
    assert r.completed
    xs = [f["x"] for f in r.failures]
    assert xs == sorted(xs)  # each restart continues from the failure point
    # turning hard into the row within metres of each reset: the classifier calls them bad starts
    assert {f["cause"] for f in r.failures} == {"bad_start"} and all(f["group"] == "physical" for f in r.failures)
    assert r.max_dist_without_collision < r.distance


def test_unknown_method_is_a_clear_error():
    from lecrop_torchrl.evaluation.methods import make_policy

    with pytest.raises(ValueError, match="unknown method 'magic'.*oracle"):
        make_policy("magic")


def test_evaluate_rejects_a_missing_agent_checkpoint(tmp_path):
    proc = _run(str(ROOT / "recipes" / "evaluate.py"), "experiment=gap", "agent_checkpoint=nowhere/best.pt",
                f"out_dir={tmp_path / 'eval'}", cwd=tmp_path)
    assert proc.returncode != 0 and "agent_checkpoint=nowhere/best.pt: no such checkpoint file" in proc.stderr + proc.stdout
    assert not (tmp_path / "eval").exists()  # nothing started


def test_view_scenario_writes_pngs(tmp_path):
    proc = _run(str(ROOT / "recipes" / "view_scenario.py"), f"scenario={ROOT / 'tasks' / 'gap_row_clean.yaml'}",
                "along=9", f"out={tmp_path}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "in_gap [ True False]" in proc.stdout
    for name in ("topdown.png", "camera.png"):
        assert (tmp_path / name).stat().st_size > 5_000
    proc = _run(str(ROOT / "recipes" / "view_scenario.py"), f"scenario={ROOT / 'tasks' / 'gap_row_clean.yaml'}",
                "along=9", "offset=0.1", "perception=backbone", "+overrides.stage=harvested",
                f"out={tmp_path / 'b'}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "(backbone) at 9 m: offset +0.100 m" in proc.stdout
    record = json.loads((tmp_path / "b" / "view.json").read_text())
    assert record["in_gap"] == [True, False] and abs(record["offset_m"] - 0.1) < 1e-3
    assert record["provenance"]["scenario_overrides"] == {"stage": "harvested"}


def test_probe_perception_sees_the_gap(tmp_path):
    """In the gap (left row missing at 10 m) the left-row channel is more dispersed than on the full row (3 m)."""
    import csv

    proc = _run(str(ROOT / "recipes" / "probe_perception.py"), f"scenario={ROOT / 'tasks' / 'gap_row_clean.yaml'}",
                "perception=analytic", "along=[3,10]", f"out={tmp_path / 'probe_p0.5'}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    full, gap = csv.DictReader((tmp_path / "probe_p0.5.csv").open())
    assert float(gap["entropy_left_row"]) > float(full["entropy_left_row"])
    assert abs(float(full["est_heading_deg"])) < 3 and abs(float(full["est_offset_m"])) < 0.1  # truth: 0, 0
    bad = _run(str(ROOT / "recipes" / "probe_perception.py"), f"scenario={ROOT / 'tasks' / 'gap_row_clean.yaml'}",
               "perception=analytic", "along=[99]", f"out={tmp_path / 'x'}", cwd=tmp_path)
    assert bad.returncode != 0 and "positions must lie in" in bad.stderr + bad.stdout


def test_probe_recovery_oracle_steers_back_after_kicks(tmp_path):
    """The oracle, kicked by +-6 deg, first drifts toward the kick's side and then returns to the centre."""
    proc = _run(str(ROOT / "recipes" / "probe_recovery.py"), f"scenarios=[{ROOT / 'tasks' / 'train_cylinders.yaml'}]",
                "methods=[oracle]", "kicks=[-6,6]", "seeds=[0]", "directions=[1]", "spawn_at=1", "kick_at=3",
                "follow=4", "workers=1", f"out={tmp_path / 'rec'}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    runs = json.loads((tmp_path / "rec.json").read_text())["runs"]
    assert [r["outcome"] for r in runs] == ["passed", "passed"]
    for r in runs:
        trace = np.array(r["trace"])
        after = trace[trace[:, 0] > 0]
        extreme = after[np.argmax(np.abs(after[:, 1])), 1]
        assert np.sign(extreme) == np.sign(r["kick_deg"]) and abs(extreme) > 0.02  # pushed toward the kick
        assert abs(r["final_offset_m"]) < abs(extreme) / 2  # and steered back
        assert r["distance_after_kick_m"] >= 4.0
    assert (tmp_path / "rec.png").stat().st_size > 5_000
    bad = _run(str(ROOT / "recipes" / "probe_recovery.py"), "spawn_at=9", "kick_at=3", f"out={tmp_path / 'x'}",
               cwd=tmp_path)
    assert bad.returncode != 0 and "spawn_at < kick_at" in bad.stderr + bad.stdout


@pytest.mark.slow
def test_bench_env_writes_json(tmp_path):
    out = tmp_path / "bench.json"
    proc = _run(str(ROOT / "recipes" / "bench.py"), "section=env", "steps=20", "repeats=1", f"out={out}",
                f"scenario={ROOT / 'tasks' / 'train_cylinders.yaml'}",
                "~field_worlds.calibrated", "+realism.canopy={closure:1.3}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    figures = json.loads(out.read_text())
    fields = {f"field_{sensor}_{world}" for sensor in ("camera", "lidar", "backbone") for world in ("clean", "realism")}
    assert set(figures["env"]["steps_per_s"]) == {"single_analytic", "single_pixels_224x320", "single_no_perception",
                                                 "serial2_analytic", "parallel2_analytic"} | fields
    assert figures["env"]["realism"]["canopy"]["closure"] == 1.3  # the realism overrides, recorded
    assert all(v > 0 for v in figures["env"]["steps_per_s"].values())
    assert "machine" in figures


@pytest.mark.slow
def test_bench_eval_writes_each_cost(tmp_path):
    out = tmp_path / "bench.json"
    proc = _run(str(ROOT / "recipes" / "bench.py"), "section=eval", "steps=20", "repeats=1", f"out={out}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    fig = json.loads(out.read_text())["eval"]
    assert set(fig["plan"]) == {"full", "h1", "prior"} and set(fig["step"]) == {"lecropfollow", "cfpp", "crow"}
    assert all(v > 0 for v in (*fig["render"].values(), fig["q_two_members"]["loop"], *fig["step"].values()))


def test_diagnose_agent_prints_value_against_return_and_the_probe():
    proc = _run(str(ROOT / "recipes" / "diagnose_agent.py"), "episodes=1", "max_steps=15", "probe_episodes=1",
                cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "corr(Q, return)" in proc.stdout and "heading-error probe on" in proc.stdout
    assert re.search(r"steering law over \d+ steps \(\d collisions in 1 episodes\): omega = [+-]", proc.stdout)


def test_steering_law_recovers_a_known_feedback_law():
    from lecrop_torchrl.evaluation.diagnostics import steering_law

    rng = np.random.default_rng(0)
    rows = [{"seen_heading": h, "seen_offset": o, "omega_cmd": -2.0 * h - 0.5 * o + 0.1}
            for h, o in rng.normal(0, [0.2, 0.1], size=(50, 2))]
    k_h, k_o, b, r2 = steering_law(rows)
    assert (k_h, k_o, b) == pytest.approx((-2.0, -0.5, 0.1)) and r2 == pytest.approx(1.0)


def test_recovery_readings_recover_a_known_reading():
    """A geometry that reads offset = -1.2 m/rad x heading without near rows and the true pose with them is fitted back."""
    from lecrop_torchrl.evaluation.recovery import readings

    rng = np.random.default_rng(0)
    trace = []
    for offset, heading_deg in rng.normal(0, [0.1, 5.0], size=(80, 2)):
        present = [1.0, 0.0, 0.2][len(trace) % 3]  # share of the near rows' plants in view
        read_offset = -1.2 * np.radians(heading_deg) if present < 0.1 else offset
        trace.append([0.0, offset, heading_deg, present, read_offset, heading_deg, 4.0, 4.0])
    fits = {f["near_rows"]: f for f in readings([{"scenario_name": "s", "method": "m", "trace": trace}])}
    assert set(fits) == {"rows", "partial", "none"}
    assert fits["none"]["offset_read_per_offset"] == pytest.approx(0.0, abs=1e-3)
    assert fits["none"]["offset_read_per_heading_m_per_rad"] == pytest.approx(-1.2, abs=1e-3)
    assert fits["rows"]["offset_read_per_offset"] == pytest.approx(1.0, abs=1e-3)
    assert fits["rows"]["heading_read_per_heading"] == pytest.approx(1.0, abs=1e-3)
    assert readings([{"scenario_name": "s", "method": "oracle", "trace": [[0.0, 0.0, 0.0, 0.0] + [None] * 4]}]) == []


def test_probe_termination_scores_the_agent_head_and_a_fresh_one(tmp_path):
    out = tmp_path / "termination.json"
    proc = _run(str(ROOT / "recipes" / "probe_termination.py"), "transitions=300", "updates=20", f"out={out}",
                cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "collisions; held out:" in proc.stdout
    record = json.loads(out.read_text())
    assert f"held out: {record['held_out']['transitions']} transitions" in proc.stdout
    for head in ("agent_head", "latent_next/uniform"):
        s = record[head]
        assert s["fp_budget"] == 0.05 and 0.0 <= s["auc"] <= 1.0
        assert f"{head:<26} p > 0.5: recall {s['recall']:.2f}" in proc.stdout
        assert f"recall {s['recall_at_fp_budget']:.2f} (p > {s['threshold_at_fp_budget']:.3g})" in proc.stdout
    assert record["provenance"]["config"]["perception"] == "analytic"


def test_backbone_training_takes_bf16_only_where_the_cpu_has_it():
    from lecrop_torchrl.cpu import native_bf16
    from lecrop_torchrl.perception.training import use_bf16

    assert use_bf16("auto") is native_bf16()
    assert use_bf16(True) is True and use_bf16(False) is False
    with pytest.raises(ValueError, match="expected true, false or auto"):
        use_bf16("yes")


def test_bench_counts_matrix_product_flops():
    """The agent bench's FLOP floor counts what a layer's forward and backward multiply (2·B·I·O each product)."""
    import torch

    from lecrop_torchrl.bench.agent import matmul_flops

    layer, x = torch.nn.Linear(16, 4), torch.randn(8, 16, requires_grad=True)
    assert matmul_flops(lambda: layer(x)) == 2 * 8 * 16 * 4
    assert matmul_flops(lambda: layer(x).sum().backward()) == 3 * 2 * 8 * 16 * 4  # + grad input, grad weight


def test_atomic_writes_leave_no_temporary_file_and_the_usual_mode(tmp_path):
    import os
    import stat

    from lecrop_torchrl.io import write_json_atomic

    path = write_json_atomic({"a": 1}, tmp_path / "sub" / "x.json")
    assert json.loads(path.read_text()) == {"a": 1} and os.listdir(path.parent) == ["x.json"]
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask
    with pytest.raises(TypeError):
        write_json_atomic({"a": object()}, tmp_path / "sub" / "y.json")
    assert os.listdir(path.parent) == ["x.json"]  # the failed write left nothing behind
