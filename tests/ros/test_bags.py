"""``markerservo detect`` on ROS bags: ROS 1 .bag, rosbag2 sqlite3 and MCAP (rosbags, no rclpy).

Bags are written here with rosbags' own writers, holding rendered markers as
sensor_msgs/Image (bgr8, rgb8 with row padding, mono8) and CompressedImage (png), plus a
non-image topic; detect must find the right ids frame by frame on the chosen topic.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from tests.synthetic import Placed, pose_facing, render

pytest.importorskip("rosbags", reason="rosbags is in the ros extra")

from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from markerservo.cli import main as cli_main
from markerservo.errors import MarkerServoError
from markerservo.ros.bags import image_to_bgr, is_bag
from markerservo.sources import iter_frames, open_sources

TOPIC = "/camera/image_raw"
IDS = [3, None, 7, 11]  # per frame; None: no marker in view
STAMP0 = 1_700_000_000.0


def frames() -> list[np.ndarray]:
    out = []
    for mid in IDS:
        ms = [] if mid is None else [Placed("DICT_5X5_250", mid, 0.1, pose_facing(0.02, 0, 0.7))]
        out.append(cv2.cvtColor(render(ms), cv2.COLOR_GRAY2BGR))
    return out


def _header(ts: Any, ns: int, i: int) -> Any:
    T = ts.types
    kw: dict[str, Any] = {"frame_id": "camera_optical_frame"}
    if "seq" in T["std_msgs/msg/Header"].__dataclass_fields__:  # ROS 1
        kw["seq"] = i
    stamp = T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
    return T["std_msgs/msg/Header"](stamp=stamp, **kw)


def image_msg(ts: Any, bgr: np.ndarray, i: int, encoding: str, pad: int = 0) -> Any:
    T = ts.types
    if encoding == "rgb8":
        arr = bgr[:, :, ::-1]
    elif encoding == "mono8":
        arr = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    else:
        arr = bgr
    h, w = arr.shape[:2]
    row = arr.reshape(h, -1)
    if pad:
        row = np.hstack([row, np.full((h, pad), 255, np.uint8)])  # garbage in the padding
    ns = round((STAMP0 + i / 10) * 1e9)
    header = _header(ts, ns, i)
    return T["sensor_msgs/msg/Image"](
        header=header,
        height=h,
        width=w,
        encoding=encoding,
        is_bigendian=0,
        step=row.shape[1],
        data=np.ascontiguousarray(row).reshape(-1),
    ), ns


def compressed_msg(ts: Any, bgr: np.ndarray, i: int) -> Any:
    T = ts.types
    ns = round((STAMP0 + i / 10) * 1e9)
    ok, buf = cv2.imencode(".png", bgr)
    assert ok
    header = _header(ts, ns, i)
    return T["sensor_msgs/msg/CompressedImage"](
        header=header, format="bgr8; png compressed bgr8", data=buf.reshape(-1)
    ), ns


def write_rosbag2(path: Path, storage: StoragePlugin, encoding: str = "bgr8", pad: int = 0) -> Path:
    ts = get_typestore(Stores.ROS2_JAZZY)
    with Writer(path, version=9, storage_plugin=storage) as w:
        img = w.add_connection(TOPIC, "sensor_msgs/msg/Image", typestore=ts)
        comp = w.add_connection(
            TOPIC + "/compressed", "sensor_msgs/msg/CompressedImage", typestore=ts
        )
        other = w.add_connection("/chatter", "std_msgs/msg/String", typestore=ts)
        for i, f in enumerate(frames()):
            msg, ns = image_msg(ts, f, i, encoding, pad)
            w.write(img, ns, ts.serialize_cdr(msg, "sensor_msgs/msg/Image"))
            cmsg, _ = compressed_msg(ts, f, i)
            w.write(comp, ns, ts.serialize_cdr(cmsg, "sensor_msgs/msg/CompressedImage"))
            s = ts.types["std_msgs/msg/String"](data=f"frame {i}")
            w.write(other, ns, ts.serialize_cdr(s, "std_msgs/msg/String"))
    return path


def write_rosbag1(path: Path) -> Path:
    ts = get_typestore(Stores.ROS1_NOETIC)
    with Writer1(path) as w:
        img = w.add_connection(TOPIC, "sensor_msgs/msg/Image", typestore=ts)
        for i, f in enumerate(frames()):
            msg, ns = image_msg(ts, f, i, "rgb8", pad=6)
            w.write(img, ns, ts.serialize_ros1(msg, "sensor_msgs/msg/Image"))
    return path


def main(argv: list[str]) -> int:
    try:
        return cli_main(argv)
    except SystemExit as exc:
        return int(exc.code or 0)


def detect_ids(bag: Path, tmp_path: Path, *extra: str) -> list[dict[str, Any]]:
    out = tmp_path / f"{bag.name}.jsonl"
    assert main(["detect", str(bag), *extra, "--json", str(out)]) == 0
    return [json.loads(line) for line in out.read_text().splitlines()]


def ids_of(recs: list[dict[str, Any]]) -> list[int | None]:
    return [r["detections"][0]["id"] if r["detections"] else None for r in recs]


@pytest.mark.parametrize(
    ("storage", "encoding", "pad"),
    [(StoragePlugin.SQLITE3, "bgr8", 0), (StoragePlugin.MCAP, "rgb8", 4)],
)
def test_detect_reads_rosbag2_folders(
    tmp_path: Path, storage: StoragePlugin, encoding: str, pad: int
) -> None:
    bag = write_rosbag2(tmp_path / f"bag_{storage.name.lower()}", storage, encoding, pad)
    assert is_bag(bag)
    recs = detect_ids(bag, tmp_path, "--topic", TOPIC)
    assert ids_of(recs) == IDS
    assert [r["frame"] for r in recs] == [0, 1, 2, 3]
    assert recs[2]["stamp"] == pytest.approx(STAMP0 + 0.2, abs=1e-6)  # the header stamp
    comp = detect_ids(bag, tmp_path, "--topic", TOPIC + "/compressed")
    assert ids_of(comp) == IDS


def test_detect_reads_a_bare_mcap_and_db3_file(tmp_path: Path) -> None:
    for storage, ext in ((StoragePlugin.MCAP, "mcap"), (StoragePlugin.SQLITE3, "db3")):
        bag = write_rosbag2(tmp_path / f"b_{ext}", storage)
        (storage_file,) = bag.glob(f"*.{ext}")
        assert ids_of(detect_ids(storage_file, tmp_path, "-t", TOPIC)) == IDS


def test_detect_reads_ros1_bags(tmp_path: Path) -> None:
    bag = write_rosbag1(tmp_path / "run.bag")
    # one image topic: --topic may be left out
    assert ids_of(detect_ids(bag, tmp_path)) == IDS


def test_topic_errors_name_the_choices(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = write_rosbag2(tmp_path / "b", StoragePlugin.MCAP)
    with pytest.raises(MarkerServoError, match=r"2 image topics .*choose one with --topic"):
        open_sources([str(bag)])
    with pytest.raises(MarkerServoError, match=r"/chatter .* std_msgs/msg/String, not an image"):
        open_sources([str(bag)], "/chatter")
    with pytest.raises(MarkerServoError, match=f"no topic /nope; image topics: {TOPIC}"):
        open_sources([str(bag)], "/nope")
    assert main(["detect", str(bag), "--topic", "/nope"]) == 1
    assert "image topics" in capsys.readouterr().err
    png = tmp_path / "x.png"
    cv2.imwrite(str(png), frames()[0])
    with pytest.raises(MarkerServoError, match="--topic is for ROS bags"):
        open_sources([str(png)], TOPIC)


def test_frames_carry_count_and_bad_messages_are_skipped(tmp_path: Path) -> None:
    (src,) = open_sources([str(write_rosbag2(tmp_path / "b", StoragePlugin.SQLITE3))], TOPIC)
    assert src.kind == "bag" and src.frame_count == 4 and src.fps == pytest.approx(10.0)
    got = list(iter_frames([src], max_frames=2))
    assert [f.index for f in got] == [0, 1]

    ts = get_typestore(Stores.ROS2_JAZZY)
    msg, _ = image_msg(ts, frames()[0], 0, "bgr8")
    msg.step = 100  # shorter than a row
    with pytest.raises(MarkerServoError, match="step"):
        image_to_bgr(msg)
    msg, _ = image_msg(ts, frames()[0], 0, "yuv422")
    with pytest.raises(MarkerServoError, match="unsupported image encoding"):
        image_to_bgr(msg)
    mono, _ = image_msg(ts, frames()[0], 0, "mono8")
    assert image_to_bgr(mono).shape == (480, 640)


def test_without_rosbags_a_bag_is_one_clear_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    bag = write_rosbag2(tmp_path / "b", StoragePlugin.MCAP)
    monkeypatch.setitem(sys.modules, "rosbags.highlevel", None)  # import now fails
    with pytest.raises(MarkerServoError, match=r"needs the rosbags library.*pip install rosbags"):
        open_sources([str(bag)], TOPIC)
