"""Record a run as ROS 2 messages in one MCAP file (Foxglove opens it), without rclpy.

Serialised by ``rosbags`` (pure Python, the ``ros`` extra) with its ROS 2 Jazzy type
store, written through ``rosbags.rosbag2.Writer`` with the MCAP storage plugin: the file
embeds each message definition, so Foxglove Studio and ``ros2 bag`` read it directly.

    rec = McapRecorder("run.mcap")
    rec.camera_info(t, "/camera/camera_info", model, "front_optical_frame")
    rec.image(t, "/camera/image_raw", bgr, "front_optical_frame")
    rec.poses(t, "/markers/poses", "front_optical_frame", [T_cam_marker, ...])
    rec.twist(t, "/cmd_vel", command)
    rec.string(t, "/servo/state", json.dumps(state))
    rec.close()

``t`` is the message time in seconds (sim time is fine: the log then starts at 0); it
becomes both the log time and ``header.stamp``. rosbag2 writes a bag *directory*; the
recorder writes it beside ``path`` and moves the ``.mcap`` file out, so ``path`` is one
plain file as users expect.
"""

from __future__ import annotations

import contextlib
import math
import shutil
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from markerservo.camera import CameraModel
from markerservo.errors import MarkerServoError
from markerservo.messages import Command

try:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
except ImportError as _exc:  # pragma: no cover - only without the ros extra
    raise MarkerServoError(
        f"recording MCAP needs the rosbags library ({_exc}); "
        "install the ros extra: pip install 'markerservo[ros]'"
    ) from _exc

TYPES = {
    "image": "sensor_msgs/msg/Image",
    "camera_info": "sensor_msgs/msg/CameraInfo",
    "poses": "geometry_msgs/msg/PoseArray",
    "twist": "geometry_msgs/msg/Twist",
    "string": "std_msgs/msg/String",
}


class McapRecorder:
    """One MCAP file of ROS 2 messages; one connection per topic (its type fixed)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if self.path.suffix != ".mcap":
            raise MarkerServoError(f"record file must end in .mcap, got {self.path}")
        if self.path.exists():
            raise MarkerServoError(f"{self.path} exists already; remove it or choose another")
        self._dir = self.path.with_name(self.path.name + ".bagdir")
        if self._dir.exists():
            shutil.rmtree(self._dir)
        self.ts = get_typestore(Stores.ROS2_JAZZY)
        self._writer = Writer(self._dir, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._conns: dict[str, tuple[Any, str]] = {}
        self.counts: dict[str, int] = {}
        self.closed = False

    # --- helpers ------------------------------------------------------------------------
    def _t(self, name: str) -> Any:
        return self.ts.types[name]

    def _header(self, t: float, frame_id: str) -> Any:
        if not (math.isfinite(t) and t >= 0):
            raise MarkerServoError(f"record time must be finite and >= 0 s, got {t}")
        ns = round(t * 1e9)
        Time = self._t("builtin_interfaces/msg/Time")
        return self._t("std_msgs/msg/Header")(
            stamp=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), frame_id=frame_id
        )

    def _write(self, topic: str, kind: str, t: float, msg: Any) -> None:
        if self.closed:
            raise MarkerServoError("McapRecorder is closed")
        msgtype = TYPES[kind]
        entry = self._conns.get(topic)
        if entry is None:
            conn = self._writer.add_connection(topic, msgtype, typestore=self.ts)
            entry = self._conns[topic] = (conn, msgtype)
        elif entry[1] != msgtype:
            raise MarkerServoError(f"topic {topic} is {entry[1]}, cannot also record {msgtype}")
        data = self.ts.serialize_cdr(msg, msgtype)
        self._writer.write(entry[0], round(t * 1e9), data)
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def _pose(self, T: NDArray[Any]) -> Any:
        T = np.asarray(T, dtype=np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise MarkerServoError(f"a pose must be a finite 4x4 transform, got shape {T.shape}")
        x, y, z, w = Rotation.from_matrix(T[:3, :3]).as_quat()
        return self._t("geometry_msgs/msg/Pose")(
            position=self._t("geometry_msgs/msg/Point")(x=T[0, 3], y=T[1, 3], z=T[2, 3]),
            orientation=self._t("geometry_msgs/msg/Quaternion")(x=x, y=y, z=z, w=w),
        )

    # --- public API ---------------------------------------------------------------------
    def image(self, t: float, topic: str, bgr: NDArray[np.uint8], frame_id: str = "camera") -> None:
        """A BGR (HxWx3) or gray (HxW) uint8 image as sensor_msgs/Image bgr8 / mono8."""
        img = np.ascontiguousarray(bgr)
        if img.dtype != np.uint8 or img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] != 3):
            raise MarkerServoError(f"image must be HxW or HxWx3 uint8, got {img.shape} {img.dtype}")
        ch = 1 if img.ndim == 2 else 3
        msg = self._t("sensor_msgs/msg/Image")(
            header=self._header(t, frame_id),
            height=img.shape[0],
            width=img.shape[1],
            encoding="mono8" if ch == 1 else "bgr8",
            is_bigendian=0,
            step=img.shape[1] * ch,
            data=img.reshape(-1),
        )
        self._write(topic, "image", t, msg)

    def camera_info(self, t: float, topic: str, model: CameraModel, frame_id: str) -> None:
        """The camera model as sensor_msgs/CameraInfo (R = I, P = [K | 0])."""
        if model.model == "fisheye":
            dm, d = "equidistant", model.dist
        elif model.dist.size == 8:
            dm, d = "rational_polynomial", model.dist
        else:
            dm, d = "plumb_bob", np.pad(model.dist, (0, max(0, 5 - model.dist.size)))
        roi = self._t("sensor_msgs/msg/RegionOfInterest")(
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        )
        msg = self._t("sensor_msgs/msg/CameraInfo")(
            header=self._header(t, frame_id),
            height=int(model.height or 0),
            width=int(model.width or 0),
            distortion_model=dm,
            d=np.asarray(d, dtype=np.float64),
            k=model.K.reshape(-1).astype(np.float64),
            r=np.eye(3).reshape(-1),
            p=np.hstack([model.K, np.zeros((3, 1))]).reshape(-1),
            binning_x=0,
            binning_y=0,
            roi=roi,
        )
        self._write(topic, "camera_info", t, msg)

    def poses(
        self, t: float, topic: str, frame_id: str, transforms: Sequence[NDArray[Any]]
    ) -> None:
        """4x4 transforms (e.g. T_cam_marker) as geometry_msgs/PoseArray in ``frame_id``."""
        msg = self._t("geometry_msgs/msg/PoseArray")(
            header=self._header(t, frame_id), poses=[self._pose(T) for T in transforms]
        )
        self._write(topic, "poses", t, msg)

    def twist(self, t: float, topic: str, cmd: Command) -> None:
        """A Command as geometry_msgs/Twist (a non-finite one is refused)."""
        if not cmd.is_finite():
            raise MarkerServoError(f"refusing to record a non-finite command {cmd}")
        V = self._t("geometry_msgs/msg/Vector3")
        msg = self._t("geometry_msgs/msg/Twist")(
            linear=V(x=float(cmd.v), y=float(cmd.vy), z=0.0), angular=V(x=0.0, y=0.0, z=cmd.w)
        )
        self._write(topic, "twist", t, msg)

    def string(self, t: float, topic: str, text: str) -> None:
        """std_msgs/String (JSON state, detections, events)."""
        self._write(topic, "string", t, self._t("std_msgs/msg/String")(data=str(text)))

    def close(self) -> Path:
        """Finish the file; returns its path. Safe to call twice."""
        if self.closed:
            return self.path
        self.closed = True
        self._writer.close()
        inner = self._dir / f"{self._dir.name}.mcap"
        inner.replace(self.path)
        shutil.rmtree(self._dir, ignore_errors=True)
        return self.path

    def discard(self) -> None:
        """Give up a recording that cannot be finished (a full disk): remove its files."""
        self.closed = True
        with contextlib.suppress(Exception):
            self._writer.close()
        shutil.rmtree(self._dir, ignore_errors=True)
        self.path.unlink(missing_ok=True)

    def __enter__(self) -> McapRecorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
