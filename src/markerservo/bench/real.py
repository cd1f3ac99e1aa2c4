"""``bench real``: markerservo, OpenCV defaults and AprilTag 3 on real photographs.

The hallway walk (../shared/data/real/hallway, its README): 72 photos of 20 static AprilTag
36h11 tags with the ids of each photo (236 sightings), and 17 chessboard views of the same
camera. The pipeline is the one a user runs: ``markerservo calibrate`` on the chessboard
views (7x5 inner corners, 3 cm), then detection and pose with that calibration.

Two measures, as the data README defines them:
- sightings found (of 236), and ids outside the photo's list (false);
- pose consistency: the tags do not move, so for every pair of tags seen together in two or
  more photos the relative rotation R_a^T R_b must be the same in each; the angle between
  each photo's relative rotation and the pair's mean rotation, median and 90th percentile.

References, as a user would call them: OpenCV's ArucoDetector with default parameters and
``solvePnP(IPPE_SQUARE)`` with the calibration; AprilTag 3 (pupil-apriltags defaults) on the
undistorted photo with its own pose. Speed: 640x480 frames (the hallway photos and the
chessboard views, which have no tags, resized), each back end interleaved with OpenCV's
default detector in one run, median paired ratio per number of tags in the frame.
"""

from __future__ import annotations

import itertools
import statistics
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from markerservo.bench.apriltag3 import detector as apriltag3_detector
from markerservo.bench.common import REAL_PHOTOS, facing_pose, render, robot_camera
from markerservo.bench.detect import DetectFn, time_interleaved
from markerservo.bench.results import SuiteOutput, Table, new_figure, save_figure
from markerservo.boards import BoardSpec
from markerservo.calibration import calibrate
from markerservo.camera import CameraModel
from markerservo.markers import Backend, Detector, get_dictionary
from markerservo.perception import Perception
from markerservo.pose import MarkerSizes, marker_object_points
from markerservo.sim.render import Effects

HALLWAY = REAL_PHOTOS.parent / "hallway"
DICTIONARY = "DICT_APRILTAG_36h11"
TAG_SIZE = 0.1  # not published; rotations do not depend on it (data README)
SIGHTINGS = 236

# photo -> {tag id -> rotation of the tag in the camera frame}
Rotations = dict[str, dict[int, NDArray[np.float64]]]
PoseFn = Callable[[NDArray[Any]], dict[int, NDArray[np.float64]]]


def ground_truth(folder: Path = HALLWAY) -> dict[str, set[int]]:
    """groundtruth.txt: per photo, the ids of the tags in it."""
    out: dict[str, set[int]] = {}
    for line in (folder / "groundtruth.txt").read_text(encoding="utf-8").splitlines():
        parts = line.split()
        if parts:
            out[parts[0]] = {int(p) for p in parts[1:]}
    return out


def photos(folder: Path = HALLWAY) -> dict[str, NDArray[Any]]:
    """The hallway photos as 8-bit gray, in groundtruth.txt's order."""
    out = {}
    for name in ground_truth(folder):
        img = cv2.imread(str(folder / name), cv2.IMREAD_GRAYSCALE)
        if img is not None:
            out[name] = img
    return out


def calibration(folder: Path = HALLWAY) -> CameraModel:
    """The camera as ``markerservo calibrate calibration/ --board chessboard --corners 7x5
    --square 0.03`` estimates it (plumb_bob, k1 k2 p1 p2)."""
    views = sorted((folder / "calibration").glob("*.JPG"))
    images: list[tuple[str, NDArray[Any]]] = []
    for p in views:
        img = cv2.imread(str(p), cv2.IMREAD_COLOR)
        if img is not None:
            images.append((p.name, img))
    return calibrate(images, BoardSpec.chessboard((7, 5), 0.03)).camera


@dataclass(frozen=True)
class Scores:
    found: int
    false_ids: int
    consistency_median_deg: float
    consistency_p90_deg: float
    pairs: int  # (pair, photo) entries the consistency was computed on

    def to_dict(self) -> dict[str, Any]:
        return {
            "found": self.found,
            "sightings": SIGHTINGS,
            "false_ids": self.false_ids,
            "consistency_median_deg": self.consistency_median_deg,
            "consistency_p90_deg": self.consistency_p90_deg,
            "pair_views": self.pairs,
        }


def consistency(rotations: Rotations, truth: dict[str, set[int]]) -> NDArray[np.float64]:
    """Angles (deg) between each photo's R_a^T R_b and the pair's mean, for every pair of
    (correctly identified) tags seen together in two or more photos."""
    pairs: dict[tuple[int, int], list[NDArray[np.float64]]] = {}
    for name, rots in rotations.items():
        ids = sorted(i for i in rots if i in truth[name])
        for a, b in itertools.combinations(ids, 2):
            pairs.setdefault((a, b), []).append(rots[a].T @ rots[b])
    errors: list[float] = []
    for rel in pairs.values():
        if len(rel) < 2:
            continue
        r = Rotation.from_matrix(np.array(rel))
        errors.extend(np.degrees((r.mean().inv() * r).magnitude()).tolist())
    return np.asarray(errors, dtype=np.float64)


def score(rotations: Rotations, truth: dict[str, set[int]]) -> Scores:
    found = sum(len(truth[n] & set(r)) for n, r in rotations.items())
    false = sum(len(set(r) - truth[n]) for n, r in rotations.items())
    e = consistency(rotations, truth)
    med = float(np.median(e)) if e.size else float("nan")
    p90 = float(np.percentile(e, 90)) if e.size else float("nan")
    return Scores(found, false, med, p90, int(e.size))


def markerservo_poses(camera: CameraModel, backend: Backend = "auto") -> PoseFn:
    """What ``markerservo detect --camera ost.yaml`` computes: Perception (detector, IPPE,
    the markers of a frame choosing branches and sharing planes)."""
    perception = Perception(camera, Detector(DICTIONARY, backend=backend), MarkerSizes(TAG_SIZE))

    def run(gray: NDArray[Any]) -> dict[int, NDArray[np.float64]]:
        percept = perception.perceive(gray, 0.0, color="gray")
        return {p.id: p.T_cam_marker[:3, :3] for p in percept.poses}

    return run


def opencv_default_poses(camera: CameraModel) -> PoseFn:
    """ArucoDetector with default parameters, then solvePnP IPPE_SQUARE with K and dist."""
    det = cv2.aruco.ArucoDetector(get_dictionary(DICTIONARY), cv2.aruco.DetectorParameters())
    obj = marker_object_points(TAG_SIZE)

    def run(gray: NDArray[Any]) -> dict[int, NDArray[np.float64]]:
        corners, ids, _rej = det.detectMarkers(gray)
        out: dict[int, NDArray[np.float64]] = {}
        for c, i in zip(corners, [] if ids is None else ids.ravel(), strict=False):
            ok, rvec, _t = cv2.solvePnP(
                obj, np.asarray(c, dtype=np.float64).reshape(4, 1, 2), camera.K, camera.dist,
                flags=cv2.SOLVEPNP_IPPE_SQUARE,
            )  # fmt: skip
            if ok:
                out[int(i)] = np.asarray(cv2.Rodrigues(rvec)[0], dtype=np.float64)
        return out

    return run


def apriltag3_poses(camera: CameraModel, quad_decimate: float = 2.0) -> PoseFn | None:
    """pupil-apriltags with its defaults on the undistorted photo, its own pose estimate."""
    det = apriltag3_detector(families="tag36h11", nthreads=1, quad_decimate=quad_decimate)
    if det is None:
        return None
    K = camera.K
    params = (float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]))

    def run(gray: NDArray[Any]) -> dict[int, NDArray[np.float64]]:
        und = cv2.undistort(gray, K, camera.dist)
        out: dict[int, NDArray[np.float64]] = {}
        for d in det.detect(und, estimate_tag_pose=True, camera_params=params, tag_size=TAG_SIZE):
            R = np.asarray(d.pose_R, dtype=np.float64)
            if np.linalg.det(R) > 0.5:  # it returns a reflection now and then: no pose
                out[int(d.tag_id)] = R
        return out

    return run


def evaluate(fn: PoseFn, images: dict[str, NDArray[Any]], truth: dict[str, set[int]]) -> Scores:
    return score({n: fn(g) for n, g in images.items()}, truth)


def _detect_fns(backends: list[Backend]) -> dict[str, DetectFn]:
    """Detection only (the timed part): OpenCV default first, then each markerservo back end."""
    cv = cv2.aruco.ArucoDetector(get_dictionary(DICTIONARY), cv2.aruco.DetectorParameters())

    def opencv(img: NDArray[Any]) -> list[int]:
        _c, ids, _r = cv.detectMarkers(img)
        return [] if ids is None else [int(i) for i in ids.ravel()]

    fns: dict[str, DetectFn] = {"opencv": opencv}
    for b in backends:  # keys "markerservo <backend>": "opencv" is the reference's
        fns[f"markerservo {b}"] = _ids_of(Detector(DICTIONARY, backend=b))
    return fns


def _ids_of(det: Detector) -> DetectFn:
    def run(img: NDArray[Any]) -> list[int]:
        return [d.id for d in det.detect(img)]

    return run


def speed_frames(
    images: dict[str, NDArray[Any]], truth: dict[str, set[int]], per_group: int
) -> dict[str, list[NDArray[Any]]]:
    """640x480 frames grouped by tags in view: '0' (the chessboard views), '1'..'5' (the
    hallway photos; no photo has exactly one tag, so '1' is a rendered tag at 1-3 m)."""
    groups: dict[str, list[NDArray[Any]]] = {str(k): [] for k in range(6)}
    cam = robot_camera()
    rng = np.random.default_rng(7)
    for j in range(per_group):
        z = 1.0 + 2.0 * j / max(1, per_group - 1)
        T = facing_pose(rng.uniform(-0.2, 0.2) * z, rng.uniform(-0.1, 0.1) * z, z,
                        yaw=rng.uniform(-0.6, 0.6), roll=rng.uniform(-3, 3))  # fmt: skip
        tag = render(cam, T, int(rng.integers(0, 587)), TAG_SIZE, DICTIONARY,
                     Effects(noise_sigma=3.0), rng)  # fmt: skip
        groups["1"].append(cv2.cvtColor(tag, cv2.COLOR_BGR2GRAY))
    for p in sorted((HALLWAY / "calibration").glob("*.JPG"))[:per_group]:
        board = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
        if board is not None:
            groups["0"].append(cv2.resize(board, (640, 480), interpolation=cv2.INTER_AREA))
    for name, img in images.items():
        k = str(min(len(truth[name]), 5))
        if k in groups and len(groups[k]) < per_group:
            groups[k].append(cv2.resize(img, (640, 480), interpolation=cv2.INTER_AREA))
    return {k: v for k, v in groups.items() if v}


def run(quick: bool, out: Path) -> SuiteOutput:
    cv2.setNumThreads(1)  # shared machine: one thread keeps the detectors comparable
    if not (HALLWAY / "groundtruth.txt").is_file():
        return SuiteOutput({}, notes=[f"hallway photos not found at {HALLWAY}: suite skipped"])
    truth = ground_truth()
    images = photos()
    camera = calibration()
    at3 = apriltag3_poses(camera)
    backends: list[Backend] = ["auto", "opencv"]
    if at3 is not None:
        backends.append("apriltag3")
    fns: dict[str, PoseFn | None] = {
        f"markerservo {b}": markerservo_poses(camera, b) for b in backends
    }
    fns["OpenCV defaults"] = opencv_default_poses(camera)
    fns["AprilTag 3"] = at3
    accuracy: dict[str, Any] = {}
    table = Table(
        f"real: hallway, {len(images)} photos, {SIGHTINGS} tag sightings, calibration by "
        "markerservo calibrate",
        ["detector", "found", "false ids", "consistency median (deg)", "p90 (deg)", "pair views"],
    )
    for name, fn in fns.items():
        if fn is None:
            continue
        s = evaluate(fn, images, truth)
        accuracy[name] = s.to_dict()
        table.add(name, f"{s.found}/{SIGHTINGS}", s.false_ids, s.consistency_median_deg,
                  s.consistency_p90_deg, s.pairs)  # fmt: skip
    groups = speed_frames(images, truth, 4 if quick else 12)
    reps = 5 if quick else 21
    speed: dict[str, Any] = {}
    stable = Table(
        "real: detection time per 640x480 frame, ratio to OpenCV default (paired, interleaved)",
        ["tags in view", "frames", "OpenCV default (ms)", *(f"{b} / OpenCV" for b in backends)],
    )
    for k, frames in groups.items():
        t, paired = time_interleaved(frames, _detect_fns(backends), reps)
        speed[k] = {
            "frames": len(frames),
            "ms_per_frame": {n: 1e3 * v / len(frames) for n, v in t.items()},
            "ratio_to_opencv": {b: paired[f"markerservo {b}"] for b in backends},
        }
        stable.add(
            k, len(frames), 1e3 * t["opencv"] / len(frames),
            *(paired[f"markerservo {b}"] for b in backends),
        )  # fmt: skip
    overall = {
        b: statistics.median(speed[k]["ratio_to_opencv"][b] for k in speed) for b in backends
    }
    data = {
        "hallway": accuracy,
        "camera": camera.to_dict(),
        "speed_640x480": speed,
        "ratio_to_opencv_median_over_groups": overall,
        "repetitions": reps,
    }
    return SuiteOutput(data, [table, stable], [_plot(accuracy, speed, backends, out)])


def _plot(
    accuracy: dict[str, Any], speed: dict[str, Any], backends: list[Backend], out: Path
) -> str:
    fig, axes = new_figure(2, 1, (11.0, 3.8))
    ax = axes[0, 0]
    names = list(accuracy)
    x = np.arange(len(names))
    ax.bar(x - 0.2, [accuracy[n]["consistency_median_deg"] for n in names], 0.4, label="median")
    ax.bar(
        x + 0.2, [accuracy[n]["consistency_p90_deg"] for n in names], 0.4, label="90th percentile"
    )
    for i, n in enumerate(names):
        ax.annotate(f"{accuracy[n]['found']}/{SIGHTINGS}", (i, 0), textcoords="offset points",
                    xytext=(0, 3), ha="center", fontsize=7, color="w")  # fmt: skip
    ax.set_xticks(x, [n.replace("markerservo ", "ms ") for n in names], fontsize=7)
    ax.set_ylabel("pose consistency (deg)")
    ax.set_title("hallway: rotation consistency of static tags (sightings found on the bars)")
    ax.legend(fontsize=8)
    ax = axes[0, 1]
    ks = list(speed)
    for b in backends:
        ax.plot(ks, [speed[k]["ratio_to_opencv"][b] for k in ks], "o-", label=b)
    ax.axhline(1.0, color="k", lw=1, ls="--", label="OpenCV default")
    ax.axhline(1.1, color="C3", lw=1, ls=":", label="goal 1.1x")
    ax.set_xlabel("tags in the 640x480 frame")
    ax.set_ylabel("time / OpenCV default's")
    ax.set_title("detection time, paired with OpenCV default")
    ax.legend(fontsize=8)
    return save_figure(fig, out, "real.png")
