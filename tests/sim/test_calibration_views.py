"""A simulated camera calibrated as a user would (markerservo.sim.calibration_views)."""

from __future__ import annotations

import numpy as np
import pytest

from markerservo.runner import RunConfig, build_loop, run
from markerservo.sim.calibration_views import DEFAULT_BOARD, board_views, calibrated_model
from markerservo.sim.world import World


@pytest.mark.parametrize(("scene", "camera"), [("chase", "front"), ("overhead_arena", "overhead")])
def test_the_calibrated_model_is_close_to_the_renderers_but_not_it(scene: str, camera: str) -> None:
    truth = World.from_scene(scene).cameras[camera].model
    cal = calibrated_model(truth)
    assert cal.model == truth.model and cal.size == truth.size
    assert cal.fx == pytest.approx(truth.fx, rel=2e-3) and cal.fy == pytest.approx(
        truth.fy, rel=2e-3
    )
    assert abs(cal.cx - truth.cx) < 0.5 and abs(cal.cy - truth.cy) < 0.5
    assert not np.array_equal(cal.K, truth.K)  # estimated, not copied
    assert calibrated_model(truth) is cal  # computed once per camera


def test_views_show_the_whole_board() -> None:
    cam = World.from_scene("chase").cameras["front"].model
    views = board_views(cam, DEFAULT_BOARD, n=4, seed=3)
    assert len(views) == 4 and len({v[0] for v in views}) == 4
    assert all(img.shape == (cam.height, cam.width, 3) for _, img in views)


def test_a_run_with_the_calibrated_camera_gives_it_to_the_behaviour() -> None:
    world = World.from_scene("chase", seed=0)
    from markerservo.behaviors import make_behavior

    loop, name = build_loop(world, make_behavior("chase"), calibrate=True)
    assert loop.perception.camera is calibrated_model(world.cameras[name].model)
    m = run(RunConfig("chase", "chase", duration=60.0, out_dir=None, calibrate=True)).metrics
    assert m["success"] and abs(m["true_final_distance_error_m"]) < 0.05, m["judge"]
