"""``markerservo sim overhead-nav``: closed loop with the overhead fish-eye, judged on truth."""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import pytest
import yaml

from markerservo.errors import MarkerServoError
from markerservo.runner import RunConfig, run
from markerservo.sim.arenas import ArenaLayout, Box, random_layout, wall_layout
from markerservo.sim.world import World

FPS = 10.0
# One box between start and target, a target heading to park at.
SMALL = ArenaLayout((-0.55, -0.2, 0.3), (0.55, 0.25, -2.0), (Box(0.0, 0.0, 0.2, 0.2, 0.3),))


def test_run_parks_on_the_target_and_writes_map_png(tmp_path: Path) -> None:
    world = World(SMALL.scene(overhead_fps=FPS), seed=1)
    cfg = RunConfig("overhead-nav", "small", seed=1, duration=60.0, out_dir=tmp_path, video=True)
    m = run(cfg, world=world).metrics
    assert m["success"] and m["state"] == "DONE", m["reason"]
    assert m["final_position_error_m"] < 0.05
    assert abs(m["final_heading_error_deg"]) < 5.0
    assert m["collisions"] == 0 and m["min_clearance_m"] > 0
    assert m["planned_path_length_m"] > math.dist(SMALL.start[:2], SMALL.target[:2])
    assert m["driven_path_length_m"] == pytest.approx(m["planned_path_length_m"], abs=0.25)
    files = {p.name for p in tmp_path.iterdir()}
    assert {"map.png", "video.mp4", "trajectory.png", "metrics.json", "events.jsonl"} <= files
    img = cv2.imread(str(tmp_path / "map.png"))
    assert img is not None and img.ndim == 3 and max(img.shape[:2]) == 960
    events = [json.loads(x) for x in (tmp_path / "events.jsonl").read_text().splitlines()]
    assert [e["to"] for e in events if e["kind"] == "state"][-2:] == ["PARK", "DONE"]


def test_cli_sim_overhead_nav_with_a_scene_file(tmp_path: Path) -> None:
    from markerservo.cli import main

    scene = tmp_path / "arena.yaml"
    scene.write_text(yaml.safe_dump(SMALL.scene_dict(overhead_fps=FPS)), encoding="utf-8")
    out = tmp_path / "run"
    args = ["sim", "overhead-nav", "--scene", str(scene), "--out", str(out), "--no-video"]
    try:
        code = main(args)
    except SystemExit as exc:
        code = exc.code
    assert code in (0, None)
    m = json.loads((out / "metrics.json").read_text())
    for key in ("final_position_error_m", "final_heading_error_deg", "planned_path_length_m",
                "driven_path_length_m", "collisions"):  # fmt: skip
        assert m[key] is not None, key
    assert (out / "map.png").is_file()


def test_default_scene_is_the_overhead_arena() -> None:
    from markerservo.cli.simrun import DEFAULT_SCENES

    assert DEFAULT_SCENES["overhead-nav"] == "overhead_arena"
    world = World.from_scene("overhead_arena")
    # The first step of the built-in scene plans a path (short run: planning only).
    m = run(RunConfig("overhead-nav", duration=0.2, out_dir=None), world=world).metrics
    assert m["state"] == "FOLLOW" and m["planned_path_length_m"] > 1.5


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_wall_of_boxes_fails_quickly_with_no_path(seed: int) -> None:
    world = World(wall_layout(seed).scene(overhead_fps=FPS), seed=seed)
    m = run(RunConfig("overhead-nav", duration=10.0, out_dir=None), world=world).metrics
    assert not m["success"] and m["state"] == "FAILED"
    assert m["reason"].startswith("no path")
    assert m["sim_time_s"] < 1.0 and m["collisions"] == 0


def test_a_fixed_camera_behaviour_needs_a_fixed_camera() -> None:
    with pytest.raises(MarkerServoError, match="fixed camera"):
        run(RunConfig("overhead-nav", "chase", duration=1.0, out_dir=None))


def test_random_layouts_are_seeded_and_have_a_path() -> None:
    a, b = random_layout(5), random_layout(5)
    assert a == b and a != random_layout(6)
    assert 3 <= len(a.boxes) <= 6
    assert a.path_exists(0.185) and not wall_layout(0).path_exists(0.155)
    # The robot's start and the target are kept clear of every box (as the camera sees it).
    assert a.clearance_at(*a.start[:2]) > 0.155 and a.clearance_at(*a.target[:2]) > 0.155
