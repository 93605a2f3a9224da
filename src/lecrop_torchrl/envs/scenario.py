"""Scenario files (``tasks/*.yaml``): a stable, validated schema for crop-row worlds.

A scenario describes the field (rows, plants, gaps, occluders, terrain) and where the robot starts. Every
distance is in metres along the row, measured from the row's start end; headings are in degrees. Loading
validates everything and fails with one :class:`ScenarioError` that names the file and the field.

Field realism (all optional; absent, each keeps the plain world of regular rows, flat light and bare ground):

* ``canopy``: leaves of both rows reaching into the lane. ``closure`` (0-1.5): how far a leaf reaches as a
  fraction of half the row spacing (1: the two rows' leaves meet over the lane centre; 0: no canopy);
  ``leaves_per_plant`` (1-8), ``height`` [min, max] m where they grow on the stalk (the camera is at 0.5 m),
  ``width`` m, ``droop_deg``. Leaves are seen by the camera and the LiDAR and are soft: brushing one is no
  collision. In the harvested look they are dry, shorter and droop more. ``lens_drag`` [min, max] m (0-0.6;
  absent or 0: off): a leaf the camera runs into bends over the lens and stays across it for a drag drawn per
  leaf from this range (metres the camera travels on), sliding over the view as it slips off
  (:mod:`~lecrop_torchrl.envs.lens`); how often that happens follows from the canopy's geometry.
* ``planting``: ``drift_amplitude`` m (0-0.3) and ``drift_wavelength`` m (5-500): the rows wander sideways
  together, as a planter drifts (ground truth offset and heading are measured from the local centre line);
  ``lean_deg`` (0-25): stalks lean by up to this angle; ``lodged_prob`` (0-0.3): stalks lodged into the lane
  (leaning 15-25 deg across it); ``double_prob`` (0-0.5): a second plant 3-6 cm beside one; ``missing_cluster``
  (1-20): mean run length in plants of missing plants (``missing_plant_prob`` stays the overall share).
* ``ground_cover``: ``weeds_per_m2`` (0-20) of ``weed_height`` [min, max] m and ``residue_per_m2`` (0-20)
  pieces of crop residue in the lanes: clutter for the camera and the LiDAR, no obstacle to the wheels.
* ``terrain`` also takes ``furrow_depth`` (0-0.1 m: rows on ridges, lanes in furrows), ``rut_depth``
  (0-0.08 m: two wheel ruts along each lane, at the robot's track, so they take both wheels at once) and a tractor's
  tyre track along each lane: ``track_depth`` (0-0.1 m; 0: none), ``track_width`` (0.2-0.8 m at half depth),
  ``track_offset`` (0-0.35 m: its centre from the lane centre line, towards the lane's left or right row, drawn per
  lane), ``track_wander`` (0-0.2 m) over ``track_wavelength`` (2-500 m): how it meanders about that. A track
  beside the lane centre takes one of the robot's wheels (track 0.26 m) and not the other, so the robot rolls
  while it drives along it, and the camera with it.
* ``light``: ``ambient``, ``diffuse`` (the headlight, 0-1), ``sun`` (directional, 0-1.5) from
  ``sun_elevation_deg`` / ``sun_azimuth_deg``; ``flecks_per_m2`` (0-10): sun flecks through the canopy, bright
  patches on the ground the camera sees (not matter: the LiDAR does not); ``gap_sun_per_m2`` (0-40): sunlit
  patches where a gap opens the canopy (over each gap's length, one row spacing wide, centred on the missing row;
  light, as the flecks); ``exposure_target`` (0: fixed exposure; 0.1-0.9: an auto-exposing camera that scales each
  frame towards this mean brightness).

Perception: ``backbone`` (optional): the RowFollowNet weights (a folder, relative to the repository root) that
backbone perception uses in this world when the caller names none (absent: the shipped
``checkpoints/rowfollownet``). The plain worlds kept for regression (``tasks/*_clean.yaml``) name the backbone
trained on them.

Random gaps (``random_gaps``, training worlds): ``per_100m`` (0-20) gaps per row and 100 m, of ``length`` [min,
max] m; ``both_rows`` (0-1): the share of them that also clear the next row (a lane with no row on either side);
``opposite_thinned`` (0-1): the share of the others whose row across one of the two neighbouring lanes is thinned
over the same stretch, to a missing probability drawn from ``opposite_missing`` [min, max] (0-0.95), as the row
opposite the paper's gap. Both default to 0, which keeps the field drawn without them.

Lanes and rows: rows are numbered ``0 .. num_rows-1`` from right to left (world ``+y`` is left when driving
along ``+x``). Lane ``j`` lies between row ``j`` (its right row) and row ``j+1`` (its left row). ``left`` and
``right`` in ``gaps``/``degraded`` refer to the rows of the *start lane* seen in the forward direction.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from lecrop_torchrl.paths import ROOT

STAGES = ("cylinders", "flowering", "harvested")
LANE_NAMES = ("left_border", "center", "right_border")


class ScenarioError(ValueError):
    """A scenario file or dictionary is malformed; the message names the source and the field."""


@dataclasses.dataclass(frozen=True)
class Gap:
    """No plants on ``row`` between ``start`` and ``end`` (metres from the row start)."""

    row: int
    start: float
    end: float


@dataclasses.dataclass(frozen=True)
class Degraded:
    """A row with its own (higher) missing-plant probability between ``start`` and ``end`` (metres)."""

    row: int
    missing_plant_prob: float
    start: float
    end: float


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A validated scenario. Build one with :func:`load_scenario` or :func:`scenario_from_dict`."""

    name: str
    stage: str
    row_spacing: float
    row_length: float
    num_rows: int
    plant_spacing: float
    plant_spacing_jitter: float
    lateral_jitter: float
    plant_radius: tuple[float, float]
    plant_height: tuple[float, float]
    colors: dict[str, float]
    missing_plant_prob: float
    gaps: tuple[Gap, ...]
    degraded: tuple[Degraded, ...]
    random_gaps: dict[str, Any]  # per_100m (Poisson rate per row), length [min, max] m, both_rows (share of
    # them that also clear row + 1 over the same stretch: lanes with no row on either side), opposite_thinned
    # (share of the others whose row across one neighbouring lane is thinned over the same stretch, to a missing
    # probability drawn from opposite_missing [min, max]: a one-sided gap as gap_row's)
    occluders: dict[str, float]
    terrain: dict[str, float]
    canopy: dict[str, Any]
    planting: dict[str, float]
    ground_cover: dict[str, Any]
    light: dict[str, Any]
    start: dict[str, Any]
    lanes: tuple[int, ...]
    randomize: bool
    seed: int
    backbone: str | None = None  # RowFollowNet folder (repository-relative) for backbone perception by default
    source: str = "<dict>"

    @property
    def start_lane(self) -> int:
        """Index of the lane the robot starts in (the first of :attr:`lanes`)."""
        return self.lanes[0]

    def lane_center(self, lane: int) -> float:
        """World ``y`` of the centre line of ``lane``."""
        return (lane + 0.5) * self.row_spacing

    def row_y(self, row: int) -> float:
        """World ``y`` of the nominal line of ``row``."""
        return row * self.row_spacing

    def replace(self, **changes: Any) -> Scenario:
        """A copy with top-level fields changed (validated again)."""
        raw = dataclasses.asdict(self)
        raw.update(changes)
        return scenario_from_dict(_to_raw(raw), source=self.source)


# --- schema -------------------------------------------------------------------------------------------------
# field -> (kind, default). A default of _REQUIRED means the field must be given.
_REQUIRED = object()
_SCHEMA: dict[str, tuple[str, Any]] = {
    "name": ("str", _REQUIRED),
    "stage": ("str", _REQUIRED),
    "row_spacing": ("float", 0.75),
    "row_length": ("float", _REQUIRED),
    "num_rows": ("int", 4),
    "plant_spacing": ("float", 0.2),
    "plant_spacing_jitter": ("float", 0.03),
    "lateral_jitter": ("float", 0.02),
    "plant_radius": ("range", [0.02, 0.03]),
    "plant_height": ("range", [1.5, 2.2]),
    "colors": ("colors", {"green": 0.8, "red": 0.1, "blue": 0.1}),
    "missing_plant_prob": ("float", 0.0),
    "gaps": ("gaps", []),
    "degraded": ("degraded", []),
    # {}: the field's check_* fills in its own per-key defaults (one place for them)
    "random_gaps": ("random_gaps", {}),
    "occluders": ("occluders", {}),
    "terrain": ("terrain", {}),
    "canopy": ("canopy", {}),
    "planting": ("planting", {}),
    "ground_cover": ("ground_cover", {}),
    "light": ("light", {}),
    "start": ("start", {}),
    "randomize": ("bool", False),
    "seed": ("int", 0),
    "backbone": ("backbone", None),
}

_RANGES: dict[str, tuple[float, float]] = {
    "row_spacing": (0.4, 2.0),
    "row_length": (2.0, 500.0),
    "num_rows": (2, 16),
    "plant_spacing": (0.05, 2.0),
    "plant_spacing_jitter": (0.0, 0.5),
    "lateral_jitter": (0.0, 0.2),
    "missing_plant_prob": (0.0, 0.95),
    "seed": (0, 2**31 - 1),
}


def load_scenario(path: str | Path, **overrides: Any) -> Scenario:
    """Read and validate a scenario YAML file; ``overrides`` replace top-level fields before validation."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"{path}: scenario file not found")
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise ScenarioError(f"{path}: not valid YAML ({err})") from None
    if not isinstance(raw, Mapping):
        raise ScenarioError(f"{path}: the top level must be a mapping of fields, got {type(raw).__name__}")
    raw = dict(raw)
    raw.update(overrides)
    return scenario_from_dict(raw, source=str(path))


def scenario_from_dict(raw: Mapping[str, Any], source: str = "<dict>") -> Scenario:
    """Validate a scenario given as a dictionary (the YAML's content)."""
    v = _Validator(source)
    unknown = sorted(set(raw) - set(_SCHEMA))
    if unknown:
        v.fail(unknown[0], f"unknown field (allowed: {', '.join(_SCHEMA)})")
    values: dict[str, Any] = {}
    for field, (kind, default) in _SCHEMA.items():
        if field not in raw:
            if default is _REQUIRED:
                v.fail(field, "required field is missing")
            value = copy.deepcopy(default)
        else:
            value = raw[field]
        values[field] = getattr(v, f"check_{kind}")(field, value)
    for field, (lo, hi) in _RANGES.items():
        v.in_range(field, values[field], lo, hi)
    if values["stage"] not in STAGES:
        v.fail("stage", f"must be one of {STAGES}, got {values['stage']!r}")
    if values["plant_spacing_jitter"] >= values["plant_spacing"] / 2:
        v.fail("plant_spacing_jitter", "must be below half of plant_spacing")
    if values["lateral_jitter"] >= values["row_spacing"] / 4:
        v.fail("lateral_jitter", "must be below a quarter of row_spacing")
    if values["plant_radius"][1] >= values["row_spacing"] / 4:
        v.fail("plant_radius", "maximum radius must be below a quarter of row_spacing")

    n_lanes = values["num_rows"] - 1
    start = values["start"]
    lanes = tuple(v.lane_index("start.lane", lane, n_lanes) for lane in start["lane"])
    if abs(start["offset"][1]) >= values["row_spacing"] / 2 or abs(start["offset"][0]) >= values["row_spacing"] / 2:
        v.fail("start.offset", "must stay inside the lane (|offset| < row_spacing / 2)")
    lane0 = lanes[0]
    gaps = tuple(
        Gap(v.row_index(f"gaps[{i}].row", g["row"], lane0, values["num_rows"]), g["start"], g["end"])
        for i, g in enumerate(values["gaps"])
    )
    for i, gap in enumerate(gaps):
        if gap.end > values["row_length"]:
            v.fail(f"gaps[{i}].end", f"gap ends at {gap.end} m, beyond row_length {values['row_length']} m")
    degraded = []
    for i, d in enumerate(values["degraded"]):
        end = values["row_length"] if d["end"] is None else d["end"]
        if not d["start"] < end <= values["row_length"]:
            v.fail(f"degraded[{i}]", f"needs start < end <= row_length {values['row_length']} m, "
                   f"got start={d['start']} end={end}")
        row = v.row_index(f"degraded[{i}].row", d["row"], lane0, values["num_rows"])
        degraded.append(Degraded(row, d["missing_plant_prob"], d["start"], end))
    degraded = tuple(degraded)
    values.update(gaps=gaps, degraded=degraded, lanes=lanes, source=source)
    values["start"] = {k: val for k, val in start.items() if k != "lane"}
    return Scenario(**values)


class _Validator:
    """Type checks for each field kind; every failure raises one ScenarioError naming source and field."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, field: str, why: str):
        raise ScenarioError(f"{self.source}: field '{field}': {why}")

    def check_str(self, field, value):
        if not isinstance(value, str) or not value:
            self.fail(field, f"must be a non-empty string, got {value!r}")
        return value

    def check_backbone(self, field, value):
        if value is None:
            return None
        value = self.check_str(field, value)
        if Path(value).is_absolute() or not (ROOT / value).is_dir():
            self.fail(field, f"must name a RowFollowNet folder relative to the repository root ({ROOT}), "
                      f"got {value!r}")
        return value

    def check_bool(self, field, value):
        if not isinstance(value, bool):
            self.fail(field, f"must be true or false, got {value!r}")
        return value

    def check_int(self, field, value):
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(field, f"must be an integer, got {value!r}")
        return value

    def check_float(self, field, value):
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            self.fail(field, f"must be a finite number, got {value!r}")
        return float(value)

    def in_range(self, field, value, lo, hi):
        if not lo <= value <= hi:
            self.fail(field, f"must be in [{lo}, {hi}], got {value}")

    def check_range(self, field, value, lo=0.0, hi=math.inf):
        if isinstance(value, int | float) and not isinstance(value, bool):
            value = [value, value]
        if not isinstance(value, list | tuple) or len(value) != 2:
            self.fail(field, f"must be [min, max] (or one number), got {value!r}")
        a, b = (self.check_float(field, x) for x in value)
        if a > b:
            self.fail(field, f"min {a} is larger than max {b}")
        if a < lo or b > hi:
            self.fail(field, f"values must lie in [{lo}, {hi}], got [{a}, {b}]")
        if field in ("plant_radius", "plant_height") and a <= 0:
            self.fail(field, "values must be positive")
        return (a, b)

    def mapping(self, field, value, allowed: dict[str, Any]) -> dict[str, Any]:
        if not isinstance(value, Mapping):
            self.fail(field, f"must be a mapping with keys {list(allowed)}, got {value!r}")
        unknown = sorted(set(value) - set(allowed))
        if unknown:
            self.fail(f"{field}.{unknown[0]}", f"unknown field (allowed: {', '.join(allowed)})")
        out = copy.deepcopy(allowed)
        out.update(value)
        return out

    def check_colors(self, field, value):
        value = self.mapping(field, value, {"green": 0.0, "red": 0.0, "blue": 0.0})
        for k in value:
            value[k] = self.check_float(f"{field}.{k}", value[k])
            self.in_range(f"{field}.{k}", value[k], 0.0, 1.0)
        if abs(sum(value.values()) - 1.0) > 1e-6:
            self.fail(field, f"probabilities must sum to 1, got {sum(value.values()):.4f}")
        return value

    def _list_of(self, field, value, allowed):
        if not isinstance(value, list):
            self.fail(field, f"must be a list, got {value!r}")
        out = []
        for i, item in enumerate(value):
            item = self.mapping(f"{field}[{i}]", item, allowed)
            for k in allowed:
                if item[k] is _REQUIRED:
                    self.fail(f"{field}[{i}].{k}", "required field is missing")
            out.append(item)
        return out

    def check_gaps(self, field, value):
        gaps = self._list_of(field, value, {"row": _REQUIRED, "start": _REQUIRED, "end": _REQUIRED})
        for i, g in enumerate(gaps):
            g["start"] = self.check_float(f"{field}[{i}].start", g["start"])
            g["end"] = self.check_float(f"{field}[{i}].end", g["end"])
            if not 0.0 <= g["start"] < g["end"]:
                self.fail(f"{field}[{i}]", f"needs 0 <= start < end, got start={g['start']} end={g['end']}")
        return gaps

    def check_degraded(self, field, value):
        # start/end: the degraded stretch of the row (end null: to the row's end, filled in by scenario_from_dict)
        allowed = {"row": _REQUIRED, "missing_plant_prob": _REQUIRED, "start": 0.0, "end": None}
        items = self._list_of(field, value, allowed)
        for i, d in enumerate(items):
            d["missing_plant_prob"] = self.check_float(f"{field}[{i}].missing_plant_prob", d["missing_plant_prob"])
            self.in_range(f"{field}[{i}].missing_plant_prob", d["missing_plant_prob"], 0.0, 0.95)
            d["start"] = self.check_float(f"{field}[{i}].start", d["start"])
            self.in_range(f"{field}[{i}].start", d["start"], 0.0, math.inf)
            if d["end"] is not None:
                d["end"] = self.check_float(f"{field}[{i}].end", d["end"])
        return items

    def check_random_gaps(self, field, value):
        value = self.mapping(field, value, {"per_100m": 0.0, "length": [1.0, 3.0], "both_rows": 0.0,
                                            "opposite_thinned": 0.0, "opposite_missing": [0.9, 0.9]})
        value["per_100m"] = self.check_float(f"{field}.per_100m", value["per_100m"])
        self.in_range(f"{field}.per_100m", value["per_100m"], 0.0, 20.0)
        value["length"] = self.check_range(f"{field}.length", value["length"], 0.1, 50.0)
        value["both_rows"] = self.check_float(f"{field}.both_rows", value["both_rows"])
        self.in_range(f"{field}.both_rows", value["both_rows"], 0.0, 1.0)
        value["opposite_thinned"] = self.check_float(f"{field}.opposite_thinned", value["opposite_thinned"])
        self.in_range(f"{field}.opposite_thinned", value["opposite_thinned"], 0.0, 1.0)
        value["opposite_missing"] = self.check_range(f"{field}.opposite_missing", value["opposite_missing"], 0.0, 0.95)
        return value

    def numbers(self, field, value, spec: dict[str, tuple[float, float, float]]) -> dict[str, float]:
        """A mapping of numbers: ``spec`` maps each key to (default, min, max)."""
        value = self.mapping(field, value, {k: d for k, (d, _, _) in spec.items()})
        for k, (_, lo, hi) in spec.items():
            value[k] = self.check_float(f"{field}.{k}", value[k])
            self.in_range(f"{field}.{k}", value[k], lo, hi)
        return value

    def check_occluders(self, field, value):
        return self.numbers(field, value, {"density": (0.0, 0.0, 1.0), "size": (0.15, 0.02, 0.5)})

    def check_terrain(self, field, value):
        return self.numbers(field, value, {"roughness": (0.0, 0.0, 0.05), "bump_height": (0.0, 0.0, 0.1),
                                           "furrow_depth": (0.0, 0.0, 0.1), "rut_depth": (0.0, 0.0, 0.08),
                                           "track_depth": (0.0, 0.0, 0.1), "track_width": (0.3, 0.2, 0.8),
                                           "track_offset": (0.2, 0.0, 0.35), "track_wander": (0.0, 0.0, 0.2),
                                           "track_wavelength": (20.0, 2.0, 500.0)})

    def check_canopy(self, field, value):
        value = self.mapping(field, value, {"closure": 0.0, "leaves_per_plant": 3, "height": [0.3, 1.4],
                                            "width": 0.08, "droop_deg": 20.0, "lens_drag": [0.0, 0.0]})
        value["closure"] = self.check_float(f"{field}.closure", value["closure"])
        self.in_range(f"{field}.closure", value["closure"], 0.0, 1.5)
        value["leaves_per_plant"] = self.check_int(f"{field}.leaves_per_plant", value["leaves_per_plant"])
        self.in_range(f"{field}.leaves_per_plant", value["leaves_per_plant"], 1, 8)
        value["height"] = self.check_range(f"{field}.height", value["height"], 0.05, 3.0)
        value["lens_drag"] = self.check_range(f"{field}.lens_drag", value["lens_drag"], 0.0, 0.6)
        for key, lo, hi in (("width", 0.02, 0.2), ("droop_deg", 0.0, 60.0)):
            value[key] = self.check_float(f"{field}.{key}", value[key])
            self.in_range(f"{field}.{key}", value[key], lo, hi)
        return value

    def check_planting(self, field, value):
        return self.numbers(field, value, {
            "drift_amplitude": (0.0, 0.0, 0.3), "drift_wavelength": (20.0, 5.0, 500.0),
            "lean_deg": (0.0, 0.0, 25.0), "lodged_prob": (0.0, 0.0, 0.3), "double_prob": (0.0, 0.0, 0.5),
            "missing_cluster": (1.0, 1.0, 20.0)})

    def check_ground_cover(self, field, value):
        value = self.mapping(field, value, {"weeds_per_m2": 0.0, "weed_height": [0.05, 0.25],
                                            "residue_per_m2": 0.0})
        for key in ("weeds_per_m2", "residue_per_m2"):
            value[key] = self.check_float(f"{field}.{key}", value[key])
            self.in_range(f"{field}.{key}", value[key], 0.0, 20.0)
        value["weed_height"] = self.check_range(f"{field}.weed_height", value["weed_height"], 0.01, 0.6)
        return value

    def check_light(self, field, value):
        value = self.numbers(field, value, {
            "ambient": (0.45, 0.0, 1.0), "diffuse": (0.5, 0.0, 1.0), "sun": (0.6, 0.0, 1.5),
            "sun_elevation_deg": (70.11, 5.0, 90.0), "sun_azimuth_deg": (33.69, -180.0, 180.0),
            "flecks_per_m2": (0.0, 0.0, 10.0), "gap_sun_per_m2": (0.0, 0.0, 40.0),
            "exposure_target": (0.0, 0.0, 0.9)})
        return value

    def check_start(self, field, value):
        value = self.mapping(field, value, {"lane": "center", "offset": 0.0, "heading": 0.0})
        lane = value["lane"]
        value["lane"] = lane if isinstance(lane, list) else [lane]
        if not value["lane"]:
            self.fail(f"{field}.lane", "needs at least one lane")
        value["offset"] = self.check_range(f"{field}.offset", value["offset"], -1.0, 1.0)
        value["heading"] = self.check_range(f"{field}.heading", value["heading"], -45.0, 45.0)
        return value

    def lane_index(self, field, lane, n_lanes) -> int:
        named = {"right_border": 0, "center": (n_lanes - 1) // 2, "left_border": n_lanes - 1}
        if isinstance(lane, str):
            if lane not in named:
                self.fail(field, f"must be an integer or one of {LANE_NAMES}, got {lane!r}")
            return named[lane]
        if isinstance(lane, bool) or not isinstance(lane, int) or not 0 <= lane < n_lanes:
            self.fail(field, f"lane index must be an integer in [0, {n_lanes - 1}], got {lane!r}")
        return lane

    def row_index(self, field, row, lane, num_rows) -> int:
        if row == "left":
            return lane + 1
        if row == "right":
            return lane
        if isinstance(row, bool) or not isinstance(row, int) or not 0 <= row < num_rows:
            self.fail(field, f"must be 'left', 'right' or a row index in [0, {num_rows - 1}], got {row!r}")
        return row


def _to_raw(values: dict[str, Any]) -> dict[str, Any]:
    """Turn a Scenario's asdict() back into the YAML form accepted by scenario_from_dict."""
    raw = {k: values[k] for k in _SCHEMA if k in values}
    raw["plant_radius"] = list(raw["plant_radius"])
    raw["plant_height"] = list(raw["plant_height"])
    raw["gaps"] = [dict(g) for g in values["gaps"]]
    raw["degraded"] = [dict(d) for d in values["degraded"]]
    start = dict(values["start"])
    start["lane"] = list(values["lanes"])
    start["offset"] = list(start["offset"])
    start["heading"] = list(start["heading"])
    raw["start"] = start
    return raw
