"""``bench real`` on the hallway walk (../shared/data/real/hallway): the goals of the
perception-on-real-photographs work, with markerservo's own calibration of the camera."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from markerservo.bench.real import (
    SIGHTINGS,
    calibration,
    evaluate,
    ground_truth,
    markerservo_poses,
    opencv_default_poses,
    photos,
)


@pytest.fixture(scope="module")
def hallway(real_data: Path) -> dict[str, Any]:
    folder = real_data / "hallway"
    truth = ground_truth(folder)
    assert sum(len(v) for v in truth.values()) == SIGHTINGS
    return {"truth": truth, "images": photos(folder), "camera": calibration(folder)}


def test_the_calibration_is_what_markerservo_calibrate_gives(hallway: dict[str, Any]) -> None:
    cam = hallway["camera"]
    assert (cam.width, cam.height) == (816, 612)
    # the author's own calib.txt: fx 765.0, fy 764.2, cx 393.7, cy 304.7
    assert cam.fx == pytest.approx(765.0, rel=0.01) and cam.fy == pytest.approx(764.2, rel=0.01)
    assert cam.cx == pytest.approx(393.7, abs=3.0) and cam.cy == pytest.approx(304.7, abs=15.0)


def test_the_measure_reproduces_the_data_readme_for_opencv(hallway: dict[str, Any]) -> None:
    """OpenCV 5.1 ArUco defaults: 218 sightings, consistency 10.8 / 38.8 deg (README table)."""
    s = evaluate(opencv_default_poses(hallway["camera"]), hallway["images"], hallway["truth"])
    assert s.found == 218 and s.false_ids == 0
    assert s.consistency_median_deg == pytest.approx(10.8, abs=0.2)
    assert s.consistency_p90_deg == pytest.approx(38.8, abs=0.5)


def test_markerservo_finds_every_tag_with_consistent_poses(hallway: dict[str, Any]) -> None:
    s = evaluate(markerservo_poses(hallway["camera"]), hallway["images"], hallway["truth"])
    assert s.found >= 230, f"{s.found}/{SIGHTINGS} sightings"
    assert s.false_ids == 0
    assert s.consistency_median_deg <= 3.0
    assert s.consistency_p90_deg <= 10.0
