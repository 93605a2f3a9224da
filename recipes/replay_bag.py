"""Replay a ROS 2 bag's camera topic through the LeCropFollow controller (``lecrop_torchrl.deploy.replay``).

    python recipes/replay_bag.py bag=recordings/row3 topic=/camera/image_raw out=outputs/replay
    python recipes/replay_bag.py bag=recordings/row3 topic=/zed/right/compressed runtime=onnx onnx_dir=outputs/onnx

Reads ``sensor_msgs/Image`` or ``CompressedImage``; writes ``<out>/commands/`` (a bag with ``/cmd_vel`` Twist
and ``/lecropfollow/heatmap`` images), ``<out>/replay.rrd``, ``<out>/commands.png`` and ``<out>/summary.json``.
"""

from __future__ import annotations

import hydra
from omegaconf import DictConfig

from lecrop_torchrl.deploy import Controller
from lecrop_torchrl.deploy.replay import replay_bag
from lecrop_torchrl.paths import AGENT_CHECKPOINT, BACKBONE_DIR
from lecrop_torchrl.provenance import provenance


@hydra.main(config_path="config", config_name="replay_bag", version_base="1.3")
def main(cfg: DictConfig) -> None:
    if not cfg.bag or not cfg.topic:
        raise SystemExit("replay_bag: give bag=<bag folder> and topic=<image topic>")
    controller = Controller(cfg.backbone or BACKBONE_DIR, cfg.agent or AGENT_CHECKPOINT, mode=cfg.mode,
                            runtime=cfg.runtime, onnx_dir=cfg.onnx_dir, seed=cfg.seed, threads=cfg.threads)
    summary = replay_bag(cfg.bag, cfg.topic, cfg.out, controller, period_s=float(cfg.period_s),
                         max_frames=cfg.max_frames, overwrite=bool(cfg.overwrite), provenance=provenance(cfg))
    lat = summary["latency_ms"]
    print(f"{summary['frames_controlled']} of {summary['frames_read']} frames controlled; latency "
          f"{lat['total_mean']:.1f} ms mean, {lat['total_p95']:.1f} ms p95 (pre-processing {lat['preprocess']:.1f}, "
          f"backbone {lat['backbone']:.1f}, plan {lat['plan']:.1f})")
    print(f"wrote {cfg.out}/commands, {cfg.out}/replay.rrd, {cfg.out}/commands.png, {cfg.out}/summary.json")


if __name__ == "__main__":
    main()
