"""Backbone data: camera frames rendered from crop-row scenes, labelled with ground-truth keypoints.

Each *field* is one env built from a stage's base scenario with drawn variations (random gaps, occluders,
missing plants, plant heights, lane); each *frame* places the robot at a random pose in the lane (offset,
heading), jitters the camera pitch/roll and the lighting, and renders. Frames are stored downsampled to
the net's input size in ``.npz`` shards listed by ``manifest.json``; fields (not frames) are split into
train and held-out sets, so held-out frames come from fields the net never saw.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from tqdm import tqdm

from lecrop_torchrl.io import atomic_path, write_json_atomic
from lecrop_torchrl.robot import ROBOT

STAGE_SCENARIOS = {"flowering": "field_flowering.yaml", "harvested": "field_harvested.yaml",
                   "cylinders": "train_cylinders.yaml"}
CONDITIONS = ("full", "gap", "occlusion")
#: ``(scenario path, **scenario overrides and env options) -> TorchRL env``, e.g. ``lecrop_torchrl.envs.make_env``
EnvFactory = Callable[..., Any]


@dataclasses.dataclass
class DataConfig:
    """What to render (see ``recipes/config/make_backbone_data.yaml``)."""

    out: str = "outputs/backbone_data"
    seed: int = 0
    frames: dict = dataclasses.field(default_factory=lambda: {"flowering": 2400, "harvested": 2400, "cylinders": 480})
    frames_per_field: int = 120
    heldout_fields: float = 0.15  # fraction of fields held out per stage (cylinders: all held out)
    image_size: tuple = (112, 160)
    offset: tuple = (-0.15, 0.15)
    heading_deg: tuple = (-15.0, 15.0)
    pitch_jitter_deg: float = 3.0
    roll_jitter_deg: float = 2.0
    light: tuple = (0.3, 0.8)
    ambient: tuple = (0.3, 0.55)
    realism: bool = False  # draw the field-realism fields per field too (canopy, wandering rows, clutter, light)
    row_spacing: tuple = (0.75, 0.75)  # m, drawn per field (fields planted with other row spacings)
    tasks_dir: str = "tasks"


def condition_of(visibility: np.ndarray, occlusion: np.ndarray) -> np.ndarray:
    """Per frame: "gap" if a row's near field is mostly empty, else "occlusion" if leaves cover the view,
    else "full" (indices into :data:`CONDITIONS`)."""
    vis = np.asarray(visibility)
    gap = vis[..., 1:].min(-1) < 0.5
    occ = np.asarray(occlusion) > 0.3
    return np.where(gap, 1, np.where(occ, 2, 0))


def _field_overrides(stage: str, rng: np.random.Generator, realism: bool = False,
                     row_spacing: tuple = (0.75, 0.75)) -> dict:
    """Random variations of a stage's scenario for one field (with ``realism``, over the realism fields' ranges too;
    a ``row_spacing`` range wider than one value draws each field's spacing from it)."""
    over = {
        "row_length": 30.0, "num_rows": 6,
        "random_gaps": {"per_100m": float(rng.uniform(0.0, 12.0)), "length": [1.0, 8.0]},
        "missing_plant_prob": float(rng.uniform(0.0, 0.2)),
        "start": {"lane": int(rng.integers(0, 5)), "offset": 0.0, "heading": 0.0},
    }
    if stage != "cylinders":
        over["occluders"] = {"density": float(rng.uniform(0.0, 0.45)), "size": float(rng.uniform(0.1, 0.2))}
        lo = float(rng.uniform(1.5, 2.0)) if stage == "flowering" else float(rng.uniform(0.25, 0.5))
        over["plant_height"] = [lo, lo + (0.6 if stage == "flowering" else 0.4)]
    if realism and stage != "cylinders":
        u = rng.uniform
        over["canopy"] = {"closure": float(u(0.0, 1.4)) if rng.random() < 0.85 else 0.0,
                          "leaves_per_plant": int(rng.integers(2, 5)), "height": [float(u(0.2, 0.5)), float(u(0.9, 1.6))]}
        over["planting"] = {"drift_amplitude": float(u(0.0, 0.25)), "drift_wavelength": float(u(12.0, 60.0)),
                            "lean_deg": float(u(0.0, 15.0)), "lodged_prob": float(u(0.0, 0.05)),
                            "double_prob": float(u(0.0, 0.15)), "missing_cluster": float(u(1.0, 5.0))}
        over["ground_cover"] = {"weeds_per_m2": float(u(0.0, 4.0)), "residue_per_m2": float(u(0.0, 3.0))}
        over["terrain"] = {"roughness": float(u(0.0, 0.008)), "bump_height": float(u(0.0, 0.03)),
                           "furrow_depth": float(u(0.0, 0.04)), "rut_depth": float(u(0.0, 0.03))}
        over["light"] = {"sun_elevation_deg": float(u(25.0, 85.0)), "sun_azimuth_deg": float(u(-180.0, 180.0)),
                         "flecks_per_m2": float(u(0.0, 3.0)), "exposure_target": float(u(0.35, 0.5)) if rng.random() < 0.7 else 0.0}
    lo, hi = (float(v) for v in row_spacing)
    if hi > lo:  # drawn last, and only when asked: the fields of a single-spacing config are unchanged
        over["row_spacing"] = float(rng.uniform(lo, hi))
    return over


def _set_camera(physics, pitch_deg: float, roll_deg: float):
    """Re-aim the front camera (pitch down, roll) in the robot body."""
    p, r = math.radians(pitch_deg), math.radians(roll_deg)
    x_axis = np.array([0.0, -math.cos(r), math.sin(r)])  # robot right, rolled
    forward = np.array([math.cos(p), 0.0, -math.sin(p)])
    y_axis = np.cross(-forward, x_axis)  # camera up = z x x with z = -forward
    mat = np.stack([x_axis, y_axis, -forward], axis=1)
    quat = np.zeros(4)
    import mujoco

    mujoco.mju_mat2Quat(quat, mat.reshape(-1))
    physics.named.model.cam_quat["front"] = quat


def render_dataset(cfg: DataConfig, make_env: EnvFactory) -> Path:
    """Render all stages into ``cfg.out`` (shards + manifest); returns the manifest path.

    ``make_env`` builds the simulator (``lecrop_torchrl.envs.make_env``): perception sits below the simulator and
    takes it as an argument, so that the simulator may use perception's heatmaps without an import cycle.
    """
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    seq = np.random.SeedSequence(cfg.seed)
    shards = []
    total = sum(cfg.frames.values())
    bar = tqdm(total=total, desc="rendering backbone data", unit="frame")
    for stage, n_frames in cfg.frames.items():
        if stage not in STAGE_SCENARIOS:
            raise ValueError(f"unknown stage {stage!r}; choose from {list(STAGE_SCENARIOS)}")
        n_fields = max(1, math.ceil(n_frames / cfg.frames_per_field))
        stage_rng = np.random.default_rng(seq.spawn(1)[0])
        heldout = set(stage_rng.choice(n_fields, size=max(1, round(cfg.heldout_fields * n_fields)), replace=False))
        for field in range(n_fields):
            count = min(cfg.frames_per_field, n_frames - field * cfg.frames_per_field)
            split = "heldout" if stage == "cylinders" or field in heldout else "train"
            data = _render_field(cfg, make_env, stage, stage_rng, count, bar)
            name = f"{stage}_{field:03d}.npz"
            with atomic_path(out / name, suffix=".npz") as tmp:
                np.savez_compressed(tmp, **data)
            shards.append({"file": name, "stage": stage, "split": split, "frames": count, "field": field})
    bar.close()
    manifest = {"config": {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(cfg).items()},
                "shards": shards, "frames": total, "conditions": list(CONDITIONS),
                "keypoint_units": "camera image pixels (224x320), u right, v down"}
    return write_json_atomic(manifest, out / "manifest.json")


def _render_field(cfg: DataConfig, make_env: EnvFactory, stage: str, rng: np.random.Generator, count: int, bar,
                  overrides: dict | None = None) -> dict:
    """Render ``count`` frames of one field of ``stage``; ``overrides`` replace the drawn scenario variations."""
    variations = {**_field_overrides(stage, rng, cfg.realism, tuple(cfg.row_spacing)), **(overrides or {})}
    env = make_env(Path(cfg.tasks_dir) / STAGE_SCENARIOS[stage], perception="none", pixels=True,
                   seed=int(rng.integers(0, 2**31 - 1)), max_steps=None, **variations)
    base = env.base_env
    physics, cam = base.physics, ROBOT.camera
    rows = {k: [] for k in ("images", "keypoints", "visibility", "occlusion", "in_gap", "offset", "heading")}
    for _ in range(count):
        _set_camera(physics, cam.pitch_deg + rng.uniform(-1, 1) * cfg.pitch_jitter_deg,
                    rng.uniform(-1, 1) * cfg.roll_jitter_deg)
        physics.model.light_diffuse[0] = rng.uniform(*cfg.light)
        physics.model.vis.headlight.diffuse[:] = rng.uniform(*cfg.light)
        physics.model.vis.headlight.ambient[:] = rng.uniform(*cfg.ambient)
        td = env.reset(spawn_x=float(rng.uniform(1.0, base.scenario.row_length - 3.0)),
                       spawn_offset=float(rng.uniform(*cfg.offset)),
                       spawn_heading=math.radians(rng.uniform(*cfg.heading_deg)))
        img = td["pixels"].numpy()
        rows["images"].append(cv2.resize(img, cfg.image_size[::-1], interpolation=cv2.INTER_AREA))
        info = td["info"]
        rows["keypoints"].append(info["keypoints"].numpy())
        rows["visibility"].append(info["visibility"].numpy())
        rows["occlusion"].append(float(info["occlusion"]))
        rows["in_gap"].append(info["in_gap"].numpy())
        rows["offset"].append(float(info["offset"]))
        rows["heading"].append(float(info["heading_error"]))
        bar.update(1)
    env.close()
    return {k: np.asarray(v, dtype=np.uint8 if k == "images" else np.float32 if k != "in_gap" else bool)
            for k, v in rows.items()}


def load_split(data_dir: str | Path, split: str, stages: tuple[str, ...] | None = None) -> dict:
    """Concatenate the shards of ``split`` ("train" / "heldout") for ``stages``; adds ``stage`` names."""
    data_dir = Path(data_dir)
    manifest_path = data_dir / "manifest.json"
    if not manifest_path.is_file():
        raise FileNotFoundError(f"no backbone data at {data_dir} (run recipes/make_backbone_data.py)")
    manifest = json.loads(manifest_path.read_text())
    parts = []
    for shard in manifest["shards"]:
        if shard["split"] != split or (stages and shard["stage"] not in stages):
            continue
        with np.load(data_dir / shard["file"]) as z:
            d = {k: z[k] for k in z.files}
        d["stage"] = np.array([shard["stage"]] * len(d["images"]))
        parts.append(d)
    if not parts:
        raise ValueError(f"{data_dir}: no {split} shards for stages {stages}")
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
