"""``bench detect``: our Detector vs OpenCV's ArucoDetector called directly (default
parameters) vs AprilTag 3 (pupil-apriltags), on the same frames.

Speed: rendered frames (5X5_250 for ours vs OpenCV, tag36h11 for all three), the calls
interleaved in one run with alternating order, median time per frame; reported as ratios
to OpenCV-default from that one run (the issue's gate: ours/OpenCV <= 1.2).
Recall: the 11 real photos (../shared/data/real/apriltag), against the 48 tags known
present (the union of two reference detectors, data README); any other id is false.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from markerservo.bench.apriltag3 import detector as apriltag3_detector
from markerservo.bench.common import REAL_PHOTOS, facing_pose, render, robot_camera
from markerservo.bench.results import SuiteOutput, Table, new_figure, save_figure
from markerservo.markers import Detector, get_dictionary
from markerservo.sim.render import Effects

# data README: the tags known present per photo, and the only ids that exist there.
PRESENT: dict[str, set[int]] = {
    "test_image.png": {60, 82, 318, 328, 387},
    "test_image_multiple_01.png": {24, 58, 85, 144},
    "test_image_multiple_02.png": {22, 24, 85, 144, 198},
    "test_image_multiple_03.png": {22, 24, 58, 85, 144},
    "test_image_multiple_04.png": {24, 58, 85, 144, 198},
    "test_image_multiple_05.png": {22, 24, 85, 198},
    "test_image_multiple_06.png": {58, 85, 144, 198},
    "test_image_multiple_07.png": {22, 24, 58, 85, 144, 198},
    "test_image_multiple_08.png": {85, 144, 198},
    "test_image_multiple_09.png": {22, 85, 144},
    "test_image_multiple_10.png": {24, 58, 85, 198},
}
KNOWN_IDS = frozenset().union(*PRESENT.values())

DetectFn = Callable[[np.ndarray], list[int]]


def rendered_frames(dictionary: str, n_per_distance: int, seed: int = 0) -> list[np.ndarray]:
    """One marker per frame at 0.5-2 m, random offset and tilt; every other frame noisy."""
    rng = np.random.default_rng(seed)
    cam = robot_camera()
    frames = []
    n_ids = 250 if dictionary == "DICT_5X5_250" else 587
    for z in (0.5, 1.0, 2.0):
        for k in range(n_per_distance):
            T = facing_pose(
                rng.uniform(-0.2, 0.2) * z, rng.uniform(-0.15, 0.15) * z, z,
                yaw=rng.uniform(-0.5, 0.5), pitch=rng.uniform(-0.5, 0.5),
                roll=rng.uniform(-3, 3),
            )  # fmt: skip
            fx = Effects(noise_sigma=3.0) if k % 2 else None
            frames.append(render(cam, T, int(rng.integers(0, n_ids)), 0.1, dictionary, fx, rng))
    return frames


def opencv_default(dictionary: str) -> DetectFn:
    """OpenCV's detector the way one calls it without markerservo: default parameters."""
    det = cv2.aruco.ArucoDetector(get_dictionary(dictionary), cv2.aruco.DetectorParameters())

    def run(img: np.ndarray) -> list[int]:
        _c, ids, _r = det.detectMarkers(img)
        return [] if ids is None else [int(i) for i in ids.ravel()]

    return run


def ours(dictionary: str) -> DetectFn:
    det = Detector(dictionary)

    def run(img: np.ndarray) -> list[int]:
        return [d.id for d in det.detect(img)]

    return run


def apriltag3() -> DetectFn | None:
    """pupil-apriltags with its defaults (tag36h11), or None when it is not installed."""
    det = apriltag3_detector(families="tag36h11", nthreads=1)
    if det is None:
        return None

    def run(img: np.ndarray) -> list[int]:
        gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) if img.ndim == 3 else img
        return [int(d.tag_id) for d in det.detect(gray)]

    return run


def time_interleaved(
    frames: list[np.ndarray], fns: dict[str, DetectFn], reps: int
) -> tuple[dict[str, float], dict[str, float]]:
    """(sum over frames of the median time per call (s), median paired ratio to "opencv").

    The calls are rotated per repetition. The paired ratio divides each call's time by the
    OpenCV call's on the same frame in the same repetition (back to back, so both saw the
    same load on this shared machine).
    """
    names = list(fns)
    times: dict[str, list[list[float]]] = {n: [[] for _ in frames] for n in names}
    for rep in range(reps):
        for i, f in enumerate(frames):
            k = (rep + i) % len(names)
            for name in names[k:] + names[:k]:
                t0 = time.perf_counter()
                fns[name](f)
                times[name][i].append(time.perf_counter() - t0)
    total = {n: sum(statistics.median(t) for t in times[n]) for n in names}
    # per frame the median paired ratio, weighted by OpenCV's time on that frame: a ratio of
    # frame rates like total[n] / total["opencv"], but immune to load changing between calls
    w = [statistics.median(t) for t in times["opencv"]]
    paired = {
        n: sum(
            wi * statistics.median(a / b for a, b in zip(ta, tb, strict=True))
            for wi, ta, tb in zip(w, times[n], times["opencv"], strict=True)
        ) / sum(w)
        for n in names
    }  # fmt: skip
    return total, paired


def real_photos() -> dict[str, np.ndarray]:
    if not REAL_PHOTOS.is_dir():
        return {}
    out = {}
    for name in PRESENT:
        img = cv2.imread(str(REAL_PHOTOS / name), cv2.IMREAD_COLOR)
        if img is not None:
            out[name] = img
    return out


def recall(fn: DetectFn, photos: dict[str, np.ndarray]) -> dict[str, Any]:
    """Known tags found; false ids (outside the 11 ids that exist, data README); and
    ids of existing tags outside a photo's reference union (the union is a lower bound:
    both OpenCV-based detectors report the same such tags, partly visible ones)."""
    found = false = dup = beyond = 0
    per: dict[str, list[int]] = {}
    for name, img in photos.items():
        ids = fn(img)
        per[name] = sorted(ids)
        found += len(PRESENT[name] & set(ids))
        false += sum(1 for i in ids if i not in KNOWN_IDS)
        beyond += len({i for i in ids if i in KNOWN_IDS} - PRESENT[name])
        dup += len(ids) - len(set(ids))
    return {
        "found": found,
        "known": sum(len(PRESENT[n]) for n in photos),
        "false_ids": false,
        "beyond_reference_union": beyond,
        "duplicates": dup,
        "per_photo": per,
    }


def run(quick: bool, out: Path) -> SuiteOutput:
    cv2.setNumThreads(1)  # shared machine: one thread keeps the detectors comparable
    reps = 7 if quick else 41
    n = 3 if quick else 8
    notes: list[str] = []
    at3 = apriltag3()
    if at3 is None:
        notes.append("pupil-apriltags not installed: AprilTag 3 columns skipped")
    speed: dict[str, Any] = {}
    table = Table("detect: median time per frame (ms); ratio to OpenCV default (paired "
                  "calls), one interleaved run",
                  ["frames", "n", "ours", "OpenCV default", "AprilTag 3", "ours/OpenCV",
                   "AT3/OpenCV"])  # fmt: skip
    for label, dictionary in (("rendered 5X5_250", "DICT_5X5_250"),
                              ("rendered tag36h11", "DICT_APRILTAG_36h11")):  # fmt: skip
        frames = rendered_frames(dictionary, n)
        fns: dict[str, DetectFn] = {"ours": ours(dictionary), "opencv": opencv_default(dictionary)}
        if at3 is not None and dictionary == "DICT_APRILTAG_36h11":
            fns["apriltag3"] = at3
        t, pr = time_interleaved(frames, fns, reps)
        detected = {k: sum(len(f(x)) > 0 for x in frames) / len(frames) for k, f in fns.items()}
        speed[label] = _speed_entry(t, pr, len(frames), detected)
        _row(table, label, speed[label], len(frames))
    photos = real_photos()
    real: dict[str, Any] = {}
    rtable = Table("detect: real photos (48 known AprilTag 36h11 tags in 11 photos)",
                   ["detector", "found", "false ids", "duplicates", "beyond union"])  # fmt: skip
    if photos:
        fns = {"ours": ours("DICT_APRILTAG_36h11"),
               "opencv": opencv_default("DICT_APRILTAG_36h11")}  # fmt: skip
        if at3 is not None:
            fns["apriltag3"] = at3
        for k, f in fns.items():
            real[k] = recall(f, photos)
            r = real[k]
            rtable.add(
                k, f"{r['found']}/{r['known']}", r["false_ids"], r["duplicates"],
                r["beyond_reference_union"],
            )  # fmt: skip
        t, pr = time_interleaved(list(photos.values()), fns, reps)
        speed["real photos"] = _speed_entry(t, pr, len(photos), None)
        _row(table, "real photos", speed["real photos"], len(photos))
    else:
        notes.append(f"real photos not found at {REAL_PHOTOS}: recall skipped")
    figs = [_plot(speed, real, out)]
    ratio = speed["rendered 5X5_250"]["ratio_ours_opencv"]
    data = {
        "speed": speed,
        "real_photos": real,
        "rendered_ratio_ours_opencv": ratio,
        "rendered_ratio_ours_opencv_tag36h11": speed["rendered tag36h11"]["ratio_ours_opencv"],
        "repetitions": reps,
    }
    return SuiteOutput(data, [table, rtable], figs, notes)


def _speed_entry(
    t: dict[str, float], paired: dict[str, float], n: int, detected: dict[str, float] | None
) -> dict[str, Any]:
    e: dict[str, Any] = {f"ms_per_frame_{k}": 1e3 * v / n for k, v in t.items()}
    e["frames"] = n
    e["ratio_ours_opencv"] = paired["ours"]
    e["ratio_of_medians_ours_opencv"] = t["ours"] / t["opencv"]
    if "apriltag3" in t:
        e["ratio_apriltag3_opencv"] = paired["apriltag3"]
        e["fps_apriltag3"] = n / t["apriltag3"]
    e["fps_ours"] = n / t["ours"]
    e["fps_opencv"] = n / t["opencv"]
    if detected is not None:
        e["frames_with_detection"] = detected
    return e


def _row(table: Table, label: str, e: dict[str, Any], n: int) -> None:
    table.add(
        label, n, e["ms_per_frame_ours"], e["ms_per_frame_opencv"],
        e.get("ms_per_frame_apriltag3", float("nan")), e["ratio_ours_opencv"],
        e.get("ratio_apriltag3_opencv", float("nan")),
    )  # fmt: skip


def _plot(speed: dict[str, Any], real: dict[str, Any], out: Path) -> str:
    fig, axes = new_figure(2, 1, (10.0, 3.8))
    ax = axes[0, 0]
    labels = list(speed)
    x = np.arange(len(labels))
    for j, (k, name) in enumerate(
        (("ours", "ours"), ("opencv", "OpenCV default"), ("apriltag3", "AprilTag 3"))
    ):
        vals = [speed[lb].get(f"fps_{k}", np.nan) for lb in labels]
        ax.bar(x + (j - 1) * 0.27, vals, 0.27, label=name)
    ax.set_xticks(x, labels, fontsize=8)
    ax.set_ylabel("frames per second (1 thread)")
    ax.set_title("detection speed")
    ax.legend(fontsize=8)
    ax = axes[0, 1]
    if real:
        names = list(real)
        ax.bar(names, [real[k]["found"] for k in names], label="known tags found")
        ax.bar(names, [real[k]["false_ids"] for k in names], label="false ids", color="C3")
        ax.axhline(48, color="k", ls="--", lw=1, label="48 known")
        ax.set_ylabel("tags (11 real photos)")
        ax.legend(fontsize=8, loc="lower right")
    ax.set_title("recall on the real AprilTag photos")
    return save_figure(fig, out, "detect.png")
