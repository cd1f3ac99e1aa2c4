"""The run video's cost: wall time of the real runner with and without video.

1. Does PyAV's x264 encode release the GIL? A worker thread encodes while the main thread
   runs pure Python; the main thread's time is compared with it alone.
2. Encoder settings, one thread each (ms per 640x480 frame, kB per frame, PSNR of the
   decoded frames): the recorder's (ultrafast, zerolatency, I420 from OpenCV) and the old
   default (veryfast through swscale).
3. ``runner.run(RunConfig(behavior="chase", scene="chase_moving", seed=0, video=...,
   out_dir=tmp))`` with and without video, in interleaved pairs (order alternating),
   ``cv2.setNumThreads(1)``; the median wall-time ratio, and the video's cost per camera
   frame in the loop's thread (wall difference / frames), from which the ratio of a loop
   of any speed follows: 1 + cost / (that loop's ms per frame).

    .venv/bin/python benchmarks/bench_video.py [--pairs 5] [--duration 20]
"""

from __future__ import annotations

import argparse
import io
import os
import statistics
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import av
import cv2
import numpy as np

from markerservo import runner
from markerservo.runner import RunConfig, run


def _frames(n: int) -> list[np.ndarray]:
    from markerservo.sim.world import World

    world = World.from_scene("chase_moving", seed=0)
    return [world.render_camera(world.primary_camera).copy() for _ in range(n)]


def encode(
    frames: list[np.ndarray], preset: str, tune: str | None, i420: bool
) -> tuple[float, float, float]:
    """(ms per frame, kB per frame, mean PSNR dB) of one x264 thread."""
    buf = io.BytesIO()
    out = av.open(buf, mode="w", format="mp4")
    s = out.add_stream("libx264", rate=30)
    s.width, s.height, s.pix_fmt = frames[0].shape[1], frames[0].shape[0], "yuv420p"
    s.options = {"crf": "23", "preset": preset, **({"tune": tune} if tune else {})}
    s.codec_context.thread_count = 1
    t0 = time.perf_counter()
    for f in frames:
        if i420:
            yuv = np.asarray(cv2.cvtColor(f, cv2.COLOR_BGR2YUV_I420), np.uint8)
            vf = av.VideoFrame.from_ndarray(yuv, format="yuv420p")
        else:
            vf = av.VideoFrame.from_ndarray(f, format="bgr24")
        for p in s.encode(vf):
            out.mux(p)
    for p in s.encode(None):
        out.mux(p)
    out.close()
    ms = (time.perf_counter() - t0) / len(frames) * 1e3
    buf.seek(0)
    with av.open(buf, mode="r") as r:
        dec = [x.to_ndarray(format="bgr24") for x in r.decode(video=0)]
    psnr = statistics.fmean(cv2.PSNR(a, b) for a, b in zip(frames, dec, strict=True))
    return ms, len(buf.getvalue()) / len(frames) / 1024, psnr


def gil(frames: list[np.ndarray]) -> dict[str, float]:
    def python_work() -> float:
        t0 = time.perf_counter()
        x = 0
        for i in range(3_000_000):
            x += i
        return time.perf_counter() - t0

    alone = statistics.median(python_work() for _ in range(3))
    enc_alone = encode(frames, "ultrafast", "zerolatency", True)[0] * len(frames) / 1e3
    done = threading.Event()

    def keep_encoding() -> None:
        while not done.is_set():
            encode(frames, "ultrafast", "zerolatency", True)

    th = threading.Thread(target=keep_encoding)
    th.start()
    together = statistics.median(python_work() for _ in range(3))
    done.set()
    th.join()
    # a held GIL would serialise the two: the main thread would take alone + the encoding
    # share of the interval; released, only the second core's contention shows
    return {"python_alone_s": alone, "python_while_encoding_s": together,
            "encode_batch_s": enc_alone}  # fmt: skip


def runner_pairs(pairs: int, duration: float, profile: str) -> dict[str, Any]:
    walls: dict[bool, list[float]] = {True: [], False: []}
    main_cpu: dict[bool, list[float]] = {True: [], False: []}  # the loop's thread
    all_cpu: dict[bool, list[float]] = {True: [], False: []}  # with the video worker
    frames = 0
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(pairs):
            for video in (True, False) if k % 2 else (False, True):
                cfg = RunConfig(behavior="chase", scene="chase_moving", seed=0, video=video,
                                out_dir=Path(tmp) / f"run{k}{int(video)}", duration=duration,
                                settle_s=None, profile=profile)  # fmt: skip
                t0, c0, p0 = time.perf_counter(), time.thread_time(), time.process_time()
                r = run(cfg)
                walls[video].append(time.perf_counter() - t0)
                main_cpu[video].append(time.thread_time() - c0)
                all_cpu[video].append(time.process_time() - p0)
                frames = int(r.metrics["camera_frames"])

    def ratio(d: dict[bool, list[float]]) -> float:
        return statistics.median(a / b for a, b in zip(d[True], d[False], strict=True))

    ratios = [a / b for a, b in zip(walls[True], walls[False], strict=True)]
    cost = [(a - b) / frames * 1e3 for a, b in zip(walls[True], walls[False], strict=True)]
    return {
        "pairs": pairs, "frames": frames, "wall_video_s": walls[True],
        "wall_no_video_s": walls[False], "median_ratio": statistics.median(ratios),
        "ratios": ratios, "video_ms_per_frame_in_loop": statistics.median(cost),
        "no_video_ms_per_frame": statistics.median(walls[False]) / frames * 1e3,
        "median_ratio_loop_thread_cpu": ratio(main_cpu), "median_ratio_process_cpu": ratio(all_cpu),
    }  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=5)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--every", type=int, nargs="+", default=[runner.VIDEO_EVERY],
                    help="video keeps every n-th camera frame (runner.VIDEO_EVERY)")  # fmt: skip
    ap.add_argument("--profiles", nargs="+", default=["ideal", "realistic"],
                    help="sensing profiles of the runs (the CLI's default is realistic)")
    ap.add_argument("--skip-encoders", action="store_true")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    print(f"load average at start {os.getloadavg()}", flush=True)
    if not args.skip_encoders:
        frames = _frames(120)
        print("GIL:", gil(frames), flush=True)
        for preset, tune, i420 in [("veryfast", None, False), ("ultrafast", "zerolatency", True)]:
            ms, kb, psnr = encode(frames, preset, tune, i420)
            how = "I420 via OpenCV" if i420 else "bgr24 via swscale"
            print(f"x264 {preset} {tune or ''} {how}: {ms:.2f} ms/frame, {kb:.1f} kB/frame, "
                  f"PSNR {psnr:.1f} dB", flush=True)  # fmt: skip
    for every, profile in ((e, p) for e in args.every for p in args.profiles):
        runner.VIDEO_EVERY = every
        res = runner_pairs(args.pairs, args.duration, profile)
        print(f"runner, {profile} sensing, video every {every} camera frame(s):", res)
        per = res["video_ms_per_frame_in_loop"]
        print(f"{profile}, every {every}: median wall ratio video/no video "
              f"{res['median_ratio']:.3f} (CPU of the loop's thread "
              f"{res['median_ratio_loop_thread_cpu']:.3f}, of the process "
              f"{res['median_ratio_process_cpu']:.3f}); "
              f"video costs the loop {per:.2f} ms a camera frame; load average "
              f"{os.getloadavg()}", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
