"""Images from ROS bags: ROS 1 ``.bag``, rosbag2 folders / ``.db3`` (sqlite3) / ``.mcap``.

Read with ``rosbags`` (pure Python: no ROS install and no rclpy, so ``markerservo detect``
works on a laptop without ROS). ``sensor_msgs/Image`` and ``sensor_msgs/CompressedImage``
(jpeg/png) are decoded here; the Image layout is the documented one (``step`` padding,
``is_bigendian``), as ``markerservo.ros.convert`` does for live messages, rewritten because
that module needs rclpy's message classes. Images come out BGR (colour) or gray, as
``cv2.imread`` gives them, so the detect pipeline treats them like image files.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from markerservo.errors import MarkerServoError

IMAGE_TYPES = frozenset(
    {
        "sensor_msgs/msg/Image",
        "sensor_msgs/msg/CompressedImage",
        "sensor_msgs/Image",
        "sensor_msgs/CompressedImage",
    }
)
BAG_SUFFIXES = frozenset({".bag", ".mcap", ".db3"})

# encoding -> (channels, dtype, cv2 conversion to BGR or None)
_ENCODINGS: dict[str, tuple[int, type[np.generic], int | None]] = {
    "rgb8": (3, np.uint8, cv2.COLOR_RGB2BGR),
    "bgr8": (3, np.uint8, None),
    "rgba8": (4, np.uint8, cv2.COLOR_RGBA2BGR),
    "bgra8": (4, np.uint8, cv2.COLOR_BGRA2BGR),
    "mono8": (1, np.uint8, None),
    "8uc1": (1, np.uint8, None),
    "8uc3": (3, np.uint8, None),
    "mono16": (1, np.uint16, None),
    "16uc1": (1, np.uint16, None),
    "bayer_rggb8": (1, np.uint8, cv2.COLOR_BayerRG2BGR),
    "bayer_bggr8": (1, np.uint8, cv2.COLOR_BayerBG2BGR),
    "bayer_gbrg8": (1, np.uint8, cv2.COLOR_BayerGB2BGR),
    "bayer_grbg8": (1, np.uint8, cv2.COLOR_BayerGR2BGR),
}


def is_bag(path: str | Path) -> bool:
    """A ROS 1 bag, a rosbag2 storage file, or a rosbag2 folder (with metadata.yaml)."""
    p = Path(path)
    if p.is_dir():
        return (p / "metadata.yaml").is_file()
    return p.is_file() and p.suffix.lower() in BAG_SUFFIXES


def _rosbags() -> tuple[Any, Any]:
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError as exc:
        raise MarkerServoError(
            f"reading ROS bags needs the rosbags library ({exc}); "
            "install it: pip install rosbags (or pip install 'markerservo[ros]')"
        ) from exc
    return AnyReader, get_typestore(Stores.ROS2_JAZZY)


def _open(path: str | Path) -> Any:
    AnyReader, typestore = _rosbags()
    try:
        return AnyReader([Path(path)], default_typestore=typestore)
    except Exception as exc:  # rosbags raises several unrelated types for a bad file
        raise MarkerServoError(f"cannot open {path} as a ROS bag: {exc}") from exc


@dataclass(frozen=True)
class BagTopic:
    """The image topic of a bag that ``detect`` reads, and how many messages it has."""

    path: str
    topic: str
    msgtype: str
    count: int
    duration_s: float

    @property
    def fps(self) -> float | None:
        return (
            (self.count - 1) / self.duration_s if self.count > 1 and self.duration_s > 0 else None
        )


def image_topics(path: str | Path) -> dict[str, tuple[str, int]]:
    """Image topics of a bag: topic -> (message type, message count)."""
    with _open(path) as reader:
        return {
            c.topic: (c.msgtype, c.msgcount) for c in reader.connections if c.msgtype in IMAGE_TYPES
        }


def select_topic(path: str | Path, topic: str | None) -> BagTopic:
    """The image topic to read: ``topic``, or the only image topic. Errors list the choices."""
    with _open(path) as reader:
        conns = [c for c in reader.connections if c.msgtype in IMAGE_TYPES]
        names = sorted({c.topic for c in conns})
        if topic is None:
            if len(names) != 1:
                raise MarkerServoError(
                    f"{path} has {'no' if not names else len(names)} image topics"
                    + (f" ({', '.join(names)}); choose one with --topic" if names else "")
                )
            topic = names[0]
        chosen = [c for c in conns if c.topic == topic]
        if not chosen:
            others = {c.topic: c.msgtype for c in reader.connections}
            if topic in others:
                raise MarkerServoError(
                    f"topic {topic} in {path} is {others[topic]}, not an image; "
                    f"image topics: {', '.join(names) or 'none'}"
                )
            raise MarkerServoError(
                f"{path} has no topic {topic}; image topics: {', '.join(names) or 'none'}"
            )
        duration = 1e-9 * (reader.end_time - reader.start_time) if reader.connections else 0.0
        return BagTopic(
            str(path),
            topic,
            chosen[0].msgtype,
            sum(c.msgcount for c in chosen),
            duration,
        )


def _buffer(data: Any) -> NDArray[np.uint8]:
    """A uint8[] field (rosbags gives a NumPy array; bytes or a list also work)."""
    if isinstance(data, bytes | bytearray | memoryview):
        return np.frombuffer(data, dtype=np.uint8)
    return np.ascontiguousarray(data, dtype=np.uint8).reshape(-1)


def image_to_bgr(msg: Any) -> NDArray[Any]:
    """sensor_msgs/Image fields -> BGR (HxWx3) or gray (HxW) array; MarkerServoError if bad."""
    name = str(msg.encoding).lower()
    if name not in _ENCODINGS:
        raise MarkerServoError(
            f"unsupported image encoding {msg.encoding!r}; supported: {', '.join(_ENCODINGS)}"
        )
    ch, dtype, conv = _ENCODINGS[name]
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    if h <= 0 or w <= 0:
        raise MarkerServoError(f"image has no pixels ({w}x{h})")
    size = np.dtype(dtype).itemsize
    row = w * ch * size
    buf = _buffer(msg.data)
    if step < row or buf.size != step * h:
        raise MarkerServoError(
            f"image data is {buf.size} bytes for step {step} x height {h} and rows of {row} "
            f"bytes ({msg.encoding} {w}x{h}): the message is truncated or its step is wrong"
        )
    dt = np.dtype(dtype)
    if size > 1:
        dt = dt.newbyteorder(">" if msg.is_bigendian else "<")
    img = np.ascontiguousarray(buf.reshape(h, step)[:, :row]).view(dt).reshape(h, w, ch)
    img = img.astype(dtype, copy=False)
    out = img[:, :, 0] if ch == 1 else img
    if conv is not None:
        out = cv2.cvtColor(np.ascontiguousarray(out), conv)
    return np.ascontiguousarray(out)


def compressed_to_bgr(msg: Any) -> NDArray[Any]:
    """sensor_msgs/CompressedImage (jpeg/png) -> BGR or gray via cv2.imdecode."""
    if "compresseddepth" in str(msg.format).lower():
        raise MarkerServoError(f"CompressedImage format {msg.format!r} is a depth image")
    buf = _buffer(msg.data)
    img = cv2.imdecode(buf, cv2.IMREAD_ANYDEPTH | cv2.IMREAD_ANYCOLOR) if buf.size else None
    if img is None:
        raise MarkerServoError(f"cannot decode CompressedImage ({msg.format!r}, {buf.size} bytes)")
    return np.asarray(img)


def iter_bag_images(
    path: str | Path, topic: str, max_frames: int | None = None
) -> Iterator[tuple[int, float, NDArray[Any] | None, str]]:
    """(index, header stamp s, image or None, error) for each message on ``topic``."""
    with _open(path) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        for i, (conn, t_ns, raw) in enumerate(reader.messages(connections=conns)):
            if max_frames is not None and i >= max_frames:
                return
            try:
                msg = reader.deserialize(raw, conn.msgtype)
            except Exception as exc:  # a corrupt record: report it, read on
                yield i, 1e-9 * t_ns, None, f"cannot deserialise {conn.msgtype}: {exc}"
                continue
            stamp = float(msg.header.stamp.sec) + 1e-9 * float(msg.header.stamp.nanosec)
            try:
                if conn.msgtype.endswith("CompressedImage"):
                    img = compressed_to_bgr(msg)
                else:
                    img = image_to_bgr(msg)
            except MarkerServoError as exc:
                yield i, stamp, None, str(exc)
                continue
            yield i, stamp, img, ""
