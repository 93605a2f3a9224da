"""The robot-side controller: simulator-free import, the simulator's commands from its frames, the ONNX runtime,
ROS 2 bags in and out, the example node."""

from __future__ import annotations

import ast
import json
import py_compile
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from lecrop_torchrl.deploy import Controller
from lecrop_torchrl.deploy.bag import BagError, BagWriter, read_frames, read_messages, write_sim_run
from lecrop_torchrl.deploy.export import sha256
from lecrop_torchrl.deploy.onnx_runtime import OnnxError, OnnxNetworks, read_manifest
from lecrop_torchrl.deploy.replay import CMD_TOPIC, HEATMAP_TOPIC, replay_bag
from lecrop_torchrl.paths import AGENT_CHECKPOINT, BACKBONE_DIR
from lecrop_torchrl.robot import OMEGA_RANGE, V_RANGE

ROOT = Path(__file__).resolve().parents[1]
STEPS = 24
REPLAYED = 12  # frames of the recorded run replayed from a bag


def _argmax(heatmap: np.ndarray) -> np.ndarray:
    return heatmap.reshape(3, -1).argmax(1)


@pytest.fixture(scope="module", autouse=True)
def one_thread():
    """These tests compare numbers, not speed: one torch thread (two on a shared 2-core machine can be 10x slower)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def sim_run(one_thread):
    """A few dozen steps of the simulator's LeCropFollow policy on backbone perception, as navigate drives them."""
    from lecrop_torchrl.envs import make_env
    from lecrop_torchrl.evaluation.field_protocol import run_field_protocol
    from lecrop_torchrl.planning.lecropfollow import LeCropFollowPolicy

    policy = LeCropFollowPolicy(mode="full")
    # the calibrated field: the shipped backbone, as the controller's (a *_clean world names the previous one)
    env = make_env("tasks/field_flowering.yaml", perception="backbone", pixels=True, seed=3, max_steps=None,
                   row_length=12)
    # seeded after building the policy and the env (both draw random initial weights before loading theirs):
    # from here on only the planner draws, as in the controller's own stream seeded alike
    torch.manual_seed(7)
    policy.reset()
    rec = {k: [] for k in ("frames", "actions", "commands", "poses", "velocities", "heatmaps", "is_init")}

    def collect(td):
        rec["frames"].append(td["pixels"].numpy().copy())
        rec["heatmaps"].append(td["heatmap"].numpy().copy())
        rec["actions"].append(td["action"].numpy().astype(float))
        rec["commands"].append(td["next", "info", "command"].numpy().astype(float))
        rec["poses"].append(td["info", "pose"].numpy().astype(float))
        rec["velocities"].append(td["info", "velocity"].numpy().astype(float))
        rec["is_init"].append(bool(td["is_init"]))

    result = run_field_protocol(env, policy, max_steps=STEPS, on_step=collect)
    env.close()
    assert result.collisions == 0 and result.steps == STEPS  # one uninterrupted stretch: no reset inside
    out = {k: np.array(v) for k, v in rec.items()}
    out["stamps"] = np.arange(1, STEPS + 1, dtype=np.int64) * 50_000_000 + 1_700_000_000_000_000_000
    return out


@pytest.fixture(scope="module")
def onnx_dir(tmp_path_factory):
    """The shipped networks exported by ``recipes/export.py``."""
    out = tmp_path_factory.mktemp("onnx")
    proc = subprocess.run([sys.executable, "recipes/export.py", f"out={out}"], cwd=ROOT, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out


@pytest.fixture(scope="module")
def torch_steps(sim_run):
    controller = Controller(seed=7)
    return [controller.step(f, s) for f, s in zip(sim_run["frames"], sim_run["stamps"], strict=True)]


# ------------------------------------------------------------------ no simulator
def test_deploy_runs_without_the_simulator_installed():
    """With dm_control, mujoco and lecrop_torchrl.envs made unimportable, deploy imports and steps a frame."""
    code = """
import sys
BLOCKED = ("dm_control", "mujoco", "lecrop_torchrl.envs")
for name in BLOCKED:
    sys.modules[name] = None  # as if not installed: importing it raises, find_spec returns None
import numpy as np
import lecrop_torchrl.deploy
import lecrop_torchrl.deploy.bag, lecrop_torchrl.deploy.export, lecrop_torchrl.deploy.replay
from lecrop_torchrl.deploy import Controller
step = Controller(mode="prior").step(np.full((224, 320, 3), 90, np.uint8), 1)
assert np.isfinite(step.v) and np.isfinite(step.omega)
loaded = [m for m, v in sys.modules.items() if v is not None and m.split(".")[0] in ("dm_control", "mujoco")]
loaded += [m for m, v in sys.modules.items() if v is not None and m.startswith("lecrop_torchrl.envs")]
assert not loaded, loaded
print("ok")
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0 and proc.stdout.strip().endswith("ok"), proc.stderr[-3000:]


def test_deploy_import_loads_neither_dm_control_nor_envs():
    """A plain import: no dm_control, no simulator module (torchrl itself probes mujoco when it is installed)."""
    code = ("import sys, lecrop_torchrl.deploy, lecrop_torchrl.deploy.replay, lecrop_torchrl.deploy.bag; "
            "print([m for m in sys.modules if m.startswith(('dm_control', 'lecrop_torchrl.envs'))])")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.strip() == "[]"


# ------------------------------------------------------------------ the simulator's commands
def test_controller_issues_the_simulators_commands_on_its_frames(sim_run, torch_steps):
    actions = np.array([s.action for s in torch_steps])
    commands = np.array([s.command for s in torch_steps])
    assert np.array_equal(actions, sim_run["actions"])  # the same planner, observation and random stream
    assert np.abs(commands - sim_run["commands"]).max() < 1e-6  # the env reports its command in float32
    heatmaps = np.array([s.heatmap for s in torch_steps])
    assert np.array_equal(heatmaps, sim_run["heatmaps"])
    assert commands[:, 0].min() >= V_RANGE[0] and commands[:, 0].max() <= V_RANGE[1]
    assert np.abs(commands[:, 1]).max() <= OMEGA_RANGE[1]
    assert np.abs(np.diff(commands, axis=0)).max() > 1e-3  # the run steers: the comparison is not on a constant


def test_controller_reset_and_seed_make_commands_repeatable(sim_run, torch_steps):
    controller = Controller(seed=7)
    first = [controller.step(f).action for f in sim_run["frames"][:4]]
    controller.reset()
    again = [controller.step(f).action for f in sim_run["frames"][:4]]
    assert np.array_equal(np.array(first), np.array(again))
    assert np.array_equal(np.array(first), np.array([s.action for s in torch_steps[:4]]))
    other = Controller(seed=8)
    differs = [other.step(f).action for f in sim_run["frames"][:4]]
    assert not np.array_equal(np.array(first[1:]), np.array(differs[1:]))  # the seed is the MPPI stream


def test_controller_keeps_its_stream_apart_from_torchs_global_rng(sim_run, torch_steps):
    controller = Controller(seed=7)
    actions = []
    for frame in sim_run["frames"][:4]:
        torch.rand(1000)  # other code drawing between frames
        actions.append(controller.step(frame).action)
    assert np.array_equal(np.array(actions), np.array([s.action for s in torch_steps[:4]]))


def test_controller_takes_other_frame_sizes(sim_run):
    frame = sim_run["frames"][0]
    big = np.repeat(np.repeat(frame, 2, axis=0), 2, axis=1)  # 448 x 640: area resize gives the same input
    a, b = Controller(seed=0).step(frame), Controller(seed=0).step(big)
    assert np.array_equal(_argmax(a.heatmap), _argmax(b.heatmap))
    odd = Controller(seed=0).step(np.ascontiguousarray(big[:300, :500]))
    assert np.allclose(odd.heatmap.reshape(3, -1).sum(1), 1.0, atol=1e-4)


def test_controller_rejects_bad_input(sim_run):
    controller = Controller(mode="prior")
    frame = sim_run["frames"][0]
    with pytest.raises(ValueError, match="uint8"):
        controller.step(frame.astype(np.float32))
    with pytest.raises(ValueError, match=r"H x W x 3"):
        controller.step(frame[..., :2].copy())
    with pytest.raises(TypeError, match="numpy array"):
        controller.step(torch.from_numpy(frame))
    controller.step(frame, 200)
    with pytest.raises(ValueError, match="earlier than the previous"):
        controller.step(frame, 100)
    controller.reset()
    controller.step(frame, 100)
    with pytest.raises(ValueError, match="mode"):
        Controller(mode="best")
    with pytest.raises(ValueError, match="runtime"):
        Controller(runtime="tensorrt")
    with pytest.raises(ValueError, match="onnx_dir"):
        Controller(runtime="onnx")
    from lecrop_torchrl.world_model.checkpoint import CheckpointError

    with pytest.raises(CheckpointError, match="nowhere.pt"):
        Controller(agent="/nonexistent/nowhere.pt")


# ------------------------------------------------------------------ ONNX
def test_onnx_runtime_matches_torch_on_recorded_frames(sim_run, torch_steps, onnx_dir):
    controller = Controller(runtime="onnx", onnx_dir=onnx_dir, seed=7)
    steps = [controller.step(f, s) for f, s in zip(sim_run["frames"], sim_run["stamps"], strict=True)]
    argmax_same = [np.array_equal(_argmax(a.heatmap), _argmax(b.heatmap)) for a, b in zip(steps, torch_steps,
                                                                                          strict=True)]
    d_action = max(np.abs(a.action - b.action).max() for a, b in zip(steps, torch_steps, strict=True))
    d_command = max(np.abs(a.command - b.command).max() for a, b in zip(steps, torch_steps, strict=True))
    d_heatmap = max(np.abs(a.heatmap - b.heatmap).max() for a, b in zip(steps, torch_steps, strict=True))
    print(f"onnx vs torch over {len(steps)} frames: argmax identical {sum(argmax_same)}/{len(steps)}, "
          f"max |d action| {d_action:.2e}, max |d command| {d_command:.2e}, max |d heatmap| {d_heatmap:.2e}")
    assert all(argmax_same)
    assert d_action < 1e-3 and d_command < 1e-3
    assert d_heatmap < 1e-4


@pytest.mark.parametrize("mode", ["h1", "prior"])
def test_onnx_runtime_matches_torch_in_the_ablation_modes(sim_run, onnx_dir, mode):
    a, b = Controller(mode=mode, seed=1), Controller(mode=mode, runtime="onnx", onnx_dir=onnx_dir, seed=1)
    d = [np.abs(a.step(f).action - b.step(f).action).max() for f in sim_run["frames"][:6]]
    print(f"onnx vs torch, mode {mode}: max |d action| {max(d):.2e}")
    assert max(d) < 1e-3


def test_onnx_plan_graph_is_the_per_network_loop_on_the_same_random_stream(sim_run, torch_steps, onnx_dir):
    """The one-graph plan (the default) and the MPPI loop over one graph per network issue the torch runtime's
    actions and leave the controller's random stream where the torch runtime leaves it."""
    frames = sim_run["frames"][:8]
    graph = Controller(runtime="onnx", onnx_dir=onnx_dir, seed=7)
    loop = Controller(runtime="onnx", onnx_dir=onnx_dir, seed=7, plan_graph=False)
    reference = Controller(seed=7)
    assert graph.describe()["plan_graph"] and not loop.describe()["plan_graph"]
    for frame, want in zip(frames, torch_steps, strict=False):
        a, b = graph.step(frame), loop.step(frame)
        reference.step(frame)
        assert np.abs(a.action - want.action).max() < 1e-5 and np.abs(b.action - want.action).max() < 1e-5
        assert abs(a.plan["pred_value"] - want.plan["pred_value"]) < 1e-4
        assert abs(a.plan["pred_reward"] - want.plan["pred_reward"]) < 1e-4
        assert np.allclose(a.plan["latent"], want.plan["latent"], atol=1e-5)
        assert np.allclose(np.sort(a.plan["elite_returns"]), np.sort(want.plan["elite_returns"]), atol=1e-3)
    assert torch.equal(graph._rng, reference._rng) and torch.equal(loop._rng, reference._rng)
    gumbel = Controller(runtime="onnx", onnx_dir=onnx_dir, seed=7, choice="gumbel")  # no plan graph for this rule
    assert not gumbel.describe()["plan_graph"] and np.isfinite(gumbel.step(frames[0]).action).all()


def test_onnx_networks_match_the_planners_networks(onnx_dir):
    from lecrop_torchrl.planning.snapshot import SnapshotNetworks
    from lecrop_torchrl.world_model.checkpoint import agent_from_checkpoint

    agent = agent_from_checkpoint(AGENT_CHECKPOINT)
    ref = SnapshotNetworks(agent)
    nets = OnnxNetworks(onnx_dir, read_manifest(onnx_dir))
    gen = torch.Generator().manual_seed(0)
    obs = torch.rand(4, agent.obs_dim, generator=gen) * 0.1
    z = ref.encode(obs)
    assert torch.allclose(nets.encode(obs), z, atol=1e-5)
    a = torch.rand(4, 16, agent.action_dim, generator=gen) * 2 - 1
    for zz in (z[:, None], z[:, None].expand(4, 16, -1)):  # shared latent per env, and one per sample
        (zn_ref, r_ref), (zn, r) = ref.step(zz, a), nets.step(zz, a)
        assert torch.allclose(zn, zn_ref, atol=1e-5) and torch.allclose(r, r_ref, atol=1e-4)
    zn = zn_ref
    assert torch.equal(nets.ended(zn), ref.ended(zn)) or (nets.ended(zn) != ref.ended(zn)).float().mean() < 0.02
    assert torch.allclose(nets.policy(zn, sample=False), ref.policy(zn, sample=False), atol=1e-5)
    for fn in ("policy", "q_avg_two"):
        args = (zn,) if fn == "policy" else (zn, a)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(3)
            want = getattr(ref, fn)(*args)
            after_ref = torch.rand(1)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(3)
            got = getattr(nets, fn)(*args)
            after = torch.rand(1)
        assert torch.allclose(got, want, atol=1e-4), fn
        assert torch.equal(after, after_ref), f"{fn}: a different number of random draws"


def test_onnx_backbone_takes_a_batch(sim_run, onnx_dir):
    from lecrop_torchrl.deploy.onnx_runtime import OnnxBackbone
    from lecrop_torchrl.perception.backbone import load_backbone, preprocess_images

    model = load_backbone(BACKBONE_DIR)
    x = preprocess_images(torch.from_numpy(sim_run["frames"][:3]), model.input_size)
    got = OnnxBackbone(onnx_dir, read_manifest(onnx_dir))(x)
    with torch.no_grad():
        want = model(torch.from_numpy(sim_run["frames"][:3]))
    assert got.shape == (3, 3, 56, 80) and torch.allclose(got, want, atol=1e-5)


def test_export_manifest_records_sources_shapes_and_detects_tampering(onnx_dir, tmp_path):
    manifest = json.loads((onnx_dir / "manifest.json").read_text())
    assert manifest["sources"]["agent"]["sha256"] == sha256(AGENT_CHECKPOINT)
    assert manifest["sources"]["backbone"]["sha256"] == sha256(BACKBONE_DIR / "model.pt")
    assert manifest["opset"] == 17 and "commit" in manifest["provenance"]
    files = manifest["files"]
    assert {"backbone", "encoder", "dynamics", "reward", "pi", "termination", "step", "q0", "q4"} <= set(files)
    assert {"plan_full", "plan_h1", "plan_prior"} <= set(files)
    draws = manifest["plans"]["full"]["draws"]  # π's rollout (H draws), then per iteration: samples, π, Q members
    assert draws[3] == ["randn", [1, 240, 3, 2]] and draws[-1] == ["randperm", 5] and len(draws) == 3 + 3 * 3 + 1
    assert files["plan_full"]["inputs"]["normals"] == [3 * 16 * 2 + 3 * (240 * 3 * 2 + 256 * 2)]
    assert files["backbone"]["outputs"]["heatmap"] == ["batch", 3, 56, 80]
    assert files["encoder"]["inputs"]["observation"] == ["batch", 13442]
    import onnx

    for entry in files.values():
        graph = onnx.load(str(onnx_dir / entry["file"])).graph
        assert [i.name for i in graph.input] == list(entry["inputs"])
        assert [o.name for o in graph.output] == list(entry["outputs"])
    broken = tmp_path / "broken"
    shutil.copytree(onnx_dir, broken)
    with open(broken / "q2.onnx", "r+b") as f:
        f.seek(200)
        f.write(b"\x00" * 16)
    with pytest.raises(OnnxError, match="q2.onnx"):
        Controller(runtime="onnx", onnx_dir=broken)
    (broken / "manifest.json").unlink()
    with pytest.raises(OnnxError, match="manifest.json"):
        Controller(runtime="onnx", onnx_dir=broken)


# ------------------------------------------------------------------ ROS 2 bags
def test_replay_of_a_simulated_bag_reads_back_the_controllers_commands(sim_run, torch_steps, tmp_path):
    from conftest import rrd_entities

    bag = write_sim_run(tmp_path / "sim_bag", sim_run["stamps"], sim_run["frames"], sim_run["poses"],
                        sim_run["velocities"], sim_run["commands"])
    frames = list(read_frames(bag, "/camera/image_raw"))
    assert [s for s, _ in frames] == list(sim_run["stamps"])
    assert all(np.array_equal(f, g) for (_, f), g in zip(frames, sim_run["frames"], strict=True))
    odom = [m for _, _, m in read_messages(bag, "/odom")]
    assert np.allclose([o.pose.pose.position.x for o in odom], sim_run["poses"][:, 0])

    n = REPLAYED
    summary = replay_bag(bag, "/camera/image_raw", tmp_path / "replay", Controller(seed=7), max_frames=n)
    assert summary["frames_controlled"] == n
    out = tmp_path / "replay" / "commands"
    twists = list(read_messages(out, CMD_TOPIC))
    assert [t for t, _, _ in twists] == list(sim_run["stamps"][:n])
    read_back = np.array([[m.linear.x, m.angular.z] for _, _, m in twists])
    assert np.array_equal(read_back, np.array([s.command for s in torch_steps[:n]]))  # float64 both ways
    assert np.abs(read_back - sim_run["commands"][:n]).max() < 1e-6  # and the simulator's own commands
    heat = list(read_frames(out, HEATMAP_TOPIC))
    assert len(heat) == n and heat[0][1].shape == (56, 80, 3)
    for (_, img), step in zip(heat, torch_steps[:n], strict=True):  # the heatmap images peak where the heatmaps do
        for c in range(3):
            assert img[..., c].flat[_argmax(step.heatmap)[c]] == 255
    rows, _ = rrd_entities(tmp_path / "replay" / "replay.rrd")
    for entity in ("/camera", "/heatmap/vp", "/action/v", "/action/omega", "/plan/pred_value", "/latency/plan"):
        assert rows.get(entity) == n, (entity, rows)
    assert (tmp_path / "replay" / "commands.png").stat().st_size > 10_000
    with pytest.raises(BagError, match="exists already"):
        replay_bag(bag, "/camera/image_raw", tmp_path / "replay", Controller(mode="prior"))


def test_replay_recipe_on_the_onnx_runtime(sim_run, onnx_dir, tmp_path):
    n = 6
    bag = write_sim_run(tmp_path / "bag", sim_run["stamps"][:n], sim_run["frames"][:n], sim_run["poses"][:n],
                        sim_run["velocities"][:n], sim_run["commands"][:n])
    proc = subprocess.run([sys.executable, "recipes/replay_bag.py", f"bag={bag}", "topic=/camera/image_raw",
                           f"out={tmp_path / 'out'}", "runtime=onnx", f"onnx_dir={onnx_dir}", "seed=7", "threads=1"],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert f"{n} of {n} frames controlled" in proc.stdout
    read_back = np.array([[m.linear.x, m.angular.z] for _, _, m in read_messages(tmp_path / "out" / "commands",
                                                                                  CMD_TOPIC)])
    controller = Controller(runtime="onnx", onnx_dir=onnx_dir, seed=7)
    direct = np.array([controller.step(f).command for f in sim_run["frames"][:n]])
    assert np.array_equal(read_back, direct)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["controller"]["runtime"] == "onnx" and summary["provenance"]["config"]["runtime"] == "onnx"
    proc = subprocess.run([sys.executable, "recipes/replay_bag.py", f"bag={bag}", "topic=/camera/depth",
                           f"out={tmp_path / 'out2'}"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode != 0 and "no topic '/camera/depth'" in proc.stderr


def test_replay_reads_compressed_images_and_keeps_the_control_rate(sim_run, tmp_path):
    n = 10
    stamps = np.arange(n, dtype=np.int64) * 33_333_333 + 1_000_000_000  # a 30 Hz camera
    bag = write_sim_run(tmp_path / "jpeg", stamps, sim_run["frames"][:n], sim_run["poses"][:n],
                        sim_run["velocities"][:n], sim_run["commands"][:n], compressed=True)
    decoded = [f for _, f in read_frames(bag, "/camera/image_raw/compressed")]
    assert np.abs(decoded[0].astype(int) - sim_run["frames"][0]).mean() < 8  # JPEG at quality 90
    summary = replay_bag(bag, "/camera/image_raw/compressed", tmp_path / "out", Controller(mode="prior"),
                         period_s=0.05)
    got = [t for t, _, _ in read_messages(tmp_path / "out" / "commands", CMD_TOPIC)]
    assert summary["frames_read"] == n and got == [int(stamps[i]) for i in (0, 2, 4, 6, 8)]


def test_bag_errors_name_the_bag_topic_and_encoding(sim_run, tmp_path):
    with pytest.raises(BagError, match="does not exist"):
        list(read_frames(tmp_path / "missing", "/camera"))
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "metadata.yaml").write_text("rosbag2_bagfile_information: [")
    with pytest.raises(BagError, match=r"bad is malformed"):
        list(read_frames(bad, "/camera"))
    bag = write_sim_run(tmp_path / "ok", [1, 2], sim_run["frames"][:2], sim_run["poses"][:2],
                        sim_run["velocities"][:2], sim_run["commands"][:2])
    with pytest.raises(BagError, match=r"no topic '/zed/right'.*/camera/image_raw"):
        list(read_frames(bag, "/zed/right"))
    with pytest.raises(BagError, match=r"'/cmd_vel'.*Twist, expected sensor_msgs/msg/Image"):
        list(read_frames(bag, "/cmd_vel"))
    truncated = tmp_path / "truncated"
    shutil.copytree(bag, truncated)
    db = next(truncated.glob("*.db3"))
    db.write_bytes(db.read_bytes()[:4096])
    with pytest.raises(BagError, match="truncated is malformed"):
        list(read_frames(truncated, "/camera/image_raw"))
    with BagWriter(tmp_path / "yuv") as writer:
        t = writer.store.types
        msg = t["sensor_msgs/msg/Image"](header=writer.header(5, "camera"), height=2, width=2, encoding="yuv422",
                                         is_bigendian=0, step=4, data=np.zeros(8, np.uint8))
        writer.write("/camera", "sensor_msgs/msg/Image", 5, msg)
    with pytest.raises(BagError, match=r"'/camera'.*unknown image encoding 'yuv422'"):
        list(read_frames(tmp_path / "yuv", "/camera"))


def test_navigate_records_its_first_run_as_a_bag(tmp_path):
    bag = tmp_path / "run_bag"
    proc = subprocess.run([sys.executable, "recipes/navigate.py", "method=oracle", "runs=1", "scenario=tasks/field_flowering_clean.yaml",
                           "+overrides.row_length=3", f"out={tmp_path}", "plot=false", f"bag={bag}"],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    steps = json.loads((tmp_path / "summary.json").read_text())["runs"][0]["steps"]
    frames = list(read_frames(bag, "/camera/image_raw"))
    cmds = [m for _, _, m in read_messages(bag, "/cmd_vel")]
    odom = [m for _, _, m in read_messages(bag, "/odom")]
    assert len(frames) == len(cmds) == len(odom) == steps > 10  # the bag's run is the run navigate drove
    assert frames[0][1].shape == (224, 320, 3) and frames[0][1].std() > 5
    v = np.array([c.linear.x for c in cmds])
    assert v.min() >= V_RANGE[0] - 1e-6 and v.max() <= V_RANGE[1] + 1e-6
    xs = np.array([o.pose.pose.position.x for o in odom])
    assert xs[-1] - xs[0] > 1.5  # the robot drove down the row


# ------------------------------------------------------------------ the example node
def test_example_node_compiles_and_calls_only_the_controllers_public_api():
    path = ROOT / "examples" / "ros2_node.py"
    py_compile.compile(str(path), doraise=True)
    tree = ast.parse(path.read_text())
    public = {n for n in dir(Controller) if not n.startswith("_")}
    called = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Attribute) \
                and node.value.attr == "controller":
            called.add(node.attr)
    assert {"step", "reset"} <= called, called
    assert called <= public, called - public
    imports = {a.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module == "lecrop_torchrl.deploy"
               for a in n.names}
    assert imports == {"Controller"}


# ------------------------------------------------------------------ bench section
def test_bench_deploy_section_times_each_stage():
    from lecrop_torchrl.bench import deploy as bench

    results = bench.measure({"deploy_frames": 3, "deploy_warmup": 1, "deploy_threads": [1], "deploy_runtimes": ["torch"],
                         "deploy_configs": ["shipped"]})
    (row,) = results["rows"]
    assert (row["config"], row["runtime"], row["threads"]) == ("shipped", "torch", 1)
    assert 0 < row["preprocess"] < row["plan"] and row["backbone"] > 0
    assert row["total_ms"] >= row["plan"] and abs(row["hz"] - 1e3 / row["total_ms"]) < 0.1
    text = bench.table(results)
    assert "shipped  torch" in text and results["cpu"] in text
