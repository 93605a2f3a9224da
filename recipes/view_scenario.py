"""Look at a scenario: ``<out>/topdown.png`` (rows, gaps, start) and ``<out>/camera.png`` (the camera view
at ``along`` metres, ``offset`` m left of the lane centre and ``heading`` deg, with the heatmap stacked on it as
in the paper's Fig. 3: the analytic surrogate's, or the trained backbone's with ``perception=backbone``), and
``<out>/view.json`` (what the view shows and what made it).

    python recipes/view_scenario.py scenario=tasks/gap_row.yaml along=8
    python recipes/view_scenario.py scenario=tasks/gap_row_harvested.yaml along=10 offset=0.1 perception=backbone
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import hydra
import numpy as np
from omegaconf import DictConfig, OmegaConf

from lecrop_torchrl.envs import load_scenario, make_env
from lecrop_torchrl.provenance import provenance
from lecrop_torchrl.viz.overlay import heatmap_rgb, overlay
from lecrop_torchrl.viz.topdown import plot_topdown


def view(cfg: DictConfig) -> tuple[Path, Path]:
    if cfg.perception not in ("analytic", "backbone"):
        raise SystemExit(f"view_scenario: perception={cfg.perception!r}: expected analytic or backbone")
    scenario = load_scenario(cfg.scenario, **OmegaConf.to_container(cfg.overrides))
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    lane = scenario.start_lane if cfg.lane is None else int(cfg.lane)
    env = make_env(scenario, perception=cfg.perception, pixels=True, seed=cfg.seed, lane=lane,
                   direction=int(cfg.direction), max_steps=None, backbone=cfg.backbone)
    td = env.reset(spawn_x=float(cfg.along), spawn_offset=float(cfg.offset), spawn_heading=math.radians(cfg.heading))
    task = env.base_env.task
    top = plot_topdown(scenario, task.field, out / "topdown.png", lane=lane, direction=int(cfg.direction))
    rgb = td["pixels"].numpy()
    heat = td["heatmap"].numpy()
    hm = cv2.resize(heatmap_rgb(heat), (rgb.shape[1], rgb.shape[0]), interpolation=cv2.INTER_NEAREST)
    panel = np.concatenate([rgb, overlay(rgb, heat), hm], axis=1)
    cam = out / "camera.png"
    cv2.imwrite(str(cam), panel[:, :, ::-1])
    info = td["info"]
    record = {"scenario": scenario.name, "offset_m": float(info["offset"]),
              "visibility": info["visibility"].numpy().round(3).tolist(),
              "in_gap": info["in_gap"].numpy().tolist(),
              "provenance": provenance(cfg, overrides=OmegaConf.to_container(cfg.overrides), seeds=[int(cfg.seed)])}
    (out / "view.json").write_text(json.dumps(record, indent=2) + "\n")
    print(f"{scenario.name} ({cfg.perception}) at {cfg.along} m: offset {float(info['offset']):+.3f} m, "
          f"visibility {info['visibility'].numpy().round(2)}, in_gap {info['in_gap'].numpy()}")
    print(f"wrote {top}, {cam} and {out / 'view.json'}")
    return top, cam


@hydra.main(config_path="config", config_name="view_scenario", version_base="1.3")
def main(cfg: DictConfig) -> None:
    view(cfg)


if __name__ == "__main__":
    main()
