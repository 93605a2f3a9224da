"""Replay a recorded ROS 2 bag through the controller: commands and heatmaps as a bag, a rerun recording, a plot.

:func:`replay_bag` reads the camera topic (:func:`~lecrop_torchrl.deploy.bag.read_frames`), runs
:meth:`Controller.step` on each frame at its recorded stamp, and writes into ``out``:

* ``commands/``: a ROS 2 bag with ``/cmd_vel`` (``geometry_msgs/msg/Twist``) and ``/lecropfollow/heatmap``
  (``sensor_msgs/msg/Image`` rgb8: VP red, left row green, right row blue, each scaled to its peak), at the
  frames' stamps;
* ``replay.rrd``: a rerun recording (timelines ``step`` and ``stamp``): ``camera``, ``heatmap/vp``,
  ``heatmap/left_row``, ``heatmap/right_row``, ``action/v``, ``action/omega``, ``plan/pred_reward``,
  ``plan/pred_value``, ``plan/best_return``, ``latency/preprocess``, ``latency/backbone``, ``latency/plan``
  (entity names as :mod:`lecrop_torchrl.viz.rerun_log` uses for a simulated run);
* ``commands.png``: v and ω against time;
* ``summary.json``: frames read and controlled, the controller's description, latency statistics.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from lecrop_torchrl.io import atomic_path, write_json_atomic

from .bag import BagWriter, heatmap_image, read_frames
from .controller import Controller

__all__ = ["CMD_TOPIC", "HEATMAP_TOPIC", "plot_commands", "replay_bag"]

CMD_TOPIC = "/cmd_vel"
HEATMAP_TOPIC = "/lecropfollow/heatmap"
HEATMAP_CHANNELS = ("vp", "left_row", "right_row")


def plot_commands(stamps_ns: np.ndarray, commands: np.ndarray, path: str | Path, title: str = "") -> Path:
    """v (m/s) and ω (rad/s) against time since the first stamp, as a PNG (written atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = (np.asarray(stamps_ns, np.int64) - int(stamps_ns[0])) * 1e-9 if len(stamps_ns) else np.zeros(0)
    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    axes[0].plot(t, commands[:, 0], color="tab:blue")
    axes[0].set_ylabel("v [m/s]")
    axes[1].plot(t, commands[:, 1], color="tab:orange")
    axes[1].set_ylabel("ω [rad/s]")
    axes[1].set_xlabel("time since first frame [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    if title:
        axes[0].set_title(title)
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return Path(path)


def replay_bag(bag: str | Path, topic: str, out: str | Path, controller: Controller, *, period_s: float = 0.0,
               max_frames: int | None = None, overwrite: bool = False,
               provenance: dict[str, Any] | None = None) -> dict[str, Any]:
    """Run ``controller`` on the frames of ``topic`` in ``bag``; write the outputs (module doc) into ``out``.

    ``period_s`` > 0 skips frames stamped less than that after the last controlled one (e.g. 0.05 runs a 30 Hz
    camera at the paper's 20 Hz); ``max_frames`` stops after that many controlled frames. Returns the summary.
    """
    import rerun as rr

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    controller.reset()
    stamps, commands, actions, timings = [], [], [], []
    read, last = 0, None
    rec = rr.RecordingStream("lecropfollow_replay")
    with atomic_path(out / "replay.rrd", suffix=".rrd") as rrd_tmp:
        rec.save(str(rrd_tmp))
        try:
            with BagWriter(out / "commands", overwrite=overwrite) as writer:
                for stamp, rgb in read_frames(bag, topic):
                    read += 1
                    if period_s > 0 and last is not None and (stamp - last) < period_s * 1e9 * 0.999:
                        continue
                    last = stamp
                    step = controller.step(rgb, stamp)
                    writer.twist(CMD_TOPIC, stamp, step.v, step.omega)
                    writer.image(HEATMAP_TOPIC, stamp, heatmap_image(step.heatmap), frame_id="camera")
                    _log(rec, len(stamps), stamp, rgb, step)
                    stamps.append(stamp)
                    commands.append(step.command)
                    actions.append(step.action)
                    timings.append([step.timings[k] for k in ("preprocess", "backbone", "plan")])
                    if max_frames is not None and len(stamps) >= max_frames:
                        break
                if not stamps:
                    raise ValueError(f"replay: topic {topic!r} of bag {bag} holds no frame to control")
        finally:
            rec.flush()
            rec.disconnect()
    cmds = np.array(commands)
    plot_commands(np.array(stamps), cmds, out / "commands.png", title=f"{Path(bag).name} {topic}")
    lat = np.array(timings) * 1e3
    total = lat.sum(1)
    summary = {
        "bag": str(bag),
        "topic": topic,
        "frames_read": read,
        "frames_controlled": len(stamps),
        "first_stamp_ns": int(stamps[0]),
        "last_stamp_ns": int(stamps[-1]),
        "controller": controller.describe(),
        "outputs": {"bag": str(out / "commands"), "rrd": str(out / "replay.rrd"), "plot": str(out / "commands.png"),
                    "topics": [CMD_TOPIC, HEATMAP_TOPIC]},
        "latency_ms": {
            **{k: round(float(lat[:, i].mean()), 2) for i, k in enumerate(("preprocess", "backbone", "plan"))},
            "total_mean": round(float(total.mean()), 2),
            "total_p95": round(float(np.percentile(total, 95)), 2),
        },
        "mean_command": [round(float(x), 4) for x in cmds.mean(0)],
        "provenance": provenance or {},
    }
    write_json_atomic(summary, out / "summary.json")
    return summary


def _log(rec, index: int, stamp: int, rgb: np.ndarray, step) -> None:
    import rerun as rr

    rec.set_time("step", sequence=index)
    rec.set_time("stamp", timestamp=np.datetime64(int(stamp), "ns"))
    rec.log("camera", rr.Image(rgb).compress(jpeg_quality=80))
    for name, channel in zip(HEATMAP_CHANNELS, step.heatmap, strict=True):
        peak = max(float(channel.max()), 1e-12)
        rec.log(f"heatmap/{name}", rr.Image((np.clip(channel / peak, 0, 1) * 255).astype(np.uint8)))
    rec.log("action/v", rr.Scalars(step.v))
    rec.log("action/omega", rr.Scalars(step.omega))
    rec.log("plan/pred_reward", rr.Scalars(step.plan["pred_reward"]))
    rec.log("plan/pred_value", rr.Scalars(step.plan["pred_value"]))
    rec.log("plan/best_return", rr.Scalars(float(np.max(step.plan["elite_returns"]))))
    for key, seconds in step.timings.items():
        rec.log(f"latency/{key}", rr.Scalars(seconds * 1e3))
