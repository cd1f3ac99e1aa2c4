"""The detector node over real DDS: a node subprocess, a test node publishing rendered images.

Each test runs in its own ROS domain on loopback (tests/ros_helpers.py); every wait is a
deadline loop around spin_once, and the node process is always stopped.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from markerservo.pose import angle_between
from tests.ros_helpers import NodeProcess, TestNode, requires_ros, ros_domain, ros_env
from tests.synthetic import Placed, pose_facing, render, test_camera

pytestmark = [pytest.mark.ros, requires_ros]

NODE = "markerservo.ros.detector_node"
WAIT = 60.0  # s; discovery plus the node's start-up (slow on a loaded 2-core machine); loops end as soon as ready
ARUCO = Placed("DICT_5X5_250", 7, 0.10, pose_facing(0.10, -0.05, 0.8, yaw=0.3))
APRIL = Placed("DICT_APRILTAG_36h11", 3, 0.05, pose_facing(-0.15, 0.06, 0.6, pitch=-0.2))
FRAME = "front_camera_optical_frame"


def _msgs() -> Any:
    from geometry_msgs.msg import PoseArray, PoseStamped
    from sensor_msgs.msg import CameraInfo, CompressedImage, Image
    from std_msgs.msg import String
    from visualization_msgs.msg import MarkerArray

    return PoseArray, PoseStamped, CameraInfo, CompressedImage, Image, String, MarkerArray


def _diagnostics_type() -> Any:
    """DiagnosticArray where diagnostic_msgs is installed, else the JSON String fallback."""
    try:
        from diagnostic_msgs.msg import DiagnosticArray
    except ImportError:
        from std_msgs.msg import String

        return String
    return DiagnosticArray


def _diag_fields(msg: Any) -> dict[str, Any]:
    if hasattr(msg, "data"):
        return dict(json.loads(msg.data))
    level = msg.status[0].level
    out: dict[str, Any] = {"level": level[0] if isinstance(level, bytes) else int(level)}
    for kv in msg.status[0].values:
        try:
            out[kv.key] = json.loads(kv.value)
        except ValueError:
            out[kv.key] = kv.value
    return out


def _position(pose: Any) -> np.ndarray:
    return np.array([pose.position.x, pose.position.y, pose.position.z])


def _assert_pose(pose: Any, truth: Placed, tol_m: float = 0.01, tol_deg: float = 3.0) -> None:
    from markerservo.ros.convert import msg_to_pose

    np.testing.assert_allclose(_position(pose), truth.T_cam_marker[:3, 3], atol=tol_m)
    T = msg_to_pose(pose)
    assert math.degrees(angle_between(T[:3, :3], truth.T_cam_marker[:3, :3])) < tol_deg


def _fail(proc: NodeProcess, what: str) -> None:
    pytest.fail(f"{what} within {WAIT} s; node output:\n{proc.output()[-3000:]}")


def test_poses_markers_dock_and_annotated_image_under_a_namespace(tmp_path: Path) -> None:
    from rclpy.qos import qos_profile_sensor_data

    from markerservo.ros import convert

    PoseArray, PoseStamped, CameraInfo, _Compressed, Image, String, MarkerArray = _msgs()
    params = tmp_path / "detector.yaml"
    params.write_text(
        "/**/markerservo_detector:\n"
        "  ros__parameters:\n"
        "    dictionaries: [DICT_5X5_250, apriltag_36h11]\n"
        "    marker_size: 0.05\n"
        "    marker_sizes: '7=0.1'\n"
        "    dock_marker_id: 7\n"
        "    diagnostics_period: 0.5\n"
    )
    cam = test_camera()
    rgb = cv2.cvtColor(render([ARUCO, APRIL], cam), cv2.COLOR_GRAY2RGB)
    with (
        ros_domain() as env,
        NodeProcess(
            NODE, ["--params-file", str(params), "--ros-args", "-r", "__ns:=/robot1"], env
        ) as proc,
        TestNode("probe", env) as tn,
    ):
        pub_img = tn.publisher(Image, "/robot1/camera/image_raw", qos_profile_sensor_data)
        pub_info = tn.publisher(CameraInfo, "/robot1/camera/camera_info", qos_profile_sensor_data)
        poses = tn.collect(PoseArray, "/robot1/markers/poses")
        leak = tn.collect(PoseArray, "/markers/poses")  # outside the namespace: must stay empty
        pose7 = tn.collect(PoseStamped, "/robot1/markers/pose_7")
        pose3 = tn.collect(PoseStamped, "/robot1/markers/pose_apriltag_36h11_3")
        dock = tn.collect(PoseStamped, "/robot1/detected_dock_pose")
        vis = tn.collect(MarkerArray, "/robot1/markers/visualization")
        annotated = tn.collect(Image, "/robot1/markers/image_annotated")
        detections = tn.collect(String, "/robot1/markers/detections")
        diag = tn.collect(_diagnostics_type(), "/robot1/markers/diagnostics")
        stamp = [0.0]

        def publish_frame() -> None:
            stamp[0] += 0.1
            header = convert.make_header(FRAME, 100.0 + stamp[0])
            pub_info.publish(convert.model_to_camera_info(cam, header))
            pub_img.publish(convert.numpy_to_image(rgb, "rgb8", header))

        def everything() -> bool:
            processed = any(_diag_fields(m)["frames_processed"] > 0 for m in diag.messages)
            return all(
                c.messages for c in (poses, pose7, pose3, dock, vis, annotated, detections)
            ) and (processed)

        if not tn.spin_until(everything, WAIT, step=publish_frame, alive=proc.alive):
            _fail(proc, "not every output arrived")

        arr = poses.messages[-1]
        assert arr.header.frame_id == FRAME and len(arr.poses) == 2
        _assert_pose(arr.poses[0], ARUCO)
        _assert_pose(arr.poses[1], APRIL)
        _assert_pose(pose7.messages[-1].pose, ARUCO)
        _assert_pose(pose3.messages[-1].pose, APRIL)
        assert pose7.messages[-1].header.frame_id == FRAME
        # The dock pose is marker 7's own frame (dock_frame: marker, for Nav2's defaults).
        d = dock.messages[-1]
        assert d.header.frame_id == FRAME
        _assert_pose(d.pose, ARUCO)
        # RViz markers: DELETEALL, then cube + label per marker, in the camera frame.
        ma = vis.messages[-1]
        assert len(ma.markers) == 5 and ma.markers[1].header.frame_id == FRAME
        assert sorted(m.text for m in ma.markers if m.text) == ["3", "7"]
        ann = annotated.messages[-1]
        img, _ = convert.image_to_numpy(ann)
        assert ann.encoding == "bgr8" and img.shape == rgb.shape
        assert np.any(img[:, :, 1].astype(int) - img[:, :, 0] > 100)  # green outlines drawn
        js = json.loads(detections.messages[-1].data)
        assert [m["frame"] for m in js["markers"]] == ["marker_7", "marker_apriltag_36h11_3"]
        assert not leak.messages
        assert proc.alive()


def test_trigger_service_switches_detection_off_and_on() -> None:
    """Nav2's detector_service_name client: one std_srvs/Trigger call stops, the next starts.

    No sleeps: the phases are told apart by image stamps. Images stamped 2000+ are sent only
    after the 'off' answer, so any output carrying such a stamp before the 'on' request is
    sent would be work done while disabled; the diagnostics (frames in, none processed, no
    errors) prove that the node did receive them meanwhile.
    """
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    from rclpy.qos import qos_profile_sensor_data
    from std_srvs.srv import Trigger

    from markerservo.ros import convert

    PoseArray, PoseStamped, CameraInfo, _Compressed, Image, _String, _MA = _msgs()
    cam = test_camera()
    gray = render([ARUCO], cam)
    args = ["--ros-args", "-r", "__ns:=/robot1", "-p", "marker_size:=0.1"]
    args += ["-p", "dock_marker_id:=7", "-p", "diagnostics_period:=0.3"]
    with ros_domain() as env, NodeProcess(NODE, args, env) as proc, TestNode("nav2", env) as tn:
        pub_img = tn.publisher(Image, "/robot1/camera/image_raw", qos_profile_sensor_data)
        pub_info = tn.publisher(CameraInfo, "/robot1/camera/camera_info", qos_profile_sensor_data)
        dock = tn.collect(PoseStamped, "/robot1/detected_dock_pose")
        poses = tn.collect(PoseArray, "/robot1/markers/poses")
        diag = tn.collect(_diagnostics_type(), "/robot1/markers/diagnostics")
        toggle = tn.node.create_client(Trigger, "/robot1/toggle_detection")
        set_params = tn.node.create_client(
            SetParameters, "/robot1/markerservo_detector/set_parameters"
        )

        def sender(base: float) -> Any:
            sent = [0]

            def send() -> None:
                sent[0] += 1
                header = convert.make_header(FRAME, base + 0.01 * sent[0])
                pub_info.publish(convert.model_to_camera_info(cam, header))
                pub_img.publish(convert.numpy_to_image(gray, "mono8", header))

            return send

        def call(client: Any, request: Any) -> Any:
            future = client.call_async(request)
            if not tn.spin_until(future.done, WAIT, alive=proc.alive):
                _fail(proc, f"no answer from {client.srv_name}")
            return future.result()

        def stamps_from(c: Any, lo: float, hi: float) -> list[float]:
            out = [convert.stamp_to_seconds(m.header.stamp) for m in c.messages]
            return [t for t in out if lo <= t < hi]

        # Enabled by default: dock poses flow, and the service is there.
        if not tn.spin_until(lambda: dock.messages, WAIT, step=sender(100.0), alive=proc.alive):
            _fail(proc, "no detected_dock_pose while enabled")
        if not tn.spin_until(toggle.service_is_ready, WAIT, alive=proc.alive):
            _fail(proc, "no toggle_detection service")

        # 1st call (Nav2's stopDetectionProcess): off.
        off = call(toggle, Trigger.Request())
        assert off.success, off.message
        assert off.message == "detection disabled (images are not processed)"
        seen = len(diag.messages)

        def skipped_images() -> bool:  # a report window: images in, none processed, no errors
            return any(
                f["frames_in"] >= 3 and f["frames_processed"] == 0 and not f["errors"]
                for f in map(_diag_fields, diag.messages[seen:])
            )

        send_off = sender(2000.0)
        if not tn.spin_until(skipped_images, WAIT, step=send_off, period=0.05, alive=proc.alive):
            _fail(proc, "no diagnostics window with images received and none processed")
        dock_while_off = len(dock.messages)
        # Nothing was made of the images sent while off (the 'on' request is not sent yet).
        assert stamps_from(dock, 2000.0, 3000.0) == []
        assert stamps_from(poses, 2000.0, 3000.0) == []

        # 2nd call (startDetectionProcess): on again; poses of new images arrive.
        on = call(toggle, Trigger.Request())
        assert on.success and on.message == "detection enabled"

        def fresh_dock() -> bool:
            return bool(stamps_from(dock, 3000.0, 4000.0))

        if not tn.spin_until(fresh_dock, WAIT, step=sender(3000.0), alive=proc.alive):
            _fail(proc, "no detected_dock_pose after switching detection back on")
        assert len(dock.messages) > dock_while_off
        last = dock.messages[-1]
        assert last.header.frame_id == FRAME
        _assert_pose(last.pose, ARUCO)

        # The parameter is the same state: set it off, and the next Trigger turns it on.
        request = SetParameters.Request(
            parameters=[Parameter("detection_enabled", value=False).to_parameter_msg()]
        )
        (result,) = call(set_params, request).results
        assert result.successful, result.reason
        again = call(toggle, Trigger.Request())
        assert again.success and again.message == "detection enabled"
        log = proc.output()
        assert "detection disabled (images are not processed)" in log
        assert "toggled by /robot1/toggle_detection" in log
        assert proc.alive() and "Traceback" not in log


def test_malformed_images_are_logged_and_the_node_keeps_answering() -> None:
    from rclpy.qos import qos_profile_sensor_data

    from markerservo.ros import convert

    PoseArray, _PS, CameraInfo, _Compressed, Image, _String, _MA = _msgs()
    cam = test_camera()
    gray = render([ARUCO], cam)
    args = ["--ros-args", "-p", "marker_size:=0.1", "-p", "diagnostics_period:=0.5"]
    with ros_domain() as env, NodeProcess(NODE, args, env) as proc, TestNode("probe", env) as tn:
        pub_img = tn.publisher(Image, "/camera/image_raw", qos_profile_sensor_data)
        pub_info = tn.publisher(CameraInfo, "/camera/camera_info", qos_profile_sensor_data)
        poses = tn.collect(PoseArray, "/markers/poses")
        diag = tn.collect(_diagnostics_type(), "/markers/diagnostics")

        def send(sec: float, frame: str = FRAME, mangle: str = "") -> None:
            header = convert.make_header(frame, sec)
            pub_info.publish(convert.model_to_camera_info(cam, header))
            msg = convert.numpy_to_image(gray, "mono8", header)
            if mangle == "step":
                msg.step = msg.width - 1
            elif mangle == "truncated":
                msg.data = msg.data[: len(msg.data) // 2]
            pub_img.publish(msg)

        def answered(sec: float) -> bool:
            return any(convert.stamp_to_seconds(m.header.stamp) == sec for m in poses.messages)

        # Discovery: keep sending bad-then-good pairs until the good ones are answered.
        t = [1.0]

        def pair() -> None:
            t[0] += 1.0
            send(t[0], mangle="step")
            send(t[0] + 0.5)

        if not tn.spin_until(lambda: poses.messages, WAIT, step=pair, alive=proc.alive):
            _fail(proc, "no PoseArray after bad+good image pairs")
        # and the diagnostics topic is matched too (discovery is per topic; a period's error
        # counts published before it would be lost: the topic is volatile)
        if not tn.spin_until(lambda: diag.messages, WAIT, alive=proc.alive):
            _fail(proc, "no diagnostics")

        def errors(kind: str) -> int:
            return sum(_diag_fields(m)["errors"].get(kind, 0) for m in diag.messages)

        # Connected. Best effort may drop a sample, so each malformed image (followed by a
        # good one) is re-sent until the node logged its error and answered the good one.
        for k, (frame, mangle, expected) in enumerate(
            (
                ("", "", "header.frame_id is empty"),
                (FRAME, "truncated", "is truncated"),
                (FRAME, "step", "smaller than one row"),
            ),
            start=1,
        ):
            _bad_then_good(tn, proc, send, answered, 1000.0 * k, frame, mangle, expected)
            assert len(poses.messages[-1].poses) == 1
            _assert_pose(poses.messages[-1].poses[0], ARUCO)
        if not tn.spin_until(
            lambda: errors("bad_image") >= 2 and errors("no_frame_id") >= 1, WAIT, alive=proc.alive
        ):
            _fail(proc, "diagnostics did not count the malformed images")
        assert proc.alive()
        assert proc.stop() == 0  # a clean shutdown on SIGINT
        log = proc.output()
        assert "image step 639 is smaller than one row" in log
        assert "Traceback" not in log


def _bad_then_good(
    tn: TestNode,
    proc: NodeProcess,
    send: Any,
    answered: Any,
    base: float,
    frame: str,
    mangle: str,
    expected: str,
) -> None:
    """Send malformed-then-good pairs until ``expected`` is logged and a good one answered."""
    sent: list[float] = []

    def pair() -> None:
        bad = base + len(sent)
        send(bad, frame, mangle)
        send(bad + 0.5)
        sent.append(bad)

    def seen() -> bool:
        return expected in proc.output() and any(answered(b + 0.5) for b in sent)

    if not tn.spin_until(seen, WAIT, step=pair, period=0.3, alive=proc.alive):
        _fail(proc, f"no '{expected}' error or no answer to the good image after it")
    assert not any(answered(b) for b in sent)  # the malformed ones were skipped


def test_cli_compressed_input_with_a_camera_file(tmp_path: Path) -> None:
    from rclpy.qos import qos_profile_sensor_data

    from markerservo.ros import convert

    PoseArray, _PS, _CI, CompressedImage, _Image, _String, _MA = _msgs()
    cam = test_camera()
    cam_file = tmp_path / "camera.yaml"
    cam.save(cam_file)
    bgr = cv2.cvtColor(render([ARUCO], cam), cv2.COLOR_GRAY2BGR)
    args = [  # through the CLI: unknown options pass to rclpy.init
        "ros",
        "detector",
        "--ros-args",
        "-p",
        "compressed:=true",
        "-p",
        f"camera_file:={cam_file}",
        "-p",
        "marker_size:=0.1",
        "-p",
        "image_topic:=front/image_raw",
        "-p",
        "diagnostics_period:=0.3",
    ]
    with (
        ros_domain() as env,
        NodeProcess("markerservo", args, env) as proc,
        TestNode("probe", env) as tn,
    ):
        pub = tn.publisher(CompressedImage, "/front/image_raw/compressed", qos_profile_sensor_data)
        poses = tn.collect(PoseArray, "/markers/poses")
        diag = tn.collect(_diagnostics_type(), "/markers/diagnostics")

        def send() -> None:
            pub.publish(convert.numpy_to_compressed(bgr, "png", convert.make_header(FRAME, 5.0)))

        # No input yet: diagnostics warn. Then images flow and they turn OK (level 0): the
        # change of log severity between reports must not stop the node.
        if not tn.spin_until(lambda: diag.messages, WAIT, alive=proc.alive):
            _fail(proc, "no diagnostics")
        assert _diag_fields(diag.messages[0])["frames_in"] == 0

        def healthy() -> bool:
            return bool(poses.messages) and any(
                _diag_fields(m)["level"] == 0 for m in diag.messages
            )

        if not tn.spin_until(healthy, WAIT, step=send, alive=proc.alive):
            _fail(proc, "no PoseArray / healthy diagnostics for a CompressedImage")
        arr = poses.messages[-1]
        assert arr.header.frame_id == FRAME and len(arr.poses) == 1
        _assert_pose(arr.poses[0], ARUCO)
        n = len(diag.messages)
        if not tn.spin_until(lambda: len(diag.messages) > n + 1, WAIT, alive=proc.alive):
            _fail(proc, "diagnostics stopped")
        assert proc.alive() and "Traceback" not in proc.output()


def test_cli_reports_user_errors_in_one_line(tmp_path: Path) -> None:
    missing = tmp_path / "missing.yaml"
    run = subprocess.run(
        [sys.executable, "-m", "markerservo", "ros", "detector", "--params-file", str(missing)],
        env=ros_env(),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert run.returncode == 1
    assert f"params file {missing} does not exist" in run.stderr
    bad = subprocess.run(
        [sys.executable, "-m", NODE, "--ros-args", "-p", "marker_size:=1"],
        env=ros_env(),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 1 and "write 1.0, not 1" in bad.stderr
