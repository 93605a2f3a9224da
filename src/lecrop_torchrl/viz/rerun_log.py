"""rerun-sdk recording of a navigation run: camera, heatmaps, pose and path, imagined latent rollouts.

Entities (world coordinates in metres, z up):

* ``world/plants`` (static): the field's plants as coloured points; ``world/gaps`` (static) the gap
  extents as orange line strips;
* ``world/robot`` (per step): the robot's position and a heading arrow; ``world/path/run_<i>``: the
  path driven so far in run ``i``;
* ``world/imagined/elites``: the planner's elite action sequences integrated with unicycle kinematics
  (and the env's 0.3/0.7 command filter) from the robot's pose, coloured by predicted return (dark
  blue low → yellow high); ``world/imagined/chosen``: the executed sequence, thick and red;
* ``camera`` (JPEG), ``heatmap/vp``, ``heatmap/left_row``, ``heatmap/right_row`` (grey images);
* ``plan/pred_reward``, ``plan/pred_value``, ``plan/best_return``, ``action/v``, ``action/omega``,
  ``state/offset``, ``state/heading_error`` as scalars;
* ``events``: text log of run starts and collisions; ``world/collisions``: collision points.

Timelines: ``step`` (control steps, counting on across runs) and ``sim_time`` (seconds).
The file is written to a temporary name and moved into place by :meth:`RolloutRecorder.close`, so a
half-written ``.rrd`` never carries the final name. Open it with ``rerun <file>.rrd``.

Runs recorded apart (one recorder per run, e.g. on worker processes, each counting ``step`` from 0) are
joined by :func:`merge_runs` into the recording one recorder would have made of them in order.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

import matplotlib
import numpy as np
import rerun as rr

from lecrop_torchrl.envs.crop_row import COLLISION_KINDS
from lecrop_torchrl.envs.transforms import HEATMAP_OBS_SCALE
from lecrop_torchrl.io import atomic_path
from lecrop_torchrl.robot import CONTROL_TIMESTEP, FILTER_NEW, scale_action

__all__ = ["HEATMAP_CHANNELS", "RolloutRecorder", "imagined_paths", "merge_runs"]

HEATMAP_CHANNELS = ("vp", "left_row", "right_row")
HEATMAP_SHAPE = (3, 56, 80)


def imagined_paths(pose: np.ndarray, command: np.ndarray, actions: np.ndarray, *,
                   dt: float = CONTROL_TIMESTEP, filter_new: float = FILTER_NEW) -> np.ndarray:
    """Planar paths of action sequences under unicycle kinematics.

    Args:
        pose: robot ``(x, y, yaw)`` in the world.
        command: the current filtered command ``(v, omega)`` (physical units), the filter's state.
        actions: normalised action sequences ``[K, H, 2]`` in [-1, 1].

    Returns ``[K, H + 1, 2]`` world ``(x, y)``, starting at the robot's position. Each step applies the
    env's command filter ``c <- filter_new * scale(a) + (1 - filter_new) * c`` and then moves by
    ``v dt`` along the heading before turning by ``omega dt``.
    """
    actions = np.asarray(actions, float)
    if actions.ndim != 3 or actions.shape[-1] != 2:
        raise ValueError(f"actions must be [K, H, 2], got shape {actions.shape}")
    K, H, _ = actions.shape
    x = np.full(K, float(pose[0]))
    y = np.full(K, float(pose[1]))
    yaw = np.full(K, float(pose[2]))
    cmd = np.broadcast_to(np.asarray(command, float), (K, 2)).copy()
    out = np.empty((K, H + 1, 2))
    out[:, 0] = np.stack([x, y], -1)
    for t in range(H):
        cmd = filter_new * scale_action(actions[:, t]) + (1.0 - filter_new) * cmd
        x = x + cmd[:, 0] * dt * np.cos(yaw)
        y = y + cmd[:, 0] * dt * np.sin(yaw)
        yaw = yaw + cmd[:, 1] * dt
        out[:, t + 1] = np.stack([x, y], -1)
    return out


def _gray(img: np.ndarray) -> np.ndarray:
    return (np.clip(img, 0.0, 1.0) * 255).astype(np.uint8)


class RolloutRecorder:
    """Log navigation steps to a ``.rrd`` file (no viewer needed).

    Args:
        path: the ``.rrd`` to write.
        image_quality: JPEG quality of the camera frames and heatmaps.
        image_every: log the camera and heatmaps every this many steps (the scalars, pose and
            plan every step); 2 keeps a 500-step run near 10 MB.
        z: height at which paths and rollouts are drawn (m).
        path_every: re-log the driven path every this many steps (and at the end of each run).
    """

    def __init__(self, path: str | os.PathLike, *, application_id: str = "lecropfollow",
                 image_quality: int = 80, image_every: int = 2, z: float = 0.05, path_every: int = 10) -> None:
        self.path = Path(path)
        # the recording streams into a temporary file that replaces ``path`` on close (removed on error)
        self._file = contextlib.ExitStack()
        self._tmp = self._file.enter_context(atomic_path(self.path, suffix=".rrd"))
        self.rec = rr.RecordingStream(application_id)
        self.rec.save(str(self._tmp))
        self.image_quality = int(image_quality)
        self.image_every = max(1, int(image_every))
        self.z = float(z)
        self.path_every = max(1, int(path_every))
        self.step = 0
        self.run = -1
        self._path: list[np.ndarray] = []
        self._env = None
        self._field_logged = False
        self._cmap = matplotlib.colormaps["viridis"]

    # ----------------------------------------------------------------- static
    def log_field(self, scenario, field) -> None:
        """Plants and gaps of the field, once (static)."""
        pts = np.stack([field.x, field.y, np.zeros_like(field.x)], -1)
        colors = (np.clip(field.rgba[:, :3], 0, 1) * 255).astype(np.uint8)
        self.rec.log("world/plants", rr.Points3D(pts, colors=colors, radii=0.04), static=True)
        strips = []
        for row, x0, x1 in field.gaps:
            yr = scenario.row_y(row)
            strips.append([[x0, yr, 0.0], [x1, yr, 0.0]])
        if strips:
            self.rec.log("world/gaps", rr.LineStrips3D(strips, colors=[255, 165, 0], radii=0.08), static=True)

    def start_run(self, index: int, env) -> None:
        """Begin run ``index`` in the crop-row ``env``: a new path entity and an event.

        The field is built by the env's first reset, so it is logged (once) at the run's first step.
        """
        self._flush_path()
        task = getattr(env, "base_env", env).task
        self._env = env
        lane, direction = task.lane, task.direction
        self.run = int(index)
        self._path = []
        self._time()
        self.rec.log("events", rr.TextLog(f"run {index + 1}: lane {lane}, {'forward' if direction > 0 else 'reverse'}",
                                          level="INFO"))

    # --------------------------------------------------------------- per step
    def _time(self) -> None:
        self.rec.set_time("step", sequence=self.step)
        self.rec.set_time("sim_time", duration=self.step * CONTROL_TIMESTEP)

    def log_step(self, td) -> None:
        """Log one transition ``td`` (the env's output of ``env.step(policy(td))``)."""
        self._time()
        if not self._field_logged and self._env is not None:
            base = getattr(self._env, "base_env", self._env)
            self.log_field(base.scenario, base.task.field)
            self._field_logged = True
        info = td.get("info")
        pose = info["pose"].cpu().numpy().astype(float)
        command = info["command"].cpu().numpy().astype(float)
        if self.step % self.image_every == 0:
            self._log_images(td)
        self._log_robot(pose)
        self._log_plan(td, pose, command)
        action = td["action"].cpu().numpy().astype(float)
        v, w = scale_action(action)
        self.rec.log("action/v", rr.Scalars(float(v)))
        self.rec.log("action/omega", rr.Scalars(float(w)))
        nxt = td.get("next")
        self.rec.log("state/offset", rr.Scalars(float(nxt["info", "offset"])))
        self.rec.log("state/heading_error", rr.Scalars(float(nxt["info", "heading_error"])))
        if bool(nxt["terminated"]):
            kind = COLLISION_KINDS[int(nxt["info", "collision_kind"])]
            p = nxt["info", "pose"].cpu().numpy().astype(float)
            self.rec.log("events", rr.TextLog(
                f"collision ({kind}) at x={float(nxt['info', 'x_along_row']):.2f} m along the row", level="WARN"))
            self.rec.log("world/collisions", rr.Points3D([[p[0], p[1], self.z]], colors=[255, 0, 0], radii=0.12))
        self.step += 1

    def _log_images(self, td) -> None:
        if "pixels" in td.keys():
            self.rec.log("camera", rr.Image(td["pixels"].cpu().numpy()).compress(jpeg_quality=self.image_quality))
        heatmap = td.get("heatmap", None)
        if heatmap is None and "observation" in td.keys():
            n = int(np.prod(HEATMAP_SHAPE))
            heatmap = td["observation"][..., :n].reshape(HEATMAP_SHAPE) / HEATMAP_OBS_SCALE
        if heatmap is not None:
            hm = heatmap.float().cpu().numpy()
            for c, name in enumerate(HEATMAP_CHANNELS):
                ch = hm[c] / max(float(hm[c].max()), 1e-6)
                self.rec.log(f"heatmap/{name}", rr.Image(_gray(ch)).compress(jpeg_quality=self.image_quality))

    def _log_robot(self, pose: np.ndarray) -> None:
        x, y, yaw = pose
        self.rec.log("world/robot", rr.Arrows3D(origins=[[x, y, self.z]],
                                                vectors=[[0.4 * np.cos(yaw), 0.4 * np.sin(yaw), 0.0]],
                                                colors=[230, 60, 30], radii=0.03))
        self._path.append([x, y, self.z])
        # re-logging the whole path every step would grow the file quadratically
        if len(self._path) > 1 and len(self._path) % self.path_every == 1:
            self.rec.log(f"world/path/run_{max(self.run, 0)}", rr.LineStrips3D([self._path], radii=0.02))

    def _flush_path(self) -> None:
        if len(self._path) > 1:
            self.rec.log(f"world/path/run_{max(self.run, 0)}", rr.LineStrips3D([self._path], radii=0.02))

    def _log_plan(self, td, pose: np.ndarray, command: np.ndarray) -> None:
        if ("planner", "elite_actions") not in td.keys(True):
            return
        elites = td["planner", "elite_actions"].cpu().numpy().astype(float)
        returns = td["planner", "elite_returns"].cpu().numpy().astype(float).reshape(-1)
        chosen = td["planner", "chosen_actions"].cpu().numpy().astype(float)
        paths = imagined_paths(pose, command, elites)
        span = float(returns.max() - returns.min())
        shade = (returns - returns.min()) / span if span > 1e-9 else np.ones_like(returns)
        colors = (self._cmap(shade)[:, :3] * 255).astype(np.uint8)
        z = np.full(paths.shape[:-1] + (1,), self.z)
        self.rec.log("world/imagined/elites", rr.LineStrips3D(np.concatenate([paths, z], -1), colors=colors, radii=0.006))
        best = imagined_paths(pose, command, chosen[None])[0]
        self.rec.log("world/imagined/chosen", rr.LineStrips3D([np.c_[best, np.full(len(best), self.z)]],
                                                              colors=[255, 0, 0], radii=0.015))
        self.rec.log("plan/best_return", rr.Scalars(float(returns.max())))
        for key in ("pred_reward", "pred_value"):
            if ("planner", key) in td.keys(True):
                self.rec.log(f"plan/{key}", rr.Scalars(float(td["planner", key].reshape(-1)[0])))

    # ------------------------------------------------------------------ close
    def close(self) -> Path:
        """Flush, close the file and move it to its final name; returns the path."""
        self._flush_path()
        self.rec.flush()
        self.rec.disconnect()
        self._file.close()
        return self.path

    def __enter__(self) -> RolloutRecorder:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.rec.disconnect()
            self._file.__exit__(exc_type, exc, tb)


def merge_runs(parts: list[str | os.PathLike], path: str | os.PathLike, *,
               application_id: str = "lecropfollow") -> Path:
    """Join per-run recordings into one ``.rrd``, in order, with ``step`` and ``sim_time`` counting on across runs.

    Each part is a :class:`RolloutRecorder` file of one run whose timelines start at 0; part ``k`` is shifted
    by the steps of parts ``0..k-1``, so the result holds what one recorder logging the runs one after another
    would. The static field comes from the first part. The chunks are compacted for the viewer (rerun's
    ``OptimizationProfile.LIVE``: the recorder's one-row chunks cost ~1.6 kB each; ``make demo``'s recording
    shrinks from 39 to 13 MiB) and written through a temporary name. (``rerun rrd merge`` joins files but
    cannot shift their timelines.)
    """
    import uuid

    import pyarrow as pa
    import pyarrow.compute as pc
    from rerun.chunk import Chunk, LazyChunkStream, OptimizationProfile, RrdReader

    def shifted_chunks():
        offset = 0
        for k, part in enumerate(parts):
            last = -1
            for chunk in RrdReader(str(part)).stream():
                if chunk.is_static:
                    if k == 0:
                        yield chunk
                    continue
                batch = chunk.to_record_batch()
                if "step" not in batch.schema.names:
                    raise ValueError(f"{part}: chunk of {chunk.entity_path} has no 'step' timeline")
                last = max(last, pc.max(batch.column("step")).as_py())
                columns = dict(zip(batch.schema.names, batch.columns, strict=True))
                columns["step"] = pc.add(columns["step"], offset)
                if "sim_time" in columns:
                    ns = pc.add(columns["sim_time"].cast(pa.int64()), round(offset * CONTROL_TIMESTEP * 1e9))
                    columns["sim_time"] = ns.cast(batch.schema.field("sim_time").type)
                yield from Chunk.from_record_batch(pa.RecordBatch.from_arrays(list(columns.values()), schema=batch.schema))
            offset += last + 1

    with atomic_path(path, suffix=".rrd") as tmp:
        store = LazyChunkStream.from_iter(shifted_chunks()).collect(optimize=OptimizationProfile.LIVE)
        store.write_rrd(tmp, application_id=application_id, recording_id=uuid.uuid4().hex)
    return Path(path)
