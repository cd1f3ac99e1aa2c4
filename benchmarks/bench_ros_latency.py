"""Latency from an image being published to the Twist it causes, over DDS (issue 6).

This process publishes 640x480 bgr8 images at 30 fps (a 5X5_250 marker 1 m ahead, so the
chase behaviour tracks and answers every frame), each stamped with its publish time; the
servo node runs in another process with ``twist_stamped: true``, whose header copies the
image stamp, so every TwistStamped is matched to its image. Reported: median and 99th
percentile of receive time - publish time, over >= 300 frames after a warm-up, next to
the servo core's own time per frame measured in this process on the same frames (the rest
is DDS transport, message conversion and scheduling).

    .venv/bin/python benchmarks/bench_ros_latency.py [--frames 450] [--fps 30]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from ros_helpers import NodeProcess, TestNode, ros_domain  # noqa: E402
from synthetic import Placed, pose_facing, render, test_camera  # noqa: E402

from markerservo.ros.servo_core import ServoConfig, ServoCore  # noqa: E402
from markerservo.ros.transport import use_large_image_profile  # noqa: E402


def frames(n: int = 8) -> list[np.ndarray]:
    """The marker 1 m ahead at slightly different positions (the law keeps answering)."""
    cam = test_camera()
    out = []
    for k in range(n):
        x = -0.25 + 0.05 * k
        gray = render([Placed("DICT_5X5_250", 0, 0.10, pose_facing(x, 0.0, 1.0))], cam)
        out.append(cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR))
    return out


def percentile(xs: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(xs), q))


def core_times(images: list[np.ndarray], n: int) -> list[float]:
    """ServoCore.on_image alone, in this process (no DDS, no conversion)."""
    core = ServoCore(ServoConfig(max_image_age=0.0), camera=test_camera())
    out = []
    for i in range(n):
        t0 = time.perf_counter()
        core.on_image(images[i % len(images)], "bgr", 1.0 + i / 30, 1.0 + i / 30)
        out.append(time.perf_counter() - t0)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=450, help="measured frames (>= 300)")
    ap.add_argument("--warmup", type=int, default=60, help="frames before measuring")
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument(
        "--default-transport",
        action="store_true",
        help="Fast DDS defaults (512 kB SHM segment): shows the frames lost without the profile",
    )
    args = ap.parse_args()
    env_extra = {"MARKERSERVO_FASTDDS_PROFILE": "0"} if args.default_transport else {}

    from geometry_msgs.msg import TwistStamped
    from sensor_msgs.msg import CameraInfo, Image
    from std_msgs.msg import String

    from markerservo.ros import convert, qos

    if not args.default_transport:
        use_large_image_profile()  # this process publishes the images: its writer too
    images = frames()
    cam = test_camera()
    servo_args = [
        "chase",
        "--ros-args",
        "-p",
        "twist_stamped:=true",
        "-p",
        "max_image_age:=0.0",  # measure every frame, however late
        "-p",
        "lost_target_timeout:=1000.0",
    ]
    total = args.warmup + args.frames
    sent: dict[int, float] = {}  # stamp ns -> publish time (s, ROS clock)
    got: dict[int, float] = {}
    twists: list[tuple[float, TwistStamped]] = []  # (arrival s, message)
    with (
        ros_domain() as env,
        NodeProcess("markerservo.ros.servo_node", servo_args, {**env, **env_extra}) as servo,
        TestNode("bench", env) as tn,
    ):
        pub_img = tn.publisher(Image, "/camera/image_raw", qos.sensor_qos())
        pub_info = tn.publisher(CameraInfo, "/camera/camera_info", qos.sensor_qos())
        clock = tn.node.get_clock()

        def on_twist(msg: TwistStamped) -> None:
            now = clock.now().nanoseconds
            key = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            twists.append((now * 1e-9, msg))
            if key in sent and key not in got:
                got[key] = now * 1e-9

        tn.node.create_subscription(TwistStamped, "/cmd_vel", on_twist, qos.command_qos())
        state = tn.collect(String, "/servo/state")
        msgs = [convert.numpy_to_image(im, "bgr8") for im in images]
        info = convert.model_to_camera_info(cam)
        # Wait for the servo to be up and calibrated: CameraInfo until it answers an image.

        def probe() -> None:
            t = clock.now()
            info.header = convert.make_header("camera_optical_frame", t.to_msg())
            pub_info.publish(info)
            m = msgs[0]
            m.header = convert.make_header("camera_optical_frame", t.to_msg())
            sent[t.nanoseconds] = t.nanoseconds * 1e-9
            pub_img.publish(m)

        if not tn.spin_until(lambda: bool(got), 30.0, step=probe, period=0.2, alive=servo.alive):
            print(servo.output()[-3000:])
            return 1
        sent.clear()
        got.clear()
        order: list[int] = []
        i = [0]

        def publish() -> None:
            if i[0] >= total:
                return
            t = clock.now()
            header = convert.make_header("camera_optical_frame", t.to_msg())
            m = msgs[i[0] % len(msgs)]
            m.header = header
            if i[0] % 30 == 0:
                info.header = header
                pub_info.publish(info)
            sent[t.nanoseconds] = t.nanoseconds * 1e-9
            order.append(t.nanoseconds)
            pub_img.publish(m)
            i[0] += 1

        tn.node.create_timer(1.0 / args.fps, publish)
        deadline = time.monotonic() + total / args.fps + 10.0
        while time.monotonic() < deadline and (i[0] < total or len(got) < len(order)):
            tn.executor.spin_once(timeout_sec=0.01)
            if i[0] >= total and time.monotonic() > deadline - 8.0:
                break  # everything published; what has not come back by now is lost
        # Watchdog: the stream has stopped; how long until a zero Twist arrives?
        t_last = sent[order[-1]] if order else 0.0

        def zero_after() -> float | None:
            for t, m in twists:
                tw = m.twist
                if t > t_last and tw.linear.x == tw.linear.y == tw.angular.z == 0.0:
                    return t - t_last
            return None

        tn.spin_until(lambda: zero_after() is not None, 5.0)
        watchdog_s = zero_after()
        measured = order[args.warmup :]
        lat = [(got[k] - sent[k]) * 1e3 for k in measured if k in got]
        lost = len(measured) - len(lat)
        last_state = json.loads(state.messages[-1].data) if state.messages else {}
    if len(lat) < 300:
        print(f"only {len(lat)} matched frames (lost {lost}); need >= 300")
    print(f"servo: {last_state.get('frames')} frames acted on, errors {last_state.get('errors')}")
    core = [t * 1e3 for t in core_times(images, len(measured))]
    h, w = images[0].shape[:2]
    transport = "Fast DDS defaults" if args.default_transport else "markerservo's Fast DDS profile"
    print(
        f"image published -> Twist received, {w}x{h} bgr8 at {args.fps:g} fps, servo 'chase', "
        f"{transport}:"
    )
    print(
        f"  latency  median {statistics.median(lat):6.1f} ms   p99 {percentile(lat, 99):6.1f} ms"
        f"   max {max(lat):6.1f} ms   over {len(lat)} frames ({lost} without a Twist)"
    )
    print(
        f"  core     median {statistics.median(core):6.1f} ms   p99 {percentile(core, 99):6.1f} ms"
        "   (ServoCore.on_image in-process: detection, pose, behaviour, limits)"
    )
    wd = "none within 5 s" if watchdog_s is None else f"{watchdog_s * 1e3:.0f} ms"
    print(f"  watchdog: last image published -> zero Twist received: {wd} (image_timeout 500 ms)")
    print(
        f"  ratio latency / core (median): {statistics.median(lat) / statistics.median(core):.2f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
