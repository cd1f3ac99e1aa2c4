"""Per-marker tracking between perception and a behaviour: Observation in, Observation out.

``MarkerTracker.update`` keeps one track per (dictionary, id) and returns an Observation
of the same type, so it slots in front of any behaviour:

* **Smoothing.** Each track lives in the odometry frame (T_odom_marker = T_odom_base ·
  T_base_cam · T_cam_marker), where a marker standing still has zero velocity however
  the robot drives and turns. Position: a constant-velocity Kalman filter (state p, ṗ;
  white-noise acceleration q; measurement noise from the pinhole error model, lateral σ ∝ z
  and depth σ ∝ z², rotated into the odometry frame). Orientation: a SLERP step of weight
  ``orientation_gain`` from the track towards the measurement. Without odometry the
  odometry frame is base_link itself.
  Hand-written rather than filterpy (not a dependency): the filter is 6 states and four
  matrix lines, and the measurement model (covariance rotated per frame) is ours anyway.
* **ID glitches.** A new id is reported only once seen in ``confirm_hits`` of the last
  ``confirm_window`` frames (one-frame false decodes never reach the behaviour).
* **Pose flips** (the IPPE planar ambiguity). With IPPE's other solution
  (``MarkerObservation.T_cam_marker_alternative``) the track keeps the branch whose
  reprojection errors over the recent frames are lower (a fading sum), so a one-frame
  flip is outvoted and a track started on the wrong branch is corrected. A jump of more
  than ``flip_angle`` with no alternative is ignored for ``flip_patience`` frames, then
  accepted (the marker really turned).
* **Dropouts.** A confirmed track not seen in a frame is predicted (constant velocity,
  in the odometry frame, so the robot's own motion is compensated) for ``max_coast_s``,
  with corners reprojected from the predicted pose and a confidence that decays as
  exp(-age / ``coast_tau_s``).

``confidence`` of a measured marker: exp(-reprojection error / ``reproj_scale_px``) times
the fraction of recent frames it was seen in.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from markerservo.errors import MarkerServoError
from markerservo.messages import MarkerObservation, Observation, Odometry
from markerservo.pose import angle_between, inv, marker_object_points, rot_z, se3

Mat = NDArray[np.float64]
TrackKey = tuple[str, int]


@dataclass(frozen=True)
class TrackerParams:
    """Tracker tuning. Noise figures: 1σ of a pose measurement at 1 m (see module doc)."""

    accel_noise: float = 0.2  # q, m/s² (white-noise acceleration of the marker)
    lateral_noise_at_1m: float = 0.002  # m; σ_x = σ_y = this · z
    depth_noise_at_1m: float = 0.006  # m; σ_z = this · z²
    orientation_gain: float = 0.35  # SLERP weight of a new orientation measurement
    confirm_hits: int = 2
    confirm_window: int = 3
    flip_angle: float = math.radians(30.0)
    flip_patience: int = 3
    branch_memory: float = 0.85  # fading factor of the IPPE branch evidence (per frame)
    branch_min_angle: float = math.radians(5.0)  # branches closer than this: no ambiguity
    max_coast_s: float = 0.5
    coast_tau_s: float = 0.25
    reproj_scale_px: float = 2.0
    smooth: bool = True  # False: only ID confirmation, flip rejection and coasting

    def __post_init__(self) -> None:
        if not (1 <= self.confirm_hits <= self.confirm_window):
            raise MarkerServoError("tracker: need 1 <= confirm_hits <= confirm_window")
        if not (0.0 < self.orientation_gain <= 1.0):
            raise MarkerServoError("tracker: orientation_gain must be in (0, 1]")
        positives = (
            self.accel_noise,
            self.lateral_noise_at_1m,
            self.depth_noise_at_1m,
            self.coast_tau_s,
            self.reproj_scale_px,
        )
        if not all(math.isfinite(v) and v > 0 for v in positives):
            raise MarkerServoError("tracker: noise figures and time constants must be > 0")
        if not (self.max_coast_s >= 0 and self.flip_angle > 0 and self.flip_patience >= 0):
            raise MarkerServoError("tracker: max_coast_s, flip_angle, flip_patience out of range")


@dataclass
class _Track:
    x: Mat  # (p, ṗ) in the odometry frame
    P: Mat
    R: Mat  # orientation of the marker in the odometry frame
    t: float  # time of the state
    last_seen: float
    last: MarkerObservation
    hits: deque[bool] = field(default_factory=deque)
    confirmed: bool = False
    flip_count: int = 0
    conf: float = 1.0  # confidence last reported
    branch_score: float = 0.0  # > 0: IPPE's other branch fits the recent frames better


def _odom_T_base(odom: Odometry | None) -> Mat:
    if odom is None:
        return np.eye(4)
    return se3(rot_z(odom.theta), [odom.x, odom.y, 0.0])


def _slerp(Ra: Mat, Rb: Mat, w: float) -> Mat:
    """Ra moved by the fraction w along the geodesic to Rb."""
    d = Rotation.from_matrix(Ra.T @ Rb).as_rotvec()
    return np.asarray(Ra @ Rotation.from_rotvec(w * d).as_matrix())


class MarkerTracker:
    """Smooths marker poses over time (see the module docstring). One instance per stream."""

    def __init__(self, params: TrackerParams | None = None) -> None:
        self.params = params or TrackerParams()
        self._tracks: dict[TrackKey, _Track] = {}
        self._t: float | None = None
        self.flips_rejected = 0  # total over the stream (for benchmarks)
        self.glitches_suppressed = 0

    def reset(self) -> None:
        self._tracks.clear()
        self._t = None
        self.flips_rejected = 0
        self.glitches_suppressed = 0

    @property
    def n_tracks(self) -> int:
        return len(self._tracks)

    # --- filter pieces --------------------------------------------------------------------
    def _predict(self, tr: _Track, t: float) -> None:
        dt = t - tr.t
        if dt <= 0:
            return
        F = np.eye(6)
        F[:3, 3:] = dt * np.eye(3)
        q = self.params.accel_noise**2
        Q = np.zeros((6, 6))
        Q[:3, :3] = (dt**3 / 3.0) * q * np.eye(3)
        Q[:3, 3:] = Q[3:, :3] = (dt**2 / 2.0) * q * np.eye(3)
        Q[3:, 3:] = dt * q * np.eye(3)
        tr.x = F @ tr.x
        tr.P = F @ tr.P @ F.T + Q
        tr.t = t

    def _meas_cov(self, z_depth: float, R_odom_cam: Mat) -> Mat:
        p = self.params
        z = max(z_depth, 0.05)
        S = np.diag(
            [
                (p.lateral_noise_at_1m * z) ** 2,
                (p.lateral_noise_at_1m * z) ** 2,
                (p.depth_noise_at_1m * z * z) ** 2,
            ]
        )
        return np.asarray(R_odom_cam @ S @ R_odom_cam.T)

    def _correct(self, tr: _Track, pos: Mat, Rm: Mat) -> None:
        H = np.zeros((3, 6))
        H[:, :3] = np.eye(3)
        S = H @ tr.P @ H.T + Rm
        K = tr.P @ H.T @ np.linalg.inv(S)
        tr.x = tr.x + K @ (pos - H @ tr.x)
        tr.P = (np.eye(6) - K @ H) @ tr.P

    # --- main entry -----------------------------------------------------------------------
    def update(self, obs: Observation) -> Observation:
        """Fold one frame's markers into the tracks; return the tracked Observation."""
        if not obs.image_seen:
            return obs  # no new frame: nothing to fold in; the behaviour sees it is stale
        p = self.params
        t = float(obs.t)
        T_ob = _odom_T_base(obs.odometry)
        T_bc = np.asarray(obs.T_base_cam, dtype=np.float64)
        T_oc = T_ob @ T_bc
        T_co = inv(T_oc)
        out: list[MarkerObservation] = []
        seen: set[TrackKey] = set()
        for m in obs.markers:
            key = (m.dictionary, m.id)
            if key in seen or not np.all(np.isfinite(m.T_cam_marker)):
                continue
            seen.add(key)
            tr = self._tracks.get(key)
            T_om = T_oc @ np.asarray(m.T_cam_marker, dtype=np.float64)
            Rm = self._meas_cov(float(m.T_cam_marker[2, 3]), T_oc[:3, :3])
            if tr is None or t - tr.last_seen > p.max_coast_s:
                P0 = np.zeros((6, 6))
                P0[:3, :3] = Rm
                P0[3:, 3:] = np.eye(3) * 0.25  # (0.5 m/s)² prior on the marker's speed
                tr = _Track(
                    np.concatenate([T_om[:3, 3], np.zeros(3)]), P0, T_om[:3, :3], t, t, m,
                    deque(maxlen=p.confirm_window),
                )  # fmt: skip
                if m.ambiguity > 0:  # the first frame's evidence for its best branch
                    e = max(m.reprojection_error_px, 1e-6)
                    tr.branch_score = e**2 - (e / m.ambiguity) ** 2
                self._tracks[key] = tr
                R_used = T_om[:3, :3]
                T_used_cam = np.asarray(m.T_cam_marker)
            else:
                self._predict(tr, t)
                R_used, T_used_cam = self._orientation(tr, m, T_oc)
                if p.smooth:
                    self._correct(tr, T_om[:3, 3], Rm)
                    tr.R = _slerp(tr.R, R_used, p.orientation_gain)
                else:
                    tr.x[:3] = T_om[:3, 3]
                    tr.R = R_used
            tr.hits.append(True)
            tr.last_seen = t
            tr.last = m
            if not tr.confirmed and sum(tr.hits) >= p.confirm_hits:
                tr.confirmed = True
            if not tr.confirmed:
                continue
            T_cm = T_co @ se3(tr.R, tr.x[:3]) if p.smooth else T_used_cam
            frac = sum(tr.hits) / p.confirm_window
            conf = math.exp(-max(m.reprojection_error_px, 0.0) / p.reproj_scale_px) * frac
            tr.conf = conf
            out.append(self._emit(m, T_cm, T_bc, obs, conf, t, reproject=p.smooth))
        for key, tr in list(self._tracks.items()):
            if key in seen:
                continue
            tr.hits.append(False)
            age = t - tr.last_seen
            if age > p.max_coast_s or (not tr.confirmed and sum(tr.hits) == 0):
                if not tr.confirmed:
                    self.glitches_suppressed += 1
                del self._tracks[key]
                continue
            if not tr.confirmed:
                continue
            self._predict(tr, t)
            T_cm = T_co @ se3(tr.R, tr.x[:3])
            conf = tr.conf * math.exp(-age / p.coast_tau_s)
            out.append(self._emit(tr.last, T_cm, T_bc, obs, conf, t, reproject=True))
        self._t = t
        return replace(obs, markers=tuple(out))

    def _orientation(self, tr: _Track, m: MarkerObservation, T_oc: Mat) -> tuple[Mat, Mat]:
        """The measured orientation to fold in (odom frame) and its T_cam_marker.

        With IPPE's alternative: keep the branch that explains the recent frames best.
        Each frame adds e_track² − e_other² (reprojection errors of the solution nearest
        the track and of the other one) to a fading score; the track changes branch only
        when the score turns positive, so a one-frame flip is outvoted by the frames
        before it, while a track that started on the wrong branch is corrected after a
        few frames. Without an alternative: a jump is ignored for ``flip_patience``
        frames, then accepted.
        """
        p = self.params
        T_cm = np.asarray(m.T_cam_marker, dtype=np.float64)
        R_meas = (T_oc @ T_cm)[:3, :3]
        alt = m.T_cam_marker_alternative
        if alt is not None and np.all(np.isfinite(alt)) and m.ambiguity > 0:
            T_alt = np.asarray(alt, dtype=np.float64)
            R_alt = (T_oc @ T_alt)[:3, :3]
            if angle_between(R_meas, R_alt) > p.branch_min_angle:
                e_best = max(m.reprojection_error_px, 1e-6)
                e_alt = e_best / m.ambiguity
                sep = angle_between(R_meas, R_alt)
                d_best, d_alt = angle_between(tr.R, R_meas), angle_between(tr.R, R_alt)
                # the track names a branch only when clearly nearer one (not in between)
                best_is_track = d_best <= d_alt or d_best - d_alt < 0.5 * sep
                e_same, e_other = (e_best, e_alt) if best_is_track else (e_alt, e_best)
                tr.branch_score = p.branch_memory * tr.branch_score + e_same**2 - e_other**2
                if tr.branch_score > 0:  # the other branch explains recent frames better
                    best_is_track = not best_is_track
                    tr.branch_score = -(e_other**2 - e_same**2)
                    tr.R = R_meas if best_is_track else R_alt  # jump: no SLERP across branches
                tr.flip_count = 0
                if best_is_track:
                    return R_meas, T_cm
                self.flips_rejected += 1
                return R_alt, T_alt
        if angle_between(tr.R, R_meas) <= p.flip_angle:
            tr.flip_count = 0
            return R_meas, T_cm
        if alt is not None and np.all(np.isfinite(alt)):  # no error ratio: nearest the track
            T_alt = np.asarray(alt, dtype=np.float64)
            R_alt = (T_oc @ T_alt)[:3, :3]
            if angle_between(tr.R, R_alt) < angle_between(tr.R, R_meas):
                tr.flip_count = 0
                self.flips_rejected += 1
                return R_alt, T_alt
        tr.flip_count += 1
        if tr.flip_count > p.flip_patience:  # persistent: the marker really turned
            tr.flip_count = 0
            tr.R = R_meas
            return R_meas, T_cm
        self.flips_rejected += 1
        T_keep = inv(T_oc) @ se3(tr.R, (T_oc @ T_cm)[:3, 3])
        return tr.R, T_keep

    def _emit(
        self,
        m: MarkerObservation,
        T_cam_marker: Mat,
        T_base_cam: Mat,
        obs: Observation,
        confidence: float,
        t: float,
        reproject: bool,
    ) -> MarkerObservation:
        corners, corners_n = m.corners, m.corners_normalized
        if reproject:
            obj = marker_object_points(m.size)
            pc = obj @ T_cam_marker[:3, :3].T + T_cam_marker[:3, 3]
            if np.all(pc[:, 2] > 1e-6):
                corners_n = pc[:, :2] / pc[:, 2:3]
                if obs.camera is not None:
                    px = obs.camera.project(pc)
                    if np.all(np.isfinite(px)):
                        corners = px
        return replace(
            m,
            corners=np.asarray(corners, dtype=np.float64),
            corners_normalized=np.asarray(corners_n, dtype=np.float64),
            T_cam_marker=T_cam_marker,
            T_base_marker=T_base_cam @ T_cam_marker,
            stamp=t,
            confidence=float(min(max(confidence, 0.0), 1.0)),
        )
