"""LeCropFollow end to end: the shipped agent on backbone heatmaps, its ablation modes, the rerun view."""

import json
import math

import numpy as np
import pytest
import torch
from conftest import ROOT, TASKS, rrd_entities

from lecrop_torchrl.envs import make_env
from lecrop_torchrl.evaluation.field_protocol import run_field_protocol
from lecrop_torchrl.io import sha256_file
from lecrop_torchrl.paths import AGENT_CHECKPOINT
from lecrop_torchrl.planning.lecropfollow import LeCropFollowPolicy
from lecrop_torchrl.robot import CONTROL_TIMESTEP, unscale_action
from lecrop_torchrl.viz.rerun_log import RolloutRecorder, imagined_paths, merge_runs
from lecrop_torchrl.world_model import CheckpointError, agent_from_checkpoint, read_checkpoint
from lecrop_torchrl.world_model.ensemble import _members_forward
from lecrop_torchrl.world_model.math import two_hot_decode

SHIPPED_MANIFEST = AGENT_CHECKPOINT.parent / "manifest.json"


def test_imagined_paths_known_answer():
    """Straight at the filter's steady state moves v*dt per step; a constant turn bends the path left."""
    v, w = 0.9, 0.0
    a = unscale_action(np.array([v, w]))
    paths = imagined_paths(np.array([1.0, 2.0, 0.0]), np.array([v, w]), np.tile(a, (1, 3, 1)))
    assert paths.shape == (1, 4, 2)
    np.testing.assert_allclose(paths[0, :, 0], 1.0 + v * CONTROL_TIMESTEP * np.arange(4), atol=1e-9)
    np.testing.assert_allclose(paths[0, :, 1], 2.0, atol=1e-12)
    # heading pi/2: moves along +y
    up = imagined_paths(np.array([0.0, 0.0, math.pi / 2]), np.array([v, w]), np.tile(a, (1, 2, 1)))
    np.testing.assert_allclose(up[0, -1], [0.0, 2 * v * CONTROL_TIMESTEP], atol=1e-9)
    left = imagined_paths(np.zeros(3), np.array([v, 0.9]), np.tile(unscale_action(np.array([v, 0.9])), (1, 5, 1)))
    assert left[0, -1, 1] > 0
    with pytest.raises(ValueError, match=r"\[K, H, 2\]"):
        imagined_paths(np.zeros(3), np.zeros(2), np.zeros((3, 2)))


def test_missing_or_corrupt_checkpoint_is_a_clear_error(tmp_path):
    with pytest.raises(CheckpointError, match="does not exist"):
        LeCropFollowPolicy(tmp_path / "nope.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="corrupt"):
        LeCropFollowPolicy(bad)


def test_shipped_agent_manifest_describes_its_weights():
    """What the manifest says of the weights is what the file holds: size, parameters, counters, config."""
    manifest = json.loads(SHIPPED_MANIFEST.read_text())
    assert AGENT_CHECKPOINT.stat().st_size < 25 * 2**20
    assert manifest["weights"] == AGENT_CHECKPOINT.name
    assert manifest["size_bytes"] == AGENT_CHECKPOINT.stat().st_size
    payload = read_checkpoint(AGENT_CHECKPOINT)
    assert manifest["parameters"] == agent_from_checkpoint(AGENT_CHECKPOINT).num_parameters()
    assert manifest["env_steps"] == payload["counters"]["agent_step"]
    assert manifest["updates"] == payload["counters"]["updates"]
    assert manifest["config"] == payload["extra"]["config"]
    assert manifest["env"]["perception"] == "backbone" and "train_cylinders" in manifest["env"]["scenario"]
    if "sha256" in manifest:  # manifests written by the shipping code since it records the digest
        assert manifest["sha256"] == sha256_file(AGENT_CHECKPOINT)


def test_a_shipped_agent_is_verified_when_it_loads(tmp_path):
    """ship_agent writes the weights' sha256 into the manifest; a changed file is refused, naming it."""
    from lecrop_torchrl.envs.crop_row import dynamics_digest
    from lecrop_torchrl.training.shipping import ship_agent
    from lecrop_torchrl.world_model import AgentConfig, TdMpc2Agent, save_checkpoint

    cfg = AgentConfig(latent_dim=16, enc_dim=16, mlp_dim=16, num_q=2, num_bins=11, simnorm_dim=8, horizon=2,
                      num_samples=8, num_elites=2, num_pi_trajs=2, iterations=1)
    agent = TdMpc2Agent(cfg, 6, 2)
    run = tmp_path / "run"
    save_checkpoint(run / "checkpoint.pt", agent, None, counters={"agent_step": 7, "updates": 3},
                    extra={"config": {"env": {"perception": "analytic"}}, "evals": [], "wall_s": 1.0})
    results = ROOT / "docs" / "results" / "lecropfollow_training"
    value = results / "value_ab_s1" / "w1.json"
    term = results / "termination" / "seed0_step14051_backbone.json"
    not_a_probe = tmp_path / "not_a_probe.json"
    not_a_probe.write_text(json.dumps({"checkpoint": "x.pt"}))
    with pytest.raises(ValueError, match=r"not_a_probe\.json: neither a probe_value"):
        ship_agent(run, tmp_path / "refused", [], probes=[value, not_a_probe])
    assert not (tmp_path / "refused").exists()  # nothing shipped when a probe is refused
    manifest = ship_agent(run, tmp_path / "ship", [], probes=[value, term])
    shipped = tmp_path / "ship" / "agent.pt"
    assert manifest["sha256"] == sha256_file(shipped) and manifest["env_steps"] == 7
    assert manifest["robot_dynamics"] == dynamics_digest()
    v, t = manifest["probes"]
    rec_v, rec_t = json.loads(value.read_text()), json.loads(term.read_text())
    assert v["kind"] == "value" and v["corr_q_return_held_out"] == rec_v["q"]["corr"]
    assert v["collided"] == rec_v["collided"] == 14 and v["checkpoint"] == rec_v["checkpoint"]
    assert t["kind"] == "termination" and t["recall_at_fp_budget"] == rec_t["agent_head"]["recall_at_fp_budget"]
    assert agent_from_checkpoint(shipped).num_parameters() == agent.num_parameters()
    blob = bytearray(shipped.read_bytes())
    blob[len(blob) // 2] ^= 0xFF
    shipped.write_bytes(bytes(blob))
    with pytest.raises(CheckpointError, match=r"agent\.pt does not match its manifest"):
        agent_from_checkpoint(shipped)


@pytest.mark.parametrize("mode,horizon,elites", [("full", 3, 48), ("h1", 1, 48), ("prior", 3, 1)])
def test_modes_of_the_shipped_agent(mode, horizon, elites):
    """Each mode's action is what its definition says, recomputed from the agent's own networks."""
    policy = LeCropFollowPolicy(mode=mode)
    agent = policy.agent
    td = make_env(TASKS / "train_cylinders.yaml", perception="analytic", seed=0).reset()
    out = policy(td.clone())
    elites_a, chosen = out["planner", "elite_actions"], out["planner", "chosen_actions"]
    assert elites_a.shape == (elites, horizon, 2) and chosen.shape == (horizon, 2)
    with torch.no_grad():
        z = agent.encoder(td["observation"].float()[None])
        torch.testing.assert_close(out["planner", "latent"].reshape(1, -1), z, atol=1e-4, rtol=1e-4)
        action = out["action"].reshape(1, 2)
        torch.testing.assert_close(out["action"], chosen[0].clamp(-1, 1))  # the first action is executed
        if mode == "prior":  # L1: the policy prior's mean action, no planning
            torch.testing.assert_close(action, agent.policy_prior.module(z)[1].clamp(-1, 1), atol=1e-4, rtol=1e-4)
        else:  # L2 / L3: the paper's MPPI weights exp(T (R - R_max)), normalised, and their mean of the elites
            w, ret = out["planner", "elite_weights"], out["planner", "elite_returns"]
            expect = torch.exp(agent.cfg.temperature * (ret - ret.max()))
            torch.testing.assert_close(w, expect / expect.sum(), atol=1e-5, rtol=1e-4)
            torch.testing.assert_close(chosen, (w[:, None, None] * elites_a).sum(0), atol=1e-5, rtol=1e-4)
        # the predicted value is TD-MPC2's: the mean of two randomly drawn Q members at (z, action)
        qe = agent.q_ensemble
        params, module = qe._source("detached")
        logits = _members_forward(params, module, torch.cat([z, action], -1), list(range(qe.num_q)))
        member = two_hot_decode(logits.float(), qe.vmin, qe.vmax, qe.num_bins).reshape(qe.num_q)
        pairs = torch.stack([(member[i] + member[j]) / 2 for i in range(qe.num_q) for j in range(i + 1, qe.num_q)])
        assert (pairs - out["planner", "pred_value"].reshape(())).abs().min() < 1e-4


@pytest.mark.slow
def test_short_lecropfollow_run_end_to_end_with_rrd(tmp_path):
    """Shipped backbone + shipped agent drive a 3 m row; the .rrd holds every entity once per step
    (images every second step)."""
    env = make_env(TASKS / "train_cylinders.yaml", perception="backbone", pixels=True, seed=3, max_steps=None,
                   row_length=3.0, random_gaps={"per_100m": 0.0, "length": [1.0, 2.0]})
    policy = LeCropFollowPolicy()
    path = tmp_path / "run.rrd"
    with RolloutRecorder(path) as rec:
        rec.start_run(0, env)
        result = run_field_protocol(env, policy, max_steps=40, on_step=rec.log_step)
    assert not (tmp_path / ".run.rrd.tmp").exists()
    rows = rrd_entities(path)[0]
    steps = result.steps
    assert steps == 40 or result.completed
    for entity in ["/world/robot", "/world/imagined/elites", "/world/imagined/chosen", "/plan/pred_reward",
                   "/plan/pred_value", "/action/v", "/action/omega"]:
        assert rows.get(entity) == steps, (entity, rows.get(entity), steps)
    for entity in ["/camera", "/heatmap/vp", "/heatmap/left_row", "/heatmap/right_row"]:  # image_every=2
        assert rows.get(entity) == (steps + 1) // 2, (entity, rows.get(entity), steps)
    assert rows["/world/plants"] == 1 and rows["/events"] >= 1
    assert rows.get("/world/path/run_0", 0) >= 1
    # a trained agent drives near v* = 0.9 m/s (40 steps: 1.8 m) on a clear row without a collision
    assert result.collisions == 0 and result.distance > 1.2, result


def test_merge_runs_counts_the_timelines_on_across_runs(tmp_path):
    """Two per-run recordings (5 and 3 steps, each from step 0) join as one recorder would have logged them."""
    import pyarrow as pa
    import rerun as rr
    import rerun.chunk

    parts = []
    for k, n in enumerate([5, 3]):
        rec = rr.RecordingStream("t")
        parts.append(tmp_path / f"part{k}.rrd")
        rec.save(str(parts[-1]))
        rec.log("world/plants", rr.Points3D([[float(k), 0.0, 0.0]]), static=True)
        for s in range(n):
            rec.set_time("step", sequence=s)
            rec.set_time("sim_time", duration=s * CONTROL_TIMESTEP)
            rec.log("action/v", rr.Scalars(float(10 * k + s)))
        rec.flush()
        rec.disconnect()
    merged = merge_runs(parts, tmp_path / "all.rrd")
    assert merged.exists() and not (tmp_path / ".all.rrd.tmp").exists()
    assert rrd_entities(merged)[0] == {"/__properties": 1, "/world/plants": 1, "/action/v": 8}
    steps, times, values, plants = [], [], [], None
    for chunk in rerun.chunk.RrdReader(str(merged)).stream():
        batch = chunk.to_record_batch()
        if str(chunk.entity_path) == "/action/v":
            steps += batch.column("step").to_pylist()
            times += batch.column("sim_time").cast(pa.int64()).to_pylist()
            values += [v[0] for v in batch.column("Scalars:scalars").to_pylist()]
        elif str(chunk.entity_path) == "/world/plants":
            plants = batch.column("Points3D:positions").to_pylist()
    order = np.argsort(steps)
    assert sorted(steps) == list(range(8))
    np.testing.assert_allclose(np.array(times)[order], np.arange(8) * CONTROL_TIMESTEP * 1e9)
    assert list(np.array(values)[order]) == [0, 1, 2, 3, 4, 10, 11, 12]  # the second run follows the first
    assert plants == [[[0.0, 0.0, 0.0]]]  # the static field of the first part


def test_recorder_leaves_no_file_on_error(tmp_path):
    path = tmp_path / "x.rrd"
    with pytest.raises(RuntimeError):
        with RolloutRecorder(path):
            raise RuntimeError("boom")
    assert not path.exists() and not (tmp_path / ".x.rrd.tmp").exists()


def test_navigate_lists_lecropfollow_methods():
    from lecrop_torchrl.evaluation.methods import METHODS

    assert {"lecropfollow", "lecropfollow_h1", "lecropfollow_prior"} <= set(METHODS)
    assert METHODS["lecropfollow"].perception == "backbone"
    assert (ROOT / "recipes" / "navigate.py").exists()
