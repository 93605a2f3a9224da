"""The training world's dispersion against the field's: pose draws, the comparison's known answers, a world sampled."""

import numpy as np
import pytest

from lecrop_torchrl.evaluation.dispersion import PoseDraw, compare_to_training, summarise, world_dispersion


def test_pose_draws_are_shared_bounded_and_reproducible():
    d = PoseDraw(fields=3, per_field=5, margin=2.0, offset=0.1, heading_deg=8.0, seed=4)
    a, b = d.poses(25.0), d.poses(74.6)
    assert a.shape == (3, 5, 3)
    # the same fractions along every row, the same lateral and heading draws
    np.testing.assert_allclose((a[..., 0] - 2.0) / 21.0, (b[..., 0] - 2.0) / 70.6)
    np.testing.assert_array_equal(a[..., 1:], b[..., 1:])
    assert (a[..., 0] >= 2.0).all() and (a[..., 0] <= 23.0).all()
    assert np.abs(a[..., 1]).max() <= 0.1 and np.degrees(np.abs(a[..., 2])).max() <= 8.0
    np.testing.assert_array_equal(a, PoseDraw(fields=3, per_field=5, seed=4).poses(25.0))


def test_comparison_knows_more_less_and_the_same():
    rng = np.random.default_rng(0)
    field = rng.normal([3.6, 3.2, 3.2], 0.05, (200, 3))
    more = compare_to_training(field + [0.3, 0.3, 0.3], field)
    less = compare_to_training(field - [0.0, 0.3, 0.0], field)
    same = compare_to_training(rng.normal([3.6, 3.2, 3.2], 0.05, (200, 3)), field)
    assert all(v["at_least_as_dispersed"] and v["p_greater_one_sided"] < 1e-6 for v in more.values())
    assert less["left_row"]["mean_diff"] == pytest.approx(-0.3, abs=1e-9)
    assert not less["left_row"]["at_least_as_dispersed"] and less["left_row"]["p_greater_one_sided"] > 0.99
    assert less["vanishing_point"]["at_least_as_dispersed"]
    assert all(v["at_least_as_dispersed"] for v in same.values())  # no difference found: not less dispersed
    s = summarise(field)
    assert s["left_row"]["p10"] < s["left_row"]["p50"] < s["left_row"]["p90"] and s["left_row"]["frames"] == 200


@pytest.mark.slow
def test_a_world_sampled_twice_gives_the_same_entropies_and_a_gap_widens_the_left_row():
    from conftest import ROOT

    draw = PoseDraw(fields=1, per_field=3, margin=8.0, offset=0.0, heading_deg=0.0, seed=1)  # inside the gap
    gap = world_dispersion(ROOT / "tasks/gap_row_clean.yaml", perception="analytic", draw=draw)
    again = world_dispersion(ROOT / "tasks/gap_row_clean.yaml", perception="analytic", draw=draw)
    np.testing.assert_array_equal(gap, again)
    assert gap.shape == (3, 3) and np.isfinite(gap).all()
    whole = world_dispersion(ROOT / "tasks/field_flowering_clean.yaml", perception="analytic", draw=draw)
    # the analytic surrogate spreads a row's channel where the row is not seen
    assert gap[:, 1].mean() > whole[:, 1].mean() + 0.1
