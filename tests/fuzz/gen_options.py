"""Fuzz cases: option values of the commands the other categories leave out.

``plan`` (an overhead image, its cell, bounds, sizes, colour range), ``markers generate``
and ``markers board`` (ids, sizes, dictionaries, pages, resolutions), ``calibrate``
(board geometry, square size, frame counts, model, views that are no views) and the
simulator's own numbers (``--seed``, ``--duration``, ``--time``): each value of the wrong
kind, out of range, huge, NaN or empty, one option at a time on a valid command line.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np

from markerservo.camera import CameraModel
from markerservo.planning import GroundPlane
from markerservo.planning.synthetic import (
    Box,
    FlatMarker,
    OverheadScene,
    downward_camera_pose,
    render_overhead,
)
from tests.fuzz.harness import Case

# values that are wrong for almost any option, and the numbers that break code
WRONG = ["", " ", "x", "nan", "inf", "-inf", "-1", "0", "1e308", "1e-308", str(10**400),
         "0x10", "1,2,3", "[1]", "{}", "é", "\x1b[2J", "a" * 5000]  # fmt: skip
SIZES = ["8x6", "0x0", "1x1", "2x2", "-3x4", "8x", "x6", "8*6", "100000x100000", "3x3x3",
         "nanxnan", "8.5x6", "8 x 6"]  # fmt: skip
IDS = ["0-3", "3-0", "0-", "-0", "0--3", "0-1e9", "a-b", "0,0,0", "249", "250", "-1",
       "0-99999999999", "1,,2", ",", "0-9,74"]  # fmt: skip


def _overhead(folder: Path) -> dict[str, Path]:
    cam = CameraModel.from_fov(640, 480, 80)
    T = downward_camera_pose(0.0, 0.0, 2.2)
    scene = OverheadScene(boxes=[Box(0.0, 0.0, 0.3, 1.0)],
                          markers=[FlatMarker(0, -1.0, -0.3, 0.0, z=0.192),
                                   FlatMarker(1, 1.0, 0.4, math.pi / 2)])  # fmt: skip
    img = folder / "overhead.png"
    cv2.imwrite(str(img), render_overhead(scene, cam, GroundPlane.from_T_world_cam(T)))
    ext = folder / "cam_ext.json"
    ext.write_text(json.dumps({**cam.to_dict(), "T_world_cam": T.tolist()}))
    return {"image": img, "camera": ext}


def generate(root: Path, seed: int) -> list[Case]:
    rng = np.random.default_rng(seed)
    root.mkdir(parents=True, exist_ok=True)
    files = _overhead(root)
    cases: list[Case] = []
    n = 0

    def case(kind: str, argv: list[str], inputs: tuple[Path, ...] = ()) -> None:
        nonlocal n
        out = root / f"out{n}"
        argv = [a.replace("{out}", str(out)) for a in argv]
        cases.append(Case(f"options/{kind}-{n}", tuple(argv), tuple(str(p) for p in inputs),
                          str(root)))  # fmt: skip
        n += 1

    plan = ["plan", str(files["image"]), "--camera", str(files["camera"]), "--out", "{out}"]
    plan_opts = {
        "--cell": [*WRONG, "40px", "0px", "-4px", "1e9px", "0.0001", "px", "1e-9", "0.05"],
        "--bounds": [*WRONG, "-1,-1,1,1", "1,1,-1,-1", "0,0,0,0", "-1e9,-1e9,1e9,1e9", "a,b,c,d"],
        "--marker-size": [*WRONG, "0.15,0=0.1", "0=0", "0.15,0=", "0.15,=0.1", "0.15,7=nan"],
        "--robot-radius": WRONG, "--margin": WRONG, "--robot-marker-height": WRONG,
        "--robot-marker-offset": [*WRONG, "1", "1,2,3", "nan,0"],
        "--hsv": [*WRONG, "h=170-10,s=100-255,v=60-255", "h=0-400", "h=a-b", "s=1", "h=-5-5"],
        "--robot-id": ["-1", "250", "99999999999999999999", "x"],
        "--dictionary": ["nope", "", "DICT_4X4_50", "apriltag_36h11"],
    }  # fmt: skip
    for opt, values in plan_opts.items():
        for v in values:
            case("plan" + opt, [*plan, opt, v], (files["image"], files["camera"]))

    gen = ["markers", "generate", "--out", "{out}/m.pdf"]
    gen_opts = {
        "--ids": IDS, "--size-mm": WRONG, "--quiet-modules": WRONG,
        "--dpi": [*WRONG, "50", "1e6"], "--page": ["a4", "b5", "", "A4", "letter"],
        "--dict": ["nope", "", "DICT_APRILTAG_36h11", "5x5_250", "apriltag_36h11"],
    }  # fmt: skip
    for opt, values in gen_opts.items():
        for v in values:
            case("generate" + opt, [*gen, opt, v])
    for v in ["m.svg", "m", "{out}", "/dev/null/m.pdf", "m.png"]:
        case("generate-out", ["markers", "generate", "--ids", "0-1", "--out",
                              v if v.startswith("/") else f"{{out}}/{v}"])  # fmt: skip

    board = ["markers", "board", "--out", "{out}/b.pdf"]
    for v in SIZES:
        case("board-corners", [*board, "--corners", v])
        case("board-squares", [*board, "--kind", "charuco", "--squares", v])
    for v in WRONG:
        case("board-square", [*board, "--corners", "8x6", "--square", v])
        case("board-marker", [*board, "--kind", "charuco", "--squares", "7x5", "--marker-mm", v])

    views = root / "views"
    views.mkdir()
    for k in range(4):  # views that are no chessboard, and one that is no image
        cv2.imwrite(str(views / f"v{k}.png"), rng.integers(0, 255, (120, 160), dtype=np.uint8))
    (views / "broken.png").write_bytes(b"\x89PNG\r\n\x1a\n" + rng.bytes(100))
    cal = ["calibrate", str(views), "--out", "{out}/ost.yaml"]
    cal_opts = {
        "--corners": SIZES, "--square": WRONG, "--every": WRONG, "--max-frames": WRONG,
        "--min-views": WRONG, "--max-blur": WRONG, "--duplicate": WRONG,
        "--model": ["kannala", "", "fisheye", "pinhole"], "--k-coefficients": WRONG,
    }  # fmt: skip
    inputs = tuple(sorted(views.iterdir()))
    for opt, values in cal_opts.items():
        for v in values:
            base = cal if opt in ("--corners", "--square") else [*cal, "--corners", "8x6",
                                                                 "--square", "0.025"]  # fmt: skip
            case("calibrate" + opt, [*base, opt, v], inputs)

    for v in ["-1", str(2**64), str(10**400), "x", "1e3"]:
        case("sim-seed", ["sim", "chase", "--ideal", "--no-video", "--duration", "0.2",
                          "--seed", v, "--out", "{out}"])  # fmt: skip
        case("render-seed", ["sim", "render", "chase", "--ideal", "--seed", v, "--out", "{out}"])
    for v in ["nan", "inf", "-1", "0", "1e308", "x", "1e-12"]:
        case("sim-duration", ["sim", "chase", "--ideal", "--no-video", "--duration", v,
                              "--out", "{out}"])  # fmt: skip
        case("render-time", ["sim", "render", "chase", "--ideal", "--time", v, "--out", "{out}"])
    for v in ["", "nope", "../x", "/etc/passwd", "chase\x1b[2J", "a" * 300]:
        case("sim-scene", ["sim", "chase", "--scene", v, "--duration", "0.2", "--no-video",
                           "--out", "{out}"])  # fmt: skip
    return cases
