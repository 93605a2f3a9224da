"""What the perception sees along a row: at each position ``along`` (m, lane centre, heading 0) the heatmap's
spatial entropy per channel (nats; the paper's dispersion), each channel's argmax keypoint error (heatmap px) and
the pose a keypoint controller would recover from the argmaxes (heading, offset; the truth is 0, 0).

    python recipes/probe_perception.py scenario=tasks/gap_row.yaml 'along=[3,8,10,12,17]'
    python recipes/probe_perception.py scenario=tasks/gap_row.yaml perception=analytic \\
        '+overrides.degraded=[{row: right, missing_plant_prob: 0.9, start: 6.1, end: 14.8}]'

Prints one line per position and writes ``<out>.csv``.
"""

from __future__ import annotations

import math
from pathlib import Path

import hydra
import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from lecrop_torchrl.envs import load_scenario, make_env
from lecrop_torchrl.evaluation.report import write_csv
from lecrop_torchrl.geometry.keypoints import CHANNELS, pose_from_keypoints
from lecrop_torchrl.perception.analytic import heatmap_argmax, spatial_entropy
from lecrop_torchrl.perception.metrics import keypoint_errors


def probe(cfg: DictConfig) -> list[dict]:
    torch.set_num_threads(int(cfg.threads))
    overrides = OmegaConf.to_container(cfg.overrides)
    scenario = load_scenario(cfg.scenario, **overrides)
    along = [float(a) for a in cfg.along]
    if not along or not all(0.0 <= a <= scenario.row_length for a in along):
        raise SystemExit(f"probe_perception: along={along}: positions must lie in [0, {scenario.row_length}] m")
    env = make_env(scenario, perception=cfg.perception, seed=int(cfg.seed), direction=int(cfg.direction),
                   max_steps=None, backbone=cfg.backbone)
    rows = []
    for x in along:
        td = env.reset(spawn_x=x)
        heat = td["heatmap"].numpy()[None].astype(np.float64)  # each channel already sums to 1
        info = td["info"]
        truth = info["keypoints"].numpy()[None]
        ent, err = spatial_entropy(heat)[0], keypoint_errors(heat, truth)[0]
        heading, offset = pose_from_keypoints(heatmap_argmax(heat)[0], scenario.row_spacing)
        row = {"along_m": x, "true_offset_m": round(float(info["offset"]), 4),
               "true_heading_deg": round(math.degrees(float(info["heading_error"])), 3)}
        row.update({f"entropy_{c}": round(float(e), 3) for c, e in zip(CHANNELS, ent, strict=True)})
        row.update({f"kp_err_px_{c}": round(float(e), 2) for c, e in zip(CHANNELS, err, strict=True)})
        row.update(est_heading_deg=round(math.degrees(heading), 2), est_offset_m=round(offset, 3))
        rows.append(row)
        print("  ".join(f"{k} {v}" for k, v in row.items()))
    env.close()
    out = Path(f"{cfg.out}.csv")  # not with_suffix: "p0.5" has a dot
    out.parent.mkdir(parents=True, exist_ok=True)
    write_csv(out, rows)
    print(f"wrote {out}")
    return rows


@hydra.main(config_path="config", config_name="probe_perception", version_base="1.3")
def main(cfg: DictConfig) -> None:
    probe(cfg)


if __name__ == "__main__":
    main()
