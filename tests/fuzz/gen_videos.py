"""Fuzz corpus for ``markerservo detect`` on videos and webcams (issue 13).

Small clips with a moving marker, written by cv2.VideoWriter in the containers and codecs
this OpenCV writes (mp4v, MJPG in .mp4/.avi/.mkv/.mov); the same clips truncated at
several offsets, with bytes flipped in the middle, emptied, or under a wrong extension;
and webcam indices with no camera behind them. Everything follows from ``seed``.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np

from tests.fuzz.harness import Case

# (fourcc, extension): what cv2.VideoWriter writes here
CLIPS = (("mp4v", ".mp4"), ("MJPG", ".avi"), ("MJPG", ".mkv"), ("mp4v", ".mkv"),
         ("mp4v", ".mov"), ("XVID", ".avi"))  # fmt: skip


def write_clip(path: Path, fourcc: str, rng: np.random.Generator) -> bool:
    """A clip of 8-30 frames, 96-240 px, one 5X5_250 marker moving across.

    Called in a process of its own (``write_clips``): a VideoWriter here would start
    OpenCV's FFmpeg backend before ``markerservo.cli.main`` sets its log level, and every
    forked case would inherit that."""
    w, h = int(rng.integers(12, 31)) * 8, int(rng.integers(12, 25)) * 8
    n = int(rng.integers(8, 31))
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), 10.0, (w, h))
    if not vw.isOpened():
        return False
    d = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_5X5_250)
    side = min(w, h) // 2
    m = cv2.cvtColor(cv2.aruco.generateImageMarker(d, int(rng.integers(0, 250)), side),
                     cv2.COLOR_GRAY2BGR)  # fmt: skip
    for k in range(n):
        img = np.full((h, w, 3), 230, np.uint8)
        x = 4 + (w - side - 8) * k // max(1, n - 1)
        y = (h - side) // 2
        img[y : y + side, x : x + side] = m
        vw.write(img)
    vw.release()
    return path.stat().st_size > 0


def write_clips(jobs: list[tuple[str, str, int]]) -> None:
    """``python -c`` entry: each (path, fourcc, seed) job becomes a clip."""
    for path, fourcc, seed in jobs:
        write_clip(Path(path), fourcc, np.random.default_rng(seed))


def generate(root: Path, seed: int) -> list[Case]:
    rng = np.random.default_rng(seed)
    root.mkdir(parents=True, exist_ok=True)
    files, outs = root / "in", root / "out"
    files.mkdir(exist_ok=True)
    outs.mkdir(exist_ok=True)
    cases: list[Case] = []

    def case(kind: str, argv: list[str], inputs: list[Path]) -> None:
        cases.append(Case(f"videos/{kind}-{len(cases)}", tuple(argv), tuple(map(str, inputs))))

    def out(name: str) -> str:
        return str(outs / f"{len(cases)}-{name}")

    jobs = [(str(files / f"clip{k}_{CLIPS[k % len(CLIPS)][0]}{CLIPS[k % len(CLIPS)][1]}"),
             CLIPS[k % len(CLIPS)][0], int(rng.integers(0, 2**31))) for k in range(12)]  # fmt: skip
    code = "import json, sys; from tests.fuzz.gen_videos import write_clips as w; w(json.loads(sys.argv[1]))"
    subprocess.run([sys.executable, "-c", code, json.dumps(jobs)], check=True,
                   cwd=Path(__file__).resolve().parents[2], capture_output=True)  # fmt: skip
    good = [Path(j[0]) for j in jobs if Path(j[0]).is_file() and Path(j[0]).stat().st_size]
    for p in good:
        case("valid", ["detect", str(p), "--json", out("d.jsonl")], [p])
        case("valid-max", ["detect", str(p), "--max-frames", "3", "--annotate", out("a")], [p])

    for p in good:
        data = p.read_bytes()
        for frac in (0.02, 0.2, 0.5, 0.8, 0.97):
            cut = int(len(data) * frac) + int(rng.integers(-50, 50))
            q = files / f"trunc{int(frac * 100)}_{p.name}"
            q.write_bytes(data[: max(0, cut)])
            case("truncated", ["detect", str(q), "--json", out("d.jsonl")], [q])
        for _ in range(2):
            flipped = bytearray(data)
            mid = len(data) // 2
            for i in rng.integers(
                mid - len(data) // 4, mid + len(data) // 4, int(rng.integers(1, 200))
            ):
                flipped[int(i)] ^= int(rng.integers(1, 256))
            q = files / f"flip{len(cases)}_{p.name}"
            q.write_bytes(bytes(flipped))
            case("flipped", ["detect", str(q)], [q])
        # a wrong extension: a video named as an image, or as another container
        q = files / f"{p.stem}_as.png"
        q.write_bytes(data)
        case("as-image", ["detect", str(q)], [q])
        q = files / f"{p.stem}_as{'.avi' if p.suffix != '.avi' else '.mp4'}"
        q.write_bytes(data)
        case("wrong-container", ["detect", str(q), "--max-frames", "4"], [q])
        q = files / f"{p.stem}_as.bin"
        q.write_bytes(data)
        case("no-extension", ["detect", str(q), "--max-frames", "4"], [q])
    for ext in (".mp4", ".avi", ".mkv", ".mov", ".webm"):
        q = files / f"empty{ext}"
        q.write_bytes(b"")
        case("empty", ["detect", str(q)], [q])
        q = files / f"garbage{ext}"
        q.write_bytes(rng.integers(0, 256, int(rng.integers(10, 20000)), dtype=np.uint8).tobytes())
        case("garbage", ["detect", str(q)], [q])
        img = files / f"still_as{ext}"
        _, buf = cv2.imencode(".png", np.full((64, 64), 128, np.uint8))
        img.write_bytes(buf.tobytes())
        case("image-as-video", ["detect", str(img)], [img])
        d = files / f"folder{ext}"
        d.mkdir(exist_ok=True)
        case("dir-named-video", ["detect", str(d)], [d])

    # webcams that are not there (a SOURCE of digits is a webcam index)
    for index in ("7", "42", "97", "63"):
        case("webcam", ["detect", index], [])
        case("webcam-max", ["detect", index, "--max-frames", "2", "--json", out("w.jsonl")], [])

    # batches of good and broken clips; an annotated video of a damaged one
    broken = [Path(c.inputs[0]) for c in cases if c.name.split("/")[1].startswith(("truncated", "empty", "garbage"))]  # fmt: skip
    for _ in range(16):
        batch = [good[int(i)] for i in rng.choice(len(good), 2, replace=False)]
        batch.insert(int(rng.integers(0, 3)), broken[int(rng.integers(0, len(broken)))])
        args = ["detect", *map(str, batch), "--max-frames", "5", "--json", out("d.jsonl")]
        if rng.random() < 0.5:
            args += ["--annotate", out("a.mp4")]
        case("batch", args, batch)
    return cases
