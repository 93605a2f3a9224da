"""Scenario schema: the shipped files load, malformed files are rejected naming the field, any path works."""

import copy
import dataclasses

import pytest
import yaml
from conftest import ROOT, SCENARIOS, TASKS
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lecrop_torchrl.envs import ScenarioError, load_scenario, make_env, scenario_from_dict


@pytest.mark.parametrize("name", SCENARIOS)
def test_shipped_scenarios_load(name):
    s = load_scenario(TASKS / f"{name}.yaml")
    assert s.name == name
    assert abs(sum(s.colors.values()) - 1) < 1e-9


def test_gap_row_matches_the_paper():
    s = load_scenario(TASKS / "gap_row_clean.yaml")
    (gap,) = s.gaps
    assert gap.row == s.start_lane + 1  # the left row of the start lane
    assert (gap.start, gap.end) == (6.1, 14.8)
    assert s.row_spacing == 0.75
    field = load_scenario(TASKS / "field_flowering_clean.yaml")
    assert field.row_length == 74.6
    assert len(set(field.lanes)) == 3  # left border, centre, right border


BASE = yaml.safe_load((TASKS / "gap_row_clean.yaml").read_text())

MALFORMED = [
    ({"colour": 1}, "colour"),  # unknown field
    ({"row_length": "long"}, "row_length"),  # wrong type
    ({"row_spacing": 5.0}, "row_spacing"),  # out of range
    ({"colors": {"green": 0.5, "red": 0.1, "blue": 0.1}}, "colors"),  # probabilities do not sum to 1
    ({"gaps": [{"row": "left", "start": 6.1, "end": 40.0}]}, "gaps[0].end"),  # gap beyond the row
    ({"gaps": [{"row": "left", "start": 9.0, "end": 3.0}]}, "gaps[0]"),  # start after end
    ({"gaps": [{"row": "middle", "start": 1.0, "end": 2.0}]}, "gaps[0].row"),  # bad row name
    ({"stage": "winter"}, "stage"),  # unknown stage
    ({"plant_radius": [0.05, 0.01]}, "plant_radius"),  # min > max
    ({"occluders": {"density": 0.1, "colour": 2}}, "occluders.colour"),  # unknown nested field
    ({"start": {"lane": 17}}, "start.lane"),  # lane outside the field
    ({"missing_plant_prob": -0.1}, "missing_plant_prob"),  # negative probability
    ({"randomize": "yes"}, "randomize"),  # not a bool
    ({"random_gaps": {"per_100m": 4.0, "both_rows": 1.5}}, "random_gaps.both_rows"),  # not a probability
    ({"random_gaps": {"per_100m": 4.0, "opposite_missing": [0.5, 1.2]}}, "random_gaps.opposite_missing"),
    ({"degraded": [{"row": "right", "missing_plant_prob": 0.5, "start": 9.0, "end": 30.0}]}, "degraded[0]"),
    ({"backbone": "checkpoints/no_such_backbone"}, "backbone"),  # weights that do not exist
]


@pytest.mark.parametrize(("change", "field"), MALFORMED, ids=[m[1] for m in MALFORMED])
def test_malformed_scenarios_name_the_field(tmp_path, change, field):
    raw = copy.deepcopy(BASE)
    raw.update(change)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert str(path) in str(err.value)
    assert f"'{field}'" in str(err.value)


def test_missing_required_field_and_files(tmp_path):
    raw = copy.deepcopy(BASE)
    del raw["name"]
    with pytest.raises(ScenarioError, match="'name': required"):
        scenario_from_dict(raw)
    with pytest.raises(ScenarioError, match="not found"):
        load_scenario(tmp_path / "nope.yaml")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(ScenarioError, match="mapping"):
        load_scenario(tmp_path / "list.yaml")


def test_user_scenario_from_any_path(tmp_path):
    raw = copy.deepcopy(BASE)
    raw.update(name="mine", row_length=8.0, gaps=[{"row": "right", "start": 2.0, "end": 4.0}], degraded=[])
    path = tmp_path / "sub" / "mine.yaml"
    path.parent.mkdir()
    path.write_text(yaml.safe_dump(raw))
    env = make_env(path, perception="analytic")
    td = env.rollout(5)
    assert td["observation"].shape == (5, 13442)


@st.composite
def valid_scenarios(draw):
    spacing = draw(st.floats(0.5, 1.2))
    length = draw(st.floats(3.0, 12.0))
    num_rows = draw(st.integers(2, 6))
    g = draw(st.floats(0.0, 0.8))
    r = draw(st.floats(0.0, 1.0 - g))
    start = draw(st.floats(0.0, length - 1.0))
    return {
        "name": "generated", "stage": draw(st.sampled_from(["cylinders", "flowering", "harvested"])),
        "row_spacing": spacing, "row_length": length, "num_rows": num_rows,
        "plant_spacing": draw(st.floats(0.1, 0.6)), "plant_spacing_jitter": 0.0,
        "lateral_jitter": draw(st.floats(0.0, 0.1)),
        "plant_radius": [0.01, draw(st.floats(0.01, spacing / 5))], "plant_height": [0.3, 2.0],
        "colors": {"green": g, "red": r, "blue": 1.0 - g - r},
        "missing_plant_prob": draw(st.floats(0.0, 0.9)),
        "gaps": [{"row": draw(st.sampled_from(["left", "right"])), "start": start,
                  "end": draw(st.floats(start + 0.1, length))}],
        "occluders": {"density": draw(st.floats(0.0, 1.0)), "size": 0.1},
        "terrain": {"roughness": draw(st.floats(0.0, 0.02)), "bump_height": draw(st.floats(0.0, 0.05))},
        "start": {"lane": draw(st.sampled_from(["left_border", "center", "right_border"])),
                  "offset": draw(st.floats(-0.1, 0.1)), "heading": draw(st.floats(-10, 10))},
        "randomize": draw(st.booleans()), "seed": draw(st.integers(0, 1000)),
    }


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(valid_scenarios())
def test_valid_scenarios_build_and_step(raw):
    env = make_env(scenario_from_dict(raw), perception="analytic")
    td = env.rollout(3, break_when_any_done=False)
    assert td["observation"].shape == (3, 13442)
    assert ((td["next", "reward"] > 0) & (td["next", "reward"] <= 1)).all()


def test_random_gaps_on_both_rows_of_a_lane():
    """``random_gaps.both_rows``: that share of random gaps also clears the next row over the same stretch;
    at 0 (the default) the field is the one drawn without the key (same random stream)."""
    import numpy as np

    from lecrop_torchrl.envs.field import generate_field

    base = load_scenario(TASKS / "train_cylinders.yaml", random_gaps={"per_100m": 10.0, "length": [1.0, 6.0]})
    rows = range(base.num_rows)
    field = generate_field(base, np.random.default_rng(0), rows)
    same = generate_field(load_scenario(TASKS / "train_cylinders.yaml", random_gaps={
        "per_100m": 10.0, "length": [1.0, 6.0], "both_rows": 0.0}), np.random.default_rng(0), rows)
    assert field.gaps == same.gaps and np.array_equal(field.x, same.x)
    paired = generate_field(load_scenario(TASKS / "train_cylinders.yaml", random_gaps={
        "per_100m": 10.0, "length": [1.0, 6.0], "both_rows": 1.0}), np.random.default_rng(0), rows)
    drawn = [g for g in paired.gaps if not any(g[0] == h[0] + 1 and g[1:] == h[1:] for h in paired.gaps)]
    assert drawn  # the gaps drawn on their own row
    for row, x0, x1 in drawn:
        if row + 1 in rows:
            assert (row + 1, x0, x1) in paired.gaps
            assert not paired.plants_present(row + 1, x0 + 0.05, x1 - 0.05)


def test_random_gaps_thin_the_row_across_a_neighbouring_lane():
    """``random_gaps.opposite_thinned``: that share of the one-row gaps thins a neighbouring row over the same
    stretch (a one-sided gap with a sparse opposite row, as gap_row's); at 0 the field is the one drawn without it."""
    import numpy as np

    from lecrop_torchrl.envs.field import generate_field

    gaps = {"per_100m": 10.0, "length": [3.0, 6.0]}
    base = generate_field(load_scenario(TASKS / "train_cylinders.yaml", random_gaps=gaps),
                          np.random.default_rng(0), range(4))
    same = generate_field(load_scenario(TASKS / "train_cylinders.yaml", random_gaps={**gaps, "opposite_thinned": 0.0}),
                          np.random.default_rng(0), range(4))
    assert base.gaps == same.gaps and np.array_equal(base.x, same.x)
    scenario = load_scenario(TASKS / "train_cylinders.yaml", missing_plant_prob=0.0, random_gaps={
        **gaps, "opposite_thinned": 1.0, "opposite_missing": [0.95, 0.95]})
    field = generate_field(scenario, np.random.default_rng(3), range(8))
    # beside every inner gap one neighbouring row is sparse over it: few plants left where a full row has
    # length / spacing; without the key, both neighbours are full there
    checked = 0
    for f, sparse in ((field, True), (generate_field(load_scenario(
            TASKS / "train_cylinders.yaml", missing_plant_prob=0.0, random_gaps=gaps), np.random.default_rng(3),
            range(8)), False)):
        for row, x0, x1 in f.gaps:
            if not (0 < row < 7) or (not sparse and any(
                    r in (row - 1, row + 1) and a < x1 and b > x0 for r, a, b in f.gaps)):
                continue  # an outer row has one neighbour; without the key, a gap beside another says nothing
            full = (x1 - x0) / scenario.plant_spacing
            beside = min(f.plants_present(row - 1, x0, x1), f.plants_present(row + 1, x0, x1))
            assert (beside <= 0.3 * full) == sparse, (row, x0, x1, beside, full)
            checked += sparse
    assert checked >= 2


def test_degraded_stretch_thins_only_its_span():
    """``degraded[].start/end``: the row is thinned between them only; without them, along its whole length
    (the same field as before the keys existed: one uniform draw per plant either way)."""
    import numpy as np

    from lecrop_torchrl.envs.field import generate_field

    def plants(degraded):
        s = load_scenario(TASKS / "gap_row_clean.yaml", degraded=degraded, missing_plant_prob=0.0)
        f = generate_field(s, np.random.default_rng(0), range(s.num_rows))
        right = f.x[f.row == s.start_lane]
        return right, np.histogram(right, bins=[0.0, 6.1, 14.8, 22.0])[0]

    full, n_full = plants([])
    whole, n_whole = plants([{"row": "right", "missing_plant_prob": 0.9, "end": None}])
    part, n_part = plants([{"row": "right", "missing_plant_prob": 0.9, "start": 6.1, "end": 14.8}])
    assert (n_whole < 0.25 * n_full).all()  # thinned everywhere
    assert n_part[1] < 0.25 * n_full[1]  # thinned inside the stretch ...
    assert n_part[0] == n_full[0] and n_part[2] == n_full[2]  # ... and untouched outside it
    assert set(part) <= set(full)


def test_clean_worlds_are_driven_with_the_clean_backbone():
    """The plain worlds kept for regression name the backbone trained on them; backbone perception and the
    run cache's weight list both follow the world's choice, and an explicit backbone still wins."""
    import torch

    from lecrop_torchrl.evaluation.experiments import job_weights, jobs_for
    from lecrop_torchrl.paths import BACKBONE_DIR, ROOT
    from lecrop_torchrl.perception.backbone import BackboneHeatmap, load_backbone

    clean = ROOT / "checkpoints" / "rowfollownet_clean"
    for name in ("field_flowering", "field_harvested", "gap_row", "gap_row_harvested"):
        plain, calibrated = load_scenario(TASKS / f"{name}_clean.yaml"), load_scenario(TASKS / f"{name}.yaml")
        assert plain.backbone == "checkpoints/rowfollownet_clean" and calibrated.backbone is None
    env = make_env(TASKS / "gap_row_clean.yaml", perception="backbone", max_steps=5)
    (model,) = [t.model for t in env.transform if isinstance(t, BackboneHeatmap)]
    want = load_backbone(clean).state_dict()
    assert all(torch.equal(v, want[k]) for k, v in model.state_dict().items())
    assert not all(torch.equal(v, load_backbone(BACKBONE_DIR).state_dict()[k]) for k, v in want.items())
    (job,) = [j for j in jobs_for("gap", root=str(ROOT), runs=1, seed=0, methods=["cfpp"])]
    assert all(f.parent == BACKBONE_DIR for f in job_weights(job))
    clean_job = dataclasses.replace(job, scenario=str(TASKS / "gap_row_clean.yaml"))
    assert [f.parent for f in job_weights(clean_job)] == [clean]
    explicit = dataclasses.replace(clean_job, backbone=str(BACKBONE_DIR))
    assert [f.parent for f in job_weights(explicit)] == [BACKBONE_DIR]


def test_the_task_files_hold_the_calibrated_level_over_the_plain_worlds():
    """Each calibrated task file is its plain world (``*_clean.yaml``) with the calibration's level applied as the
    calibration drove it (``recipes/config/calibrate_field_full.yaml``: the common overrides, then the protocol's
    own), so that what the baselines were calibrated on is what every evaluation drives."""
    import dataclasses

    config = lambda name: yaml.safe_load((ROOT / f"recipes/config/{name}.yaml").read_text())["levels"][0]  # noqa: E731
    # the gap row's level from the full calibration; the field rows' from the field protocols driven after it
    for protocol, names, source in (("field", ["field_flowering"], "calibrate_field_full_field"),
                                    ("harvested", ["field_harvested"], "calibrate_field_full_field"),
                                    ("gap", ["gap_row", "gap_row_harvested"], "calibrate_field_full")):
        level = config(source)
        for name in names:
            calibrated = load_scenario(TASKS / f"{name}.yaml")
            driven = load_scenario(TASKS / f"{name}_clean.yaml", **{**level["overrides"],
                                                                   **level["experiment_overrides"][protocol]})
            assert calibrated.canopy["closure"] > 0
            assert dataclasses.replace(driven, name=calibrated.name, backbone=None, source=calibrated.source) == calibrated, name
