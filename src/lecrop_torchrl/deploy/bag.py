"""ROS 2 bags with ``rosbags`` (pure Python, no ROS install): camera frames in, commands and heatmaps out.

* :func:`read_frames` yields ``(stamp_ns, rgb)`` from a ``sensor_msgs/msg/Image`` (``rgb8``, ``bgr8``,
  ``rgba8``, ``bgra8``, ``mono8``) or ``sensor_msgs/msg/CompressedImage`` (JPEG / PNG) topic; a missing or
  malformed bag, a missing topic, another message type or an unknown encoding is a :class:`BagError`
  naming it.
* :class:`BagWriter` writes a ROS 2 bag (sqlite3 storage, format version 9) from plain arrays: images,
  ``geometry_msgs/msg/Twist`` commands, ``nav_msgs/msg/Odometry``. It writes into a temporary folder beside
  the target and renames it into place on close, so a half-written bag never carries the final name.
* :class:`SimRunBag` / :func:`write_sim_run` record a driven run (camera frames, poses, velocities, commands)
  as a bag: what ``recipes/navigate.py bag=<dir>`` writes.

Messages are built and (de)serialised by rosbags' typestore (ROS 2 Humble definitions); stamps are
nanoseconds. A frame's stamp is its header stamp, or the bag's receive time where the header is zero.
"""

from __future__ import annotations

import math
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path

import cv2
import numpy as np

__all__ = ["ENCODINGS", "BagError", "BagWriter", "SimRunBag", "decode_image", "heatmap_image", "read_frames",
           "read_messages", "write_sim_run"]

#: Raw image encodings :func:`read_frames` decodes (channels, order).
ENCODINGS = {"rgb8": (3, "rgb"), "bgr8": (3, "bgr"), "rgba8": (4, "rgb"), "bgra8": (4, "bgr"), "mono8": (1, "mono")}
IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
TWIST = "geometry_msgs/msg/Twist"
ODOMETRY = "nav_msgs/msg/Odometry"


class BagError(RuntimeError):
    """A bag is missing or malformed, lacks a topic, or holds a message type / encoding that cannot be read."""


def _typestore():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def _open(bag: str | Path):
    from rosbags.highlevel import AnyReader

    path = Path(bag)
    if not path.exists():
        raise BagError(f"bag {path} does not exist")
    try:
        reader = AnyReader([path], default_typestore=_typestore())
        reader.open()
    except Exception as err:  # noqa: BLE001 - rosbags raises several error types for a damaged bag
        raise BagError(f"bag {path} is malformed or unreadable: {type(err).__name__}: {err}") from None
    return reader


def read_messages(bag: str | Path, topic: str, msgtypes: Sequence[str] | None = None) -> Iterator[tuple[int, str, object]]:
    """``(bag timestamp ns, message type, message)`` of every message on ``topic``, in time order.

    ``msgtypes``: the message types the topic must carry (checked before any message is read)."""
    reader = _open(bag)
    try:
        connections = [c for c in reader.connections if c.topic == topic]
        if not connections:
            topics = sorted({f"{c.topic} ({c.msgtype})" for c in reader.connections})
            raise BagError(f"bag {bag} has no topic {topic!r}; its topics: {', '.join(topics) or 'none'}")
        wrong = sorted({c.msgtype for c in connections} - set(msgtypes or {c.msgtype for c in connections}))
        if wrong:
            raise BagError(f"bag {bag}, topic {topic!r}: messages are {', '.join(wrong)}, expected "
                           f"{' or '.join(msgtypes)}")
        messages = reader.messages(connections=connections)
        while True:
            try:
                conn, timestamp, raw = next(messages)
            except StopIteration:
                break
            except Exception as err:  # noqa: BLE001 - a damaged storage file (sqlite3 / mcap errors)
                raise BagError(f"bag {bag} is malformed: reading {topic!r} failed: {type(err).__name__}: {err}") from None
            try:
                msg = reader.deserialize(raw, conn.msgtype)
            except Exception as err:  # noqa: BLE001 - a truncated or corrupt message
                raise BagError(f"bag {bag}: message on {topic!r} at {timestamp} ns does not deserialise as "
                               f"{conn.msgtype}: {err}") from None
            yield timestamp, conn.msgtype, msg
    finally:
        reader.close()


def _stamp(msg, timestamp: int) -> int:
    ns = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
    return ns if ns > 0 else int(timestamp)


def decode_image(msg, msgtype: str, where: str) -> np.ndarray:
    """``sensor_msgs`` Image / CompressedImage -> H x W x 3 uint8 RGB; ``where`` names the topic in errors."""
    if msgtype == COMPRESSED:
        fmt = msg.format.lower()
        if not any(k in fmt for k in ("jpeg", "jpg", "png")):
            raise BagError(f"{where}: CompressedImage format {msg.format!r} is not JPEG or PNG")
        bgr = cv2.imdecode(np.asarray(msg.data, np.uint8), cv2.IMREAD_COLOR)
        if bgr is None:
            raise BagError(f"{where}: CompressedImage data does not decode as {msg.format!r}")
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    if msgtype != IMAGE:
        raise BagError(f"{where}: messages are {msgtype}, expected {IMAGE} or {COMPRESSED}")
    if msg.encoding not in ENCODINGS:
        raise BagError(f"{where}: unknown image encoding {msg.encoding!r}; readable: {sorted(ENCODINGS)}")
    channels, order = ENCODINGS[msg.encoding]
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    data = np.asarray(msg.data, np.uint8)
    if step < w * channels or data.size < h * step:
        raise BagError(f"{where}: {msg.encoding} image of {h} x {w} with step {step} has only {data.size} bytes")
    img = data[: h * step].reshape(h, step)[:, : w * channels].reshape(h, w, channels)
    if order == "mono":
        return np.repeat(img, 3, axis=2)
    img = img[..., :3]
    return np.ascontiguousarray(img[..., ::-1] if order == "bgr" else img)


def read_frames(bag: str | Path, topic: str) -> Iterator[tuple[int, np.ndarray]]:
    """``(stamp_ns, rgb H x W x 3 uint8)`` of every image on ``topic`` of ``bag``, in the bag's order."""
    for timestamp, msgtype, msg in read_messages(bag, topic, (IMAGE, COMPRESSED)):
        yield _stamp(msg, timestamp), decode_image(msg, msgtype, f"bag {bag}, topic {topic!r}")


def heatmap_image(heatmap: np.ndarray) -> np.ndarray:
    """Heatmap [3, 56, 80] -> 56 x 80 x 3 uint8 RGB, each channel scaled to its peak (R: VP, G: left, B: right)."""
    h = np.asarray(heatmap, np.float32)
    peak = h.reshape(3, -1).max(1).reshape(3, 1, 1)
    return (np.clip(h / np.maximum(peak, 1e-12), 0.0, 1.0) * 255).round().astype(np.uint8).transpose(1, 2, 0).copy()


class BagWriter:
    """A ROS 2 bag written from plain arrays; ``with BagWriter(path) as bag: bag.image(...); bag.twist(...)``.

    ``path`` must not exist (``overwrite=True`` replaces it on a successful close).
    """

    def __init__(self, path: str | Path, *, overwrite: bool = False) -> None:
        from rosbags.rosbag2 import Writer

        self.path = Path(path)
        if self.path.exists() and not overwrite:
            raise BagError(f"bag {self.path} exists already (pass overwrite / choose another folder)")
        self.overwrite = overwrite
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmpdir = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", dir=self.path.parent))
        self._tmp = self._tmpdir / self.path.name
        self.store = _typestore()
        self._writer = Writer(self._tmp, version=9)
        self._writer.open()
        self._connections: dict[str, object] = {}
        self.counts: dict[str, int] = {}

    def write(self, topic: str, msgtype: str, stamp_ns: int, msg) -> None:
        """Any message built from :attr:`store`'s types (``msgtype`` e.g. ``'sensor_msgs/msg/Image'``)."""
        conn = self._connections.get(topic)
        if conn is None:
            conn = self._connections[topic] = self._writer.add_connection(topic, msgtype, typestore=self.store)
        elif conn.msgtype != msgtype:
            raise BagError(f"bag {self.path}: topic {topic!r} carries {conn.msgtype}, not {msgtype}")
        self._writer.write(conn, int(stamp_ns), self.store.serialize_cdr(msg, msgtype))
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def header(self, stamp_ns: int, frame_id: str):
        """A ``std_msgs/msg/Header`` at ``stamp_ns``."""
        t = self.store.types
        stamp = t["builtin_interfaces/msg/Time"](sec=int(stamp_ns) // 1_000_000_000, nanosec=int(stamp_ns) % 1_000_000_000)
        return t["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id)

    def image(self, topic: str, stamp_ns: int, rgb: np.ndarray, *, frame_id: str = "camera") -> None:
        """An H x W x 3 uint8 RGB frame as ``sensor_msgs/msg/Image`` (``rgb8``)."""
        rgb = np.ascontiguousarray(rgb, np.uint8)
        if rgb.ndim != 3 or rgb.shape[2] != 3:
            raise ValueError(f"BagWriter.image: expected H x W x 3 uint8, got shape {rgb.shape}")
        h, w = rgb.shape[:2]
        msg = self.store.types[IMAGE](header=self.header(stamp_ns, frame_id), height=h, width=w, encoding="rgb8",
                                      is_bigendian=0, step=3 * w, data=rgb.reshape(-1))
        self.write(topic, IMAGE, stamp_ns, msg)

    def compressed_image(self, topic: str, stamp_ns: int, rgb: np.ndarray, *, frame_id: str = "camera",
                         quality: int = 90) -> None:
        """An H x W x 3 uint8 RGB frame as ``sensor_msgs/msg/CompressedImage`` (JPEG)."""
        ok, jpeg = cv2.imencode(".jpg", cv2.cvtColor(np.ascontiguousarray(rgb, np.uint8), cv2.COLOR_RGB2BGR),
                                [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
        if not ok:
            raise ValueError(f"BagWriter.compressed_image: JPEG encoding of a {np.shape(rgb)} frame failed")
        msg = self.store.types[COMPRESSED](header=self.header(stamp_ns, frame_id), format="jpeg",
                                           data=jpeg.reshape(-1))
        self.write(topic, COMPRESSED, stamp_ns, msg)

    def twist(self, topic: str, stamp_ns: int, v: float, omega: float) -> None:
        """A planar command as ``geometry_msgs/msg/Twist`` (``linear.x`` = v m/s, ``angular.z`` = omega rad/s)."""
        t = self.store.types
        vec = t["geometry_msgs/msg/Vector3"]
        msg = t[TWIST](linear=vec(x=float(v), y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=float(omega)))
        self.write(topic, TWIST, stamp_ns, msg)

    def odometry(self, topic: str, stamp_ns: int, pose: Sequence[float], velocity: Sequence[float], *,
                 frame_id: str = "odom", child_frame_id: str = "base_link") -> None:
        """Planar pose ``(x, y, yaw)`` and body velocity ``(v, omega)`` as ``nav_msgs/msg/Odometry``."""
        t = self.store.types
        x, y, yaw = (float(p) for p in pose)
        quat = t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))
        point = t["geometry_msgs/msg/Point"](x=x, y=y, z=0.0)
        cov = np.zeros(36, np.float64)
        pose_msg = t["geometry_msgs/msg/PoseWithCovariance"](pose=t["geometry_msgs/msg/Pose"](position=point,
                                                                                                orientation=quat),
                                                             covariance=cov)
        vec = t["geometry_msgs/msg/Vector3"]
        twist = t["geometry_msgs/msg/Twist"](linear=vec(x=float(velocity[0]), y=0.0, z=0.0),
                                             angular=vec(x=0.0, y=0.0, z=float(velocity[1])))
        twist_msg = t["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=cov.copy())
        msg = t[ODOMETRY](header=self.header(stamp_ns, frame_id), child_frame_id=child_frame_id, pose=pose_msg,
                          twist=twist_msg)
        self.write(topic, ODOMETRY, stamp_ns, msg)

    def close(self) -> Path:
        """Finish the bag and move it to its final name; returns the path."""
        self._writer.close()
        if self.path.exists() and self.overwrite:
            shutil.rmtree(self.path)
        self._tmp.rename(self.path)
        shutil.rmtree(self._tmpdir, ignore_errors=True)
        return self.path

    def abort(self) -> None:
        """Drop the half-written bag."""
        try:
            self._writer.close()
        finally:
            shutil.rmtree(self._tmpdir, ignore_errors=True)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


class SimRunBag:
    """A driven run as a ROS 2 bag, step by step: ``add(stamp_ns, rgb, pose, velocity, command)`` per control step.

    Topics: the camera (``sensor_msgs/msg/Image`` rgb8 on ``camera_topic``, or JPEG ``CompressedImage`` on
    ``<camera_topic>/compressed``), ``nav_msgs/msg/Odometry`` (pose ``(x, y, yaw)``, velocity ``(v, omega)``) and
    the command sent, ``geometry_msgs/msg/Twist``. A context manager; the bag appears under ``path`` on exit.
    """

    def __init__(self, path: str | Path, *, camera_topic: str = "/camera/image_raw", odom_topic: str = "/odom",
                 cmd_topic: str = "/cmd_vel", compressed: bool = False, overwrite: bool = False) -> None:
        self.writer = BagWriter(path, overwrite=overwrite)
        self.camera_topic = camera_topic + "/compressed" if compressed else camera_topic
        self.odom_topic, self.cmd_topic, self.compressed = odom_topic, cmd_topic, compressed
        self.steps = 0

    def add(self, stamp_ns: int, rgb: np.ndarray, pose: Sequence[float], velocity: Sequence[float],
            command: Sequence[float]) -> None:
        if self.compressed:
            self.writer.compressed_image(self.camera_topic, stamp_ns, rgb)
        else:
            self.writer.image(self.camera_topic, stamp_ns, rgb)
        self.writer.odometry(self.odom_topic, stamp_ns, pose, velocity)
        self.writer.twist(self.cmd_topic, stamp_ns, *command)
        self.steps += 1

    def __enter__(self) -> SimRunBag:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.writer.__exit__(exc_type, exc, tb)


def write_sim_run(path: str | Path, stamps_ns: Sequence[int], frames: Sequence[np.ndarray],
                  poses: Sequence[Sequence[float]], velocities: Sequence[Sequence[float]],
                  commands: Sequence[Sequence[float]], **options) -> Path:
    """A driven run held in arrays as a ROS 2 bag (:class:`SimRunBag`; ``options`` are its keywords)."""
    n = len(stamps_ns)
    for name, seq in (("frames", frames), ("poses", poses), ("velocities", velocities), ("commands", commands)):
        if len(seq) != n:
            raise ValueError(f"write_sim_run: {len(seq)} {name} for {n} stamps")
    with SimRunBag(path, **options) as bag:
        for row in zip(stamps_ns, frames, poses, velocities, commands, strict=True):
            bag.add(*row)
    return Path(path)
