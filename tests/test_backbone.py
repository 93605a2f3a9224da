"""RowFollowNet: label geometry, output shape/normalisation, checkpoints and their errors, the env path."""

import numpy as np
import pytest
import torch

from lecrop_torchrl.geometry.keypoints import keypoints_from_pose
from lecrop_torchrl.perception.analytic import HEATMAP_SHAPE, heatmap_argmax
from lecrop_torchrl.perception.backbone import CheckpointError, RowFollowNet, load_backbone, save_backbone
from lecrop_torchrl.perception.training import augment, spatial_cross_entropy, target_heatmaps


def test_targets_peak_at_the_keypoints():
    kp = torch.tensor(keypoints_from_pose(0.05, 0.1, 0.75), dtype=torch.float32)[None]
    t = target_heatmaps(kp, sigma=1.5)
    assert t.shape == (1, *HEATMAP_SHAPE)
    assert torch.allclose(t.sum((-2, -1)), torch.ones(1, 3))
    # argmax within one heatmap pixel of the keypoint (clipped to the grid for the bottom-edge intercepts)
    true = np.clip(kp.numpy()[0] / 4, 0.5, [79.5, 55.5])
    assert np.abs(heatmap_argmax(t.numpy())[0] / 4 - true).max() <= 1.0


def test_flip_mirrors_u_and_swaps_rows():
    gen = torch.Generator().manual_seed(0)
    img = torch.zeros(64, 112, 160, 3, dtype=torch.uint8)
    img[:, :, :10] = 255  # a bright strip on the left
    kp = torch.tensor(keypoints_from_pose(0.1, 0.0, 0.75), dtype=torch.float32).expand(64, 3, 2).clone()
    x, kp2 = augment(img, kp, gen)
    flipped = x[:, :, -5:].mean((1, 2, 3)) > x[:, :, :5].mean((1, 2, 3))
    assert 10 < flipped.sum() < 54
    assert torch.allclose(kp2[flipped, 1, 0], 320 - kp[flipped, 2, 0])  # new left = mirrored old right
    assert torch.allclose(kp2[~flipped], kp[~flipped])


def test_output_is_one_distribution_per_channel():
    model = RowFollowNet(width=8, head=8).eval()
    with torch.no_grad():
        h = model(torch.randint(0, 255, (2, 224, 320, 3), dtype=torch.uint8))
    assert h.shape == (2, *HEATMAP_SHAPE)
    assert torch.allclose(h.sum((-2, -1)), torch.ones(2, 3), atol=1e-5)
    assert (h >= 0).all()


def test_loss_falls_on_a_fixed_batch():
    torch.manual_seed(0)
    model = RowFollowNet(width=8, head=8)
    x = torch.rand(4, 3, 112, 160)
    t = target_heatmaps(torch.tensor(keypoints_from_pose(0, 0, 0.75), dtype=torch.float32).expand(4, 3, 2), 1.5)
    opt = torch.optim.Adam(model.parameters(), 3e-3)
    losses = []
    for _ in range(30):
        loss = spatial_cross_entropy(model.logits(x), t)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < 0.7 * losses[0]


def test_checkpoint_round_trip_and_clear_errors(tmp_path):
    model = RowFollowNet(width=8, head=8).eval()
    save_backbone(model, tmp_path / "ck", {"note": "test"})
    loaded = load_backbone(tmp_path / "ck")
    x = torch.randint(0, 255, (1, 224, 320, 3), dtype=torch.uint8)
    with torch.no_grad():
        assert torch.equal(model(x), loaded(x))
    with pytest.raises(CheckpointError, match=str(tmp_path / "missing")):
        load_backbone(tmp_path / "missing")
    bad = tmp_path / "bad" / "model.pt"
    bad.parent.mkdir()
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="corrupt"):
        load_backbone(bad)


def test_backbone_data_is_deterministic_per_seed(tmp_path):
    """make_backbone_data: the same seed renders the same frames and labels, another seed other ones."""
    from conftest import TASKS

    from lecrop_torchrl.envs import make_env
    from lecrop_torchrl.perception.dataset import DataConfig, load_split, render_dataset

    def render(name, seed):
        cfg = DataConfig(out=str(tmp_path / name), seed=seed, frames={"flowering": 6, "cylinders": 3},
                         frames_per_field=3, tasks_dir=str(TASKS))
        render_dataset(cfg, make_env)
        return {split: load_split(cfg.out, split) for split in ("train", "heldout")}

    a, b, c = render("a", 0), render("b", 0), render("c", 1)
    for split in ("train", "heldout"):
        for key in ("images", "keypoints", "visibility", "occlusion"):
            assert np.array_equal(a[split][key], b[split][key]), (split, key)
    assert not np.array_equal(a["heldout"]["keypoints"], c["heldout"]["keypoints"])


def test_fields_of_other_row_spacings_move_the_row_keypoints():
    """A row-spacing range draws each field's spacing from it, last, so the other drawn variations stay those of a
    single-spacing config; wider rows put the labelled row keypoints further out at the bottom of the image."""
    from conftest import TASKS

    from lecrop_torchrl.envs import make_env
    from lecrop_torchrl.perception.dataset import _field_overrides

    one = _field_overrides("flowering", np.random.default_rng(3), True)
    drawn = [_field_overrides("flowering", np.random.default_rng(s), True, (0.6, 0.95)) for s in range(3, 40)]
    assert "row_spacing" not in one and {k: v for k, v in drawn[0].items() if k != "row_spacing"} == one
    spacings = np.array([d["row_spacing"] for d in drawn])
    assert spacings.min() >= 0.6 and spacings.max() <= 0.95 and spacings.std() > 0.05

    def row_keypoints_u(spacing):
        env = make_env(TASKS / "field_flowering_clean.yaml", perception="none", max_steps=None, row_spacing=spacing)
        kp = env.reset(spawn_x=10.0)["info", "keypoints"].numpy()  # [VP, left, right] (u, v) in the image
        return kp[1, 0], kp[2, 0]

    (l_narrow, r_narrow), (l_wide, r_wide) = row_keypoints_u(0.6), row_keypoints_u(0.95)
    assert l_wide < l_narrow and r_wide > r_narrow  # the rows' intercepts spread apart
