"""The shipped RowFollowNet weights: accuracy on frames rendered here, and the env's backbone path."""

import json
import math
import shutil

import numpy as np
import pytest
from conftest import TASKS

from lecrop_torchrl.envs import make_env
from lecrop_torchrl.io import sha256_file
from lecrop_torchrl.paths import BACKBONE_DIR
from lecrop_torchrl.perception.analytic import spatial_entropy
from lecrop_torchrl.perception.backbone import CheckpointError, load_backbone
from lecrop_torchrl.perception.dataset import DataConfig, _render_field, condition_of
from lecrop_torchrl.perception.metrics import keypoint_errors
from lecrop_torchrl.perception.training import predict

MANIFEST = json.loads((BACKBONE_DIR / "manifest.json").read_text())


def test_manifest_describes_the_weights():
    """The manifest's digest and parameter count are those of the file; it never trained on cylinders."""
    weights = BACKBONE_DIR / "model.pt"
    assert weights.stat().st_size < 25e6
    assert MANIFEST["sha256"] == sha256_file(weights)
    assert MANIFEST["parameters"] == sum(p.numel() for p in load_backbone(BACKBONE_DIR).parameters())
    assert MANIFEST["config"]["train_stages"] == ["flowering", "harvested"]
    assert len(MANIFEST["commit"]) == 40


def test_changed_backbone_weights_are_refused(tmp_path):
    shutil.copytree(BACKBONE_DIR, tmp_path / "rowfollownet")
    weights = tmp_path / "rowfollownet" / "model.pt"
    blob = bytearray(weights.read_bytes())
    blob[-100] ^= 0xFF
    weights.write_bytes(bytes(blob))
    with pytest.raises(CheckpointError, match=r"rowfollownet/model\.pt does not match its manifest"):
        load_backbone(weights.parent)


class _Quiet:
    def update(self, n):
        pass


@pytest.mark.slow
@pytest.mark.parametrize("stage", ["flowering", "harvested"])
def test_shipped_weights_on_fresh_frames(stage):
    """Frames from a field the training never saw (a new seed) meet the committed full-row accuracy."""
    cfg = DataConfig(tasks_dir=str(TASKS))
    full_rows = {"random_gaps": {"per_100m": 0.0, "length": [1.0, 2.0]}, "missing_plant_prob": 0.05,
                 "occluders": {"density": 0.0, "size": 0.15}}
    data = _render_field(cfg, make_env, stage, np.random.default_rng(12345), 24, _Quiet(), overrides=full_rows)
    model = load_backbone(BACKBONE_DIR)
    err = keypoint_errors(predict(model, data["images"]), data["keypoints"])
    full = condition_of(data["visibility"], data["occlusion"]) == 0
    committed = MANIFEST["metrics_heldout"][f"{stage}/full"]["kp_err_px_all"]["median"]
    assert full.sum() >= 5
    assert np.median(err[full]) <= 1.5 * committed + 0.5


@pytest.mark.slow
def test_backbone_env_left_channel_diffuse_in_the_gap():
    env = make_env(TASKS / "gap_row_clean.yaml", perception="backbone")
    td = env.rollout(3)
    assert td["observation"].shape == (3, 13442)
    assert "pixels" not in td.keys()  # used for the heatmap, not returned unless asked

    def left_entropy(xs):
        return float(np.mean([spatial_entropy(env.reset(spawn_x=x)["heatmap"].numpy())[1] for x in xs]))

    # measured with the shipped v2 weights: 3.35 in the gap vs 3.21 on the full row (docs/perception.md)
    assert left_entropy([8.5, 10.0, 11.5, 13.0]) > left_entropy([2.0, 3.0, 18.0, 19.0]) + 0.07


def test_training_time_is_recorded_honestly():
    """The recipe trains to a time budget and stops at the first step past it: the recorded time is the run's
    own clock, just past the budget, and the steps are those of the epochs it ran."""
    history, cfg = MANIFEST["history"], MANIFEST["config"]
    budget, seconds = cfg["minutes"] * 60, MANIFEST["training_seconds"]
    assert seconds == history["seconds"]
    assert budget <= seconds <= budget + 3 * seconds / history["steps"]  # at most a few steps past the budget
    per_epoch = MANIFEST["train_frames"] // cfg["batch_size"]
    assert history["epochs"] == len(history["epoch_loss"])
    assert (history["epochs"] - 1) * per_epoch < history["steps"] <= history["epochs"] * per_epoch
    assert all(math.isfinite(x) for x in history["epoch_loss"]) and history["epoch_loss"][-1] < history["epoch_loss"][0]
