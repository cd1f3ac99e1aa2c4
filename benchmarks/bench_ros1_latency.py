"""Latency from an image to the Twist it causes over ROS 1 TCPROS, beside ROS 2 (issue 17).

One invocation measures both, interleaved (ROS 1, ROS 2, ROS 1, ROS 2 ... ``--rounds``):

- ROS 1: a real roscore on a free port, ``markerservo ros1 servo chase`` (TwistStamped,
  whose header copies the image stamp) in one process, and this script's ``--worker`` in
  another: it publishes 640x480 bgr8 images at 30 fps (a 5X5_250 marker 1 m ahead, so chase
  answers every frame), stamped with their publish time, and matches each TwistStamped to
  its image. ROS 1 messages share names with ROS 2's, so the worker is its own process.
- ROS 2: ``benchmarks/bench_ros_latency.py`` (the same images, rate and servo over DDS),
  its figures parsed from its output.

Reported per round and pooled: median and 99th percentile of receive - publish time over
>= 300 frames after a warm-up, frames lost, the watchdog's zero Twist after the last image.

    .venv/bin/python benchmarks/bench_ros1_latency.py [--frames 450] [--rounds 2]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))


def percentile(xs: list[float], q: float) -> float:
    import numpy as np

    return float(np.percentile(np.asarray(xs), q))


# --- the ROS 1 worker (its own process: ROS 1 messages only) ----------------------------
def worker(frames: int, warmup: int, fps: float) -> int:
    import cv2
    from synthetic import Placed, pose_facing, render, test_camera

    from markerservo.ros1._rospy import require_rospy

    rospy = require_rospy()
    from geometry_msgs.msg import TwistStamped
    from sensor_msgs.msg import CameraInfo, Image

    from markerservo.ros1 import convert

    cam = test_camera()
    images = []
    for k in range(8):  # the marker at slightly different positions: the law keeps answering
        gray = render([Placed("DICT_5X5_250", 0, 0.10, pose_facing(-0.25 + 0.05 * k, 0, 1.0))], cam)
        images.append(convert.numpy_to_image(cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR)))
    rospy.init_node("bench", anonymous=True, disable_signals=True)
    pub_img = rospy.Publisher("/camera/image_raw", Image, queue_size=1)
    pub_info = rospy.Publisher("/camera/camera_info", CameraInfo, queue_size=1)
    info = convert.model_to_camera_info(cam)
    lock = threading.Lock()
    sent: dict[int, float] = {}
    got: dict[int, float] = {}
    zeros: list[float] = []
    answered = threading.Event()

    def on_twist(msg: Any) -> None:
        now = time.time()
        key = msg.header.stamp.to_nsec()
        with lock:
            t = msg.twist
            if t.linear.x == t.linear.y == t.angular.z == 0.0:
                zeros.append(now)
            if key in sent and key not in got:
                got[key] = now
                answered.set()

    rospy.Subscriber("/cmd_vel", TwistStamped, on_twist, queue_size=100, tcp_nodelay=True)

    def publish(i: int) -> int:
        stamp = rospy.Time.from_sec(time.time())
        header = convert.make_header("camera_optical_frame", stamp)
        if i % 30 == 0 or i < 0:
            info.header = header
            pub_info.publish(info)
        m = images[i % len(images)]
        m.header = header
        with lock:
            sent[stamp.to_nsec()] = stamp.to_sec()
        pub_img.publish(m)
        return int(stamp.to_nsec())

    # until the servo is up and calibrated: CameraInfo + an image until it answers one
    deadline = time.monotonic() + 60
    while not answered.wait(0.2):
        if time.monotonic() > deadline:
            print(json.dumps({"error": "the servo never answered"}))
            return 1
        publish(-1)
    with lock:
        sent.clear()
        got.clear()
    order: list[int] = []
    total = warmup + frames
    done = threading.Event()

    def tick(_event: Any) -> None:
        if len(order) >= total:
            done.set()
            return
        order.append(publish(len(order)))

    timer = rospy.Timer(rospy.Duration(1.0 / fps), tick)
    done.wait(total / fps + 30)
    timer.shutdown()
    t_last = sent[order[-1]]
    # the answers still in flight, and the watchdog's zero after the stream stops
    end = time.monotonic() + 5
    while time.monotonic() < end:
        with lock:
            if len(got) >= len(order) and any(z > t_last for z in zeros):
                break
        answered.clear()
        answered.wait(0.1)
    with lock:
        measured = order[warmup:]
        lat = [(got[k] - sent[k]) * 1e3 for k in measured if k in got]
        zero = next((z - t_last for z in zeros if z > t_last), None)
    print(json.dumps({"latency_ms": lat, "lost": len(measured) - len(lat), "watchdog_s": zero}))
    rospy.signal_shutdown("done")
    return 0


# --- the two measurements, from the parent -----------------------------------------------
def ros1_round(frames: int, warmup: int, fps: float, tmp: Path) -> dict[str, Any]:
    from ros1.helpers import Proc, node, roscore

    with roscore(tmp) as env:
        servo = node(
            ["servo", "chase", "_twist_stamped:=true", "_max_image_age:=0.0",
             "_lost_target_timeout:=1000.0"],
            env,
        )  # fmt: skip
        me = [sys.executable, __file__, "--worker", f"--frames={frames}", f"--warmup={warmup}",
              f"--fps={fps}"]  # fmt: skip
        w = Proc(me, env)
        try:
            w.proc.wait(frames / fps + 200)
        finally:
            w.stop()
            servo.stop()
        lines = [ln for ln in w.out.lines if ln.startswith("{")]
        if not lines or "error" in lines[-1]:
            raise SystemExit(f"ROS 1 worker failed:\n{w.output()}\n{servo.output()}")
        return dict(json.loads(lines[-1]))


def ros2_round(frames: int, warmup: int, fps: float) -> dict[str, Any]:
    cmd = [sys.executable, str(ROOT / "benchmarks" / "bench_ros_latency.py"),
           f"--frames={frames}", f"--warmup={warmup}", f"--fps={fps}"]  # fmt: skip
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600).stdout
    m = re.search(r"latency\s+median\s+([\d.]+) ms\s+p99\s+([\d.]+) ms.*over (\d+) frames \((\d+)", out)
    w = re.search(r"zero Twist received: (\d+) ms", out)
    if m is None:
        raise SystemExit(f"bench_ros_latency.py gave no figures:\n{out}")
    return {
        "median": float(m[1]), "p99": float(m[2]), "n": int(m[3]), "lost": int(m[4]),
        "watchdog_ms": None if w is None else int(w[1]),
    }  # fmt: skip


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=450, help="measured frames (>= 300)")
    ap.add_argument("--warmup", type=int, default=60)
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--rounds", type=int, default=2, help="ROS 1 / ROS 2 pairs, interleaved")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        return worker(args.frames, args.warmup, args.fps)
    import tempfile

    print(f"load average before: {os.getloadavg()}")
    pooled: list[float] = []
    for r in range(args.rounds):
        with tempfile.TemporaryDirectory() as tmp:
            one = ros1_round(args.frames, args.warmup, args.fps, Path(tmp))
        lat = one["latency_ms"]
        pooled += lat
        wd = one["watchdog_s"]
        print(
            f"round {r + 1} ROS 1 TCPROS: median {statistics.median(lat):6.1f} ms  p99 "
            f"{percentile(lat, 99):6.1f} ms  over {len(lat)} frames ({one['lost']} lost); "
            f"watchdog zero {'none' if wd is None else f'{wd * 1e3:.0f} ms'} after the last image"
            f"; load {os.getloadavg()[0]:.2f}"
        )
        two = ros2_round(args.frames, args.warmup, args.fps)
        print(
            f"round {r + 1} ROS 2 DDS:    median {two['median']:6.1f} ms  p99 {two['p99']:6.1f} ms"
            f"  over {two['n']} frames ({two['lost']} lost); watchdog zero "
            f"{two['watchdog_ms']} ms; load {os.getloadavg()[0]:.2f}"
        )
    print(
        f"ROS 1 pooled over {len(pooled)} frames: median {statistics.median(pooled):.1f} ms, "
        f"p99 {percentile(pooled, 99):.1f} ms (640x480 bgr8, {args.fps:g} fps, servo 'chase')"
    )
    print(f"load average after: {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
