"""MarkerTracker: smoothing, ID-glitch suppression, flip rejection, coasting, ego-motion."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from markerservo.camera import CameraModel
from markerservo.errors import MarkerServoError
from markerservo.messages import MarkerObservation, Observation, Odometry
from markerservo.pose import DEFAULT_T_BASE_CAM, angle_between, inv, rot_x, rot_y, rot_z, se3
from markerservo.tracking import MarkerTracker, TrackerParams

CAM = CameraModel.from_fov(640, 480, 62.2)
R_FACE = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])  # marker facing the camera
DT = 1.0 / 30.0


def marker(
    T_cam_marker: np.ndarray,
    t: float,
    mid: int = 7,
    alt: np.ndarray | None = None,
    ambiguity: float = 0.0,
) -> MarkerObservation:
    size = 0.1
    h = size / 2
    obj = np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])
    pc = obj @ T_cam_marker[:3, :3].T + T_cam_marker[:3, 3]
    return MarkerObservation(
        id=mid,
        dictionary="DICT_5X5_250",
        corners=CAM.project(pc),
        corners_normalized=pc[:, :2] / pc[:, 2:3],
        T_cam_marker=T_cam_marker,
        T_base_marker=DEFAULT_T_BASE_CAM @ T_cam_marker,
        size=size,
        reprojection_error_px=0.3,
        stamp=t,
        ambiguity=ambiguity,
        T_cam_marker_alternative=alt,
    )


def frame(t: float, *markers: MarkerObservation, odom: Odometry | None = None) -> Observation:
    return Observation(t, tuple(markers), odom, CAM, DEFAULT_T_BASE_CAM)


def test_smoothing_reduces_distance_noise_on_a_static_marker() -> None:
    rng = np.random.default_rng(0)
    T = se3(R_FACE, [0.05, 0.0, 1.5])
    trk = MarkerTracker()
    raw, out = [], []
    for k in range(150):
        noisy = T.copy()
        noisy[:3, 3] += rng.normal(0, [0.003, 0.003, 0.02])
        o = trk.update(frame(k * DT, marker(noisy, k * DT)))
        raw.append(noisy[2, 3])
        if o.markers:
            assert isinstance(o, Observation)
            out.append(o.markers[0].T_cam_marker[2, 3])
    assert len(out) == 149  # the first frame waits for confirmation
    assert np.std(out[30:]) < 0.65 * np.std(raw[30:])
    assert abs(np.mean(out[30:]) - 1.5) < 0.01


def test_single_frame_id_glitch_is_suppressed_and_real_marker_confirmed() -> None:
    T = se3(R_FACE, [0.0, 0.0, 1.0])
    trk = MarkerTracker()
    ids = []
    for k in range(6):
        ms = [marker(T, k * DT, 7)]
        if k == 2:
            ms.append(marker(se3(R_FACE, [0.2, 0.1, 1.2]), k * DT, 99))  # one-frame false id
        ids.append(sorted(m.id for m in trk.update(frame(k * DT, *ms)).markers))
    assert ids == [[], [7], [7], [7], [7], [7]]
    assert trk.glitches_suppressed == 1


TRUE = se3(R_FACE @ rot_y(math.radians(20)), [0.0, 0.0, 2.0])
FLIPPED = se3(R_FACE @ rot_y(math.radians(-20)), [0.0, 0.0, 2.0])


def test_one_frame_pose_flip_is_outvoted_by_the_track() -> None:
    trk = MarkerTracker()
    for k in range(5):
        trk.update(frame(k * DT, marker(TRUE, k * DT, alt=FLIPPED, ambiguity=0.9)))
    # IPPE now ranks the flipped solution first (a little better); the track keeps the true
    o = trk.update(frame(5 * DT, marker(FLIPPED, 5 * DT, alt=TRUE, ambiguity=0.9)))
    err = angle_between(o.markers[0].T_cam_marker[:3, :3], TRUE[:3, :3])
    assert err < math.radians(3), math.degrees(err)
    assert trk.flips_rejected == 1
    # without tracking the same frame would be 40° off
    assert angle_between(FLIPPED[:3, :3], TRUE[:3, :3]) > math.radians(35)


def test_track_started_on_the_wrong_branch_is_corrected() -> None:
    trk = MarkerTracker()
    errs = []
    for k in range(8):
        best, alt = (FLIPPED, TRUE) if k == 0 else (TRUE, FLIPPED)
        o = trk.update(frame(k * DT, marker(best, k * DT, alt=alt, ambiguity=0.9)))
        if o.markers:
            errs.append(math.degrees(angle_between(o.markers[0].T_cam_marker[:3, :3],
                                                   TRUE[:3, :3])))  # fmt: skip
    assert errs[-1] < 3 and errs[-3] < 3, errs


def test_flip_without_alternative_score_uses_the_alternative_nearest_the_track() -> None:
    """Old-style observation (no ambiguity ratio): the alternative near the track wins."""
    trk = MarkerTracker()
    for k in range(5):
        trk.update(frame(k * DT, marker(TRUE, k * DT)))
    o = trk.update(frame(5 * DT, marker(FLIPPED, 5 * DT, alt=TRUE)))
    assert angle_between(o.markers[0].T_cam_marker[:3, :3], TRUE[:3, :3]) < math.radians(3)
    assert trk.flips_rejected == 1  # by the alternative, not by waiting


def test_a_persistent_turn_without_alternative_is_accepted_after_patience() -> None:
    a = se3(R_FACE, [0.0, 0.0, 1.0])
    b = se3(R_FACE @ rot_x(math.radians(60)), [0.0, 0.0, 1.0])
    p = TrackerParams(smooth=False, flip_patience=2)
    trk = MarkerTracker(p)
    for k in range(3):
        trk.update(frame(k * DT, marker(a, k * DT)))
    errs = []
    for k in range(3, 8):
        o = trk.update(frame(k * DT, marker(b, k * DT)))
        errs.append(math.degrees(angle_between(o.markers[0].T_cam_marker[:3, :3], b[:3, :3])))
    assert errs[0] > 50 and errs[1] > 50  # held for flip_patience frames
    assert errs[-1] < 1


def test_dropout_bridged_with_decaying_confidence_then_dropped() -> None:
    T = se3(R_FACE, [0.1, 0.0, 1.0])
    trk = MarkerTracker(TrackerParams(max_coast_s=0.2))
    for k in range(10):
        trk.update(frame(k * DT, marker(T, k * DT)))
    confs = []
    k = 10
    while True:
        o = trk.update(frame(k * DT))
        if not o.markers:
            break
        confs.append(o.markers[0].confidence)
        np.testing.assert_allclose(o.markers[0].T_cam_marker[:3, 3], T[:3, 3], atol=0.01)
        k += 1
    assert 4 <= len(confs) <= 7  # ~0.2 s at 30 fps
    assert all(b < a for a, b in itertools.pairwise(confs))
    assert confs[-1] < 0.6 * confs[0]


def test_ego_motion_compensated_through_odometry() -> None:
    """Robot turns in place at 1 rad/s while the marker is hidden: prediction follows."""
    # upright marker 1 m ahead facing the robot (marker z towards -x of base_link)
    T_base_marker = se3(rot_z(math.pi / 2) @ rot_x(math.pi / 2), [1.0, 0.0, 0.1])
    trk = MarkerTracker(TrackerParams(max_coast_s=0.5))
    T_bc = DEFAULT_T_BASE_CAM
    th = 0.0
    for k in range(20):
        t = k * DT
        if k >= 10:
            th += 1.0 * DT
        T_ob = se3(rot_z(th))
        T_cm = inv(T_bc) @ inv(T_ob) @ T_base_marker
        odom = Odometry(0.0, 0.0, th, 0.0, 0.0, 1.0 if k >= 10 else 0.0, t)
        seen = k < 10
        o = trk.update(frame(t, *([marker(T_cm, t)] if seen else []), odom=odom))
        if k >= 10:
            got = o.markers[0].T_cam_marker[:3, 3]
            np.testing.assert_allclose(got, T_cm[:3, 3], atol=0.01)


def test_stale_frame_passes_through_and_bad_params_raise() -> None:
    trk = MarkerTracker()
    obs = Observation(1.0, (), None, CAM, DEFAULT_T_BASE_CAM, image_seen=False)
    assert trk.update(obs) is obs
    with pytest.raises(MarkerServoError):
        TrackerParams(confirm_hits=4, confirm_window=3)
    with pytest.raises(MarkerServoError):
        TrackerParams(orientation_gain=0.0)
