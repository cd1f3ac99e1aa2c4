"""Real photographs of AprilTag 36h11 tags (../shared/data/real/apriltag, see its README)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from markerservo.bench.detect import KNOWN_IDS as KNOWN
from markerservo.bench.detect import PRESENT
from markerservo.camera import CameraModel
from markerservo.markers import Detector
from markerservo.pose import estimate_poses

TAG_SIZE = 0.065
# The data README's tables (one copy, shared with `bench detect`): the union of two reference
# detectors per photo, and every id that exists in the photo set.
KNOWN_IDS = set(KNOWN)
K_SINGLE = [336.7755634193813, 0, 333.3575643300718, 0, 336.02729840829176, 212.77376312080065]
K_MULTI = [338.563277422543, 0, 336.45495347495824, 0, 338.939280638548, 230.486982216255]


def camera_for(name: str) -> CameraModel:
    k = K_SINGLE if name == "test_image.png" else K_MULTI
    K = np.array([k[0:3], k[3:6], [0.0, 0.0, 1.0]])
    return CameraModel(K, np.zeros(5), 640, 480, name=name)


@pytest.fixture(scope="module")
def results(real_data: Path) -> dict[str, list]:
    folder = real_data / "apriltag"
    det = Detector("apriltag_36h11")
    out = {}
    for name in PRESENT:
        img = cv2.imread(str(folder / name), cv2.IMREAD_UNCHANGED)
        assert img is not None, name
        out[name] = det.detect(img)
    return out


def test_all_48_known_tags_are_found(results: dict[str, list]) -> None:
    total = sum(len(v) for v in PRESENT.values())
    assert total == 48
    found = sum(len(PRESENT[n] & {d.id for d in dets}) for n, dets in results.items())
    assert found == 48, f"found {found}/48"


def test_no_false_ids(results: dict[str, list]) -> None:
    seen = {d.id for dets in results.values() for d in dets}
    assert seen <= KNOWN_IDS, f"false ids {sorted(seen - KNOWN_IDS)}"
    for name, dets in results.items():
        ids = [d.id for d in dets]
        assert len(ids) == len(set(ids)), f"{name}: a tag reported twice"


def test_poses_with_the_given_intrinsics(results: dict[str, list]) -> None:
    errors = []
    for name, dets in results.items():
        cam = camera_for(name)
        poses = estimate_poses(dets, cam, TAG_SIZE)
        assert len(poses) == len(dets)
        for p in poses:
            assert np.all(np.isfinite(p.T_cam_marker)), (name, p.id)
            assert 0.1 < p.T_cam_marker[2, 3] < 3.0, (name, p.id)  # tags on a desk, in front
            # Close, large tags (60-90 px) reproject worst (up to 4.2 px): paper not flat
            # or residual lens distortion in these "undistorted" photos; most are < 1 px.
            assert p.reprojection_error_px < 5.0, (name, p.id, p.reprojection_error_px)
            errors.append(p.reprojection_error_px)
            # the marker faces the camera: its z axis points back towards it
            assert p.T_cam_marker[:3, 2] @ p.tvec < 0, (name, p.id)
    assert float(np.median(errors)) < 0.5


def test_detect_command_on_the_photos(real_data: Path, tmp_path: Path) -> None:
    import json

    from markerservo.cli import main

    cam = tmp_path / "cam.json"
    cam.write_text(json.dumps(camera_for("test_image_multiple_01.png").to_dict()))
    photos = sorted(str(p) for p in (real_data / "apriltag").glob("test_image_multiple_*.png"))
    out = tmp_path / "det.jsonl"
    args = ["detect", *photos, "-d", "apriltag_36h11", "-c", str(cam), "-s", "0.065"]
    try:
        code = main([*args, "--json", str(out)])
    except SystemExit as exc:
        code = int(exc.code or 0)
    assert code == 0
    recs = [json.loads(line) for line in out.read_text().splitlines()]
    assert len(recs) == 10
    for r in recs:
        name = Path(r["source"]).name
        ids = {d["id"] for d in r["detections"]}
        assert ids <= KNOWN_IDS and len(PRESENT[name] - ids) <= 1
        for d in r["detections"]:
            assert 0.1 < d["distance_m"] < 3.0 and len(d["tvec"]) == 3


def test_edge_refinement_on_the_photos(real_data: Path) -> None:
    det = Detector("apriltag_36h11")  # corners fitted to the edges (the default)
    plain = Detector("apriltag_36h11", refine_edges=False)
    found, err_edges, err_plain = 0, [], []
    for name, present in PRESENT.items():
        img = cv2.imread(str(real_data / "apriltag" / name))
        dets = det.detect(img)
        assert {d.id for d in dets} <= KNOWN_IDS
        found += len(present & {d.id for d in dets})
        cam = camera_for(name)
        err_edges += [
            p.reprojection_error_px for p in estimate_poses(dets, cam, TAG_SIZE, coplanar=False)
        ]
        err_plain += [
            p.reprojection_error_px
            for p in estimate_poses(plain.detect(img), cam, TAG_SIZE, coplanar=False)
        ]
    assert found >= 46
    # Same tags (refinement moves corners, it never drops a marker) ...
    assert len(err_edges) == len(err_plain)
    # ... and the corners agree with a planar square at least as well as cornerSubPix's.
    assert float(np.mean(err_edges)) <= float(np.mean(err_plain))
