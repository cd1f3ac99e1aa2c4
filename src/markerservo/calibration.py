"""Camera calibration from views of a chessboard or ChArUco board (seed 002: "we calibrated
the camera using a checkerboard", ROS ``cameracalibrator.py --size 8x6 --square 0.08``).

For every view the board's inner corners are found (``cv2.findChessboardCorners`` +
``cornerSubPix``, ``findChessboardCornersSB`` as the fallback, or
``cv2.aruco.CharucoDetector``) and the view is screened: too few corners, blurred, or a
near-duplicate of a view already kept. The intrinsics then minimise the reprojection
error of seed 000 eq. (1), lambda [u v 1]^T = K [R|t] [X Y Z 1]^T with the lens model's
distortion of the normalised coordinates, over all kept views (``cv2.calibrateCamera`` for
plumb_bob, ``cv2.fisheye.calibrate`` for the equidistant fisheye). Views whose own error
is far above the others' are dropped and the fit repeated.

No I/O here: images come in as arrays and the result carries the coverage image; the
``markerservo calibrate`` command reads files and writes the camera_info YAML.
"""

from __future__ import annotations

import colorsys
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from functools import partial
from typing import Any, Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from markerservo.boards import BoardSpec
from markerservo.camera import CameraModel
from markerservo.errors import MarkerServoError
from markerservo.markers import to_gray

Model = Literal["plumb_bob", "fisheye"]
FloatArray = NDArray[np.float64]

MIN_VIEWS = 5
DEFAULT_MAX_BLUR_PX = 5.0  # edge 10-90 % rise (px); sharp images ~1.5-3 px, OpenCV advises < ~3
DEFAULT_DUPLICATE_FRACTION = 0.01  # mean corner shift, as a fraction of the image diagonal
DEFAULT_OUTLIER_FACTOR = 3.0  # view RMS above this many times the median view RMS
MIN_OUTLIER_PX = 0.25  # ...and above this, so that a spread of good sub-pixel views never counts
CORNER_OUTLIER_FACTOR = 6.0  # one ChArUco corner: error above this many times the median...
MIN_CORNER_PX = 0.5  # ...and above this
COVERAGE_GRID = (8, 6)
DETECT_MAX_SIDE = 1600  # px: larger images are searched downscaled (see _chessboard)
_BLUR_WINDOW = 21  # local contrast window (px): spans edges blurred up to sigma ~4 px
_MIN_EDGE_CONTRAST = 40.0  # grey levels


@dataclass(frozen=True, eq=False)
class BoardView:
    """The corners found in one image: Nx2 pixels, Nx3 board-frame points, the ChArUco
    corner ids (None for a chessboard) and the edge blur (px) around the board."""

    name: str
    image_points: FloatArray
    object_points: FloatArray
    ids: NDArray[np.int32] | None
    blur_px: float
    dropped: int = 0  # ChArUco corners left out as reprojection outliers


@dataclass(frozen=True, eq=False)
class CalibrationResult:
    """``per_image``: (name, RMS px) of every view used; ``rejected``: (name, reason).

    ``coverage`` is a BGR image of the frame with every corner drawn (coloured by view)
    over a grid whose cells are green where corners were seen; ``coverage_fraction`` is
    the share of those cells.
    """

    camera: CameraModel
    rms_px: float
    per_image: list[tuple[str, float]]
    rejected: list[tuple[str, str]]
    coverage: NDArray[np.uint8]
    coverage_fraction: float
    views: list[BoardView] = field(default_factory=list)


# --- corner finding -------------------------------------------------------------------
_SB_FLAGS = cv2.CALIB_CB_NORMALIZE_IMAGE  # EXHAUSTIVE: 3x slower on a miss, ACCURACY: 4x
_CLASSIC_FLAGS = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
_SUBPIX = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 40, 1e-3)


def _refine(gray: NDArray[np.uint8], pts: NDArray[Any], cols: int) -> FloatArray:
    """cornerSubPix with a window of ~0.3 of the smallest corner spacing (never reaching
    the neighbouring corners)."""
    p = np.asarray(pts, dtype=np.float32).reshape(-1, 2)
    grid = p.reshape(-1, cols, 2)
    steps = [np.linalg.norm(np.diff(grid, axis=1), axis=2).ravel()]
    if grid.shape[0] > 1:
        steps.append(np.linalg.norm(np.diff(grid, axis=0), axis=2).ravel())
    spacing = float(np.min(np.concatenate(steps)))
    win = int(np.clip(round(0.3 * spacing), 2, 25))
    out = cv2.cornerSubPix(gray, p.reshape(-1, 1, 2).copy(), (win, win), (-1, -1), _SUBPIX)
    return np.asarray(out, dtype=np.float64).reshape(-1, 2)


def _refine_charuco(gray: NDArray[np.uint8], pts: FloatArray, board: BoardSpec) -> FloatArray:
    """cornerSubPix again, with the window inside the white ring between a corner and the
    markers (OpenCV's fixed window reaches into the markers on small boards, and its
    homography-interpolated start is off on distorted lenses)."""
    if len(pts) < 2:
        return pts
    d = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=2)
    np.fill_diagonal(d, np.inf)
    spacing = float(np.median(d.min(axis=1)))  # one square, in pixels, near the corners
    assert board.marker is not None
    ring = 0.5 * (board.square - board.marker) / board.square * spacing
    win = int(np.clip(math.floor(0.8 * ring), 2, 15))
    out = np.asarray(pts, dtype=np.float32).reshape(-1, 1, 2).copy()
    for _ in range(2):  # a second pass from the better start
        out = np.asarray(cv2.cornerSubPix(gray, out, (win, win), (-1, -1), _SUBPIX), np.float32)
    refined = np.asarray(out, dtype=np.float64).reshape(-1, 2)
    # A corner that wandered more than the ring's width found some other edge: keep the
    # detector's.
    moved = np.linalg.norm(refined - pts, axis=1) > ring
    refined[moved] = pts[moved]
    return refined


def _chessboard(gray: NDArray[np.uint8], board: BoardSpec) -> FloatArray | None:
    """Classic detector + cornerSubPix (as ROS camera_calibration): on rendered boards its
    corners were 0.05 px from the truth against 0.2 px for findChessboardCornersSB, which
    is the fallback because it finds boards the classic one misses (blur, noise, glare).

    Large images are searched at most DETECT_MAX_SIDE px wide (as ROS does: the detectors
    take seconds on a 12 MP photo and miss boards whose squares are hundreds of pixels)
    and the corners refined at full resolution.
    """
    pattern = board.inner_corners
    h, w = gray.shape[:2]
    scale = min(1.0, DETECT_MAX_SIDE / max(h, w))
    small = gray
    if scale < 1.0:
        size = (max(1, round(w * scale)), max(1, round(h * scale)))
        small = np.asarray(cv2.resize(gray, size, interpolation=cv2.INTER_AREA), np.uint8)
    ok, corners = cv2.findChessboardCorners(small, pattern, flags=_CLASSIC_FLAGS)
    if not ok or corners is None:
        ok, corners = cv2.findChessboardCornersSB(small, pattern, flags=_SB_FLAGS)
        if not ok or corners is None:
            return None
    pts = np.asarray(corners, dtype=np.float64).reshape(-1, 2)
    if scale < 1.0:
        # pixel centres: u_full + 0.5 = (u_small + 0.5) * (w / w_small)
        pts = (pts + 0.5) * np.array([w / small.shape[1], h / small.shape[0]]) - 0.5
        pts = _refine(gray, pts, pattern[0])  # the coarse corners are up to 1/scale px off
    return _refine(gray, pts, pattern[0])


def _charuco_detector(board: BoardSpec) -> cv2.aruco.CharucoDetector:
    params = cv2.aruco.CharucoParameters()
    params.tryRefineMarkers = True
    return cv2.aruco.CharucoDetector(board.cv_board, params)


def min_corners(board: BoardSpec) -> int:
    """Corners a view needs: the whole chessboard, or 40 % of a ChArUco board (>= 6)."""
    if board.kind == "chessboard":
        return board.corner_count
    return max(6, math.ceil(0.4 * board.corner_count))


def find_corners(gray: NDArray[Any], board: BoardSpec) -> tuple[FloatArray, FloatArray] | str:
    """(image points Nx2, object points Nx3) of the board's inner corners, or the reason
    why the view is unusable ("board not found", "too few corners ...")."""
    view = _find(np.asarray(gray), board, None)
    if isinstance(view, str):
        return view
    return view[0], view[1]


def _find(
    gray: NDArray[Any], board: BoardSpec, detector: cv2.aruco.CharucoDetector | None
) -> tuple[FloatArray, FloatArray, NDArray[np.int32] | None] | str:
    gray = to_gray(gray, "bgr")  # 8-bit; HxW stays as it is, BGR(A) is converted
    if board.kind == "chessboard":
        pts = _chessboard(gray, board)
        if pts is None:
            w, h = board.inner_corners
            return f"board not found (no {w}x{h} chessboard)"
        return pts, board.object_points(), None
    det = detector or _charuco_detector(board)
    corners, ids, marker_corners, _ = det.detectBoard(gray)
    n_markers = 0 if marker_corners is None else len(marker_corners)
    if corners is None or ids is None or len(ids) == 0:
        if n_markers == 0:
            return "board not found (no ChArUco markers)"
        return f"board not found ({n_markers} markers but no ChArUco corners)"
    ids = np.asarray(ids, dtype=np.int32).reshape(-1)
    need = min_corners(board)
    if ids.size < need:
        return f"too few corners ({ids.size} of {board.corner_count}, need {need})"
    img = _refine_charuco(gray, np.asarray(corners, dtype=np.float64).reshape(-1, 2), board)
    obj = board.object_points()[ids]
    if board.cv_board.checkCharucoCornersCollinear(ids.reshape(-1, 1)):
        return "corners are collinear (only one row of the board seen)"
    return img, obj, ids


# --- screening ------------------------------------------------------------------------
def edge_blur_px(gray: NDArray[Any], image_points: NDArray[Any] | None = None) -> float:
    """Width (px) of the 10-90 % rise of the sharpest edges, near the board's corners
    (or anywhere in the image when no corners are given); NaN when there are no edges.

    A step of contrast C blurred by a Gaussian of sigma s has a peak gradient
    C / (s sqrt(2 pi)) and a 10-90 % rise of 2.563 s. C is measured locally (max - min in
    a window), so unlike the variance of the Laplacian the result depends neither on the
    contrast nor on how many pixels a square spans: one threshold suits every board.
    """
    g = np.asarray(gray, dtype=np.float32)
    h, w = g.shape[:2]
    if image_points is not None and len(image_points) >= 3:
        mask = np.zeros((h, w), np.uint8)
        hull = cv2.convexHull(np.asarray(image_points, dtype=np.float32).reshape(-1, 1, 2))
        cv2.fillConvexPoly(mask, np.round(hull).astype(np.int32), 255)
        sel = cv2.dilate(mask, np.ones((9, 9), np.uint8)) > 0
    else:
        sel = np.ones((h, w), bool)
    k = np.ones((_BLUR_WINDOW, _BLUR_WINDOW), np.uint8)
    local = cv2.dilate(g, k) - cv2.erode(g, k)  # local contrast C
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3, scale=1.0 / 8.0)
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3, scale=1.0 / 8.0)
    mag = np.hypot(gx, gy)
    ridge = mag >= cv2.dilate(mag, np.ones((3, 3), np.uint8))  # edge centres
    cand = sel & ridge & (local >= _MIN_EDGE_CONTRAST) & (mag > 0.02 * local)
    if int(cand.sum()) < 20:
        return float("nan")
    sigma = local[cand] / (mag[cand] * math.sqrt(2.0 * math.pi))
    # The central difference of a perfect step already spreads over ~1 px (variance 1/3).
    s = float(np.percentile(sigma, 25))  # the sharpest quarter: edges seen face-on
    return 2.563 * math.sqrt(max(s * s - 1.0 / 3.0, 0.0))


def _duplicate_of(view: BoardView, kept: list[BoardView], tol_px: float) -> str | None:
    """The kept view whose shared corners moved less than ``tol_px`` on average."""
    for other in kept:
        if view.ids is None or other.ids is None:
            if len(view.image_points) != len(other.image_points):
                continue
            a, b = view.image_points, other.image_points
            d = min(
                float(np.linalg.norm(a - b, axis=1).mean()),
                float(np.linalg.norm(a - b[::-1], axis=1).mean()),  # found from the other end
            )
        else:
            common, ia, ib = np.intersect1d(view.ids, other.ids, return_indices=True)
            if common.size < 0.5 * max(view.ids.size, other.ids.size):
                continue
            d = float(np.linalg.norm(view.image_points[ia] - other.image_points[ib], axis=1).mean())
        if d < tol_px:
            return other.name
    return None


# --- calibration ----------------------------------------------------------------------
def _fit(
    views: list[BoardView], size: tuple[int, int], model: Model, k_coefficients: int
) -> tuple[FloatArray, FloatArray, list[FloatArray]]:
    """K, dist and every view's per-corner reprojection errors (px) of one fit."""
    obj = [np.asarray(v.object_points, np.float64).reshape(-1, 1, 3) for v in views]
    img = [np.asarray(v.image_points, np.float64).reshape(-1, 1, 2) for v in views]
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-12)
    try:
        if model == "fisheye":
            flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
            _, K, D, rvecs, tvecs = cv2.fisheye.calibrate(
                obj, img, size, np.zeros((3, 3)), np.zeros(4), flags=flags, criteria=crit
            )
        else:
            flags = {2: cv2.CALIB_FIX_K3, 3: 0, 6: cv2.CALIB_RATIONAL_MODEL}[k_coefficients]
            obj32 = [o.astype(np.float32) for o in obj]
            img32 = [i.astype(np.float32) for i in img]
            _, K, D, rvecs, tvecs = cv2.calibrateCamera(
                obj32, img32, size, None, None, flags=flags, criteria=crit
            )
    except cv2.error as exc:
        raise MarkerServoError(
            f"the {model} calibration did not converge ({str(exc).strip().splitlines()[-1]}); "
            "record more varied views (tilt the board, fill the corners of the image)"
        ) from exc
    K_out: FloatArray = np.asarray(K, dtype=np.float64)
    D_out: FloatArray = np.asarray(D, dtype=np.float64).reshape(-1)
    if model == "plumb_bob":
        D_out = D_out[: 8 if k_coefficients == 6 else 5]
    errs: list[FloatArray] = []
    for o, i, r, t in zip(obj, img, rvecs, tvecs, strict=True):
        if model == "fisheye":
            proj, _ = cv2.fisheye.projectPoints(o, r, t, K_out, D_out)
        else:
            proj, _ = cv2.projectPoints(o, r, t, K_out, D_out)
        e = np.asarray(proj, dtype=np.float64).reshape(-1, 2) - i.reshape(-1, 2)
        errs.append(np.linalg.norm(e, axis=1))
    return K_out, D_out, errs


def _rms(e: FloatArray) -> float:
    return float(np.sqrt(np.mean(e * e)))


def _hsv_color(k: int, n: int) -> tuple[int, int, int]:
    r, g, b = colorsys.hsv_to_rgb((k / max(n, 1)) * 0.85, 0.9, 1.0)
    return int(b * 255), int(g * 255), int(r * 255)


def coverage_image(
    views: list[BoardView],
    size: tuple[int, int],
    background: NDArray[Any] | None = None,
    grid: tuple[int, int] = COVERAGE_GRID,
) -> tuple[NDArray[np.uint8], float]:
    """Every corner drawn (one colour per view) over a grid, green cells where corners
    were seen and red where none were; returns the image and the covered share."""
    w, h = size
    if background is not None and background.shape[:2] == (h, w):
        gray = to_gray(np.asarray(background), "bgr")
        img = cv2.cvtColor((gray * 0.35).astype(np.uint8), cv2.COLOR_GRAY2BGR)
    else:
        img = np.full((h, w, 3), 30, np.uint8)
    gx, gy = grid
    hits = np.zeros((gy, gx), bool)
    for v in views:
        p = v.image_points
        cx = np.clip((p[:, 0] / w * gx).astype(int), 0, gx - 1)
        cy = np.clip((p[:, 1] / h * gy).astype(int), 0, gy - 1)
        hits[cy, cx] = True
    tint = img.copy()
    for r in range(gy):
        for c in range(gx):
            x0, x1 = round(c * w / gx), round((c + 1) * w / gx)
            y0, y1 = round(r * h / gy), round((r + 1) * h / gy)
            color = (0, 160, 0) if hits[r, c] else (0, 0, 170)
            cv2.rectangle(tint, (x0, y0), (x1, y1), color, -1)
    img = cv2.addWeighted(img, 0.7, tint, 0.3, 0.0)
    for c in range(1, gx):
        x = round(c * w / gx)
        cv2.line(img, (x, 0), (x, h - 1), (110, 110, 110), 1)
    for r in range(1, gy):
        y = round(r * h / gy)
        cv2.line(img, (0, y), (w - 1, y), (110, 110, 110), 1)
    radius = max(2, round(min(w, h) / 240))
    for k, v in enumerate(views):
        color = _hsv_color(k, len(views))
        for x, y in np.round(v.image_points * 16).astype(np.int32):
            cv2.circle(img, (int(x), int(y)), radius * 16, color, -1, cv2.LINE_AA, shift=4)
    frac = float(hits.mean())
    text = f"{len(views)} views, {frac * 100:.0f}% of the {gx}x{gy} grid covered"
    scale = max(0.4, min(w, h) / 900)
    cv2.putText(img, text, (8, round(24 * scale / 0.6)), cv2.FONT_HERSHEY_SIMPLEX, scale,
                (255, 255, 255), max(1, round(scale * 2)), cv2.LINE_AA)  # fmt: skip
    return np.asarray(img, dtype=np.uint8), frac


_Fit = tuple[FloatArray, FloatArray, list[FloatArray]]  # K, dist, per-corner errors per view


@dataclass(frozen=True, eq=False)
class _Screening:
    """The views kept and rejected, the frame size and the first kept image (gray)."""

    kept: list[BoardView]
    rejected: list[tuple[str, str]]
    size: tuple[int, int] | None
    first: NDArray[Any] | None


def _check_options(model: str, k_coefficients: int) -> None:
    """Raise for an unknown lens model or number of radial coefficients."""
    if model not in ("plumb_bob", "fisheye"):
        raise MarkerServoError(f"unknown camera model {model!r}; use plumb_bob or fisheye")
    if k_coefficients not in (2, 3, 6):
        raise MarkerServoError(f"k_coefficients must be 2, 3 or 6, got {k_coefficients}")


def _not_found_reason(gray: NDArray[np.uint8], reason: str, max_blur_px: float) -> str:
    """The detector's reason, prefixed with the blur when a blurred image hid the board."""
    if reason.startswith("board not found"):
        blur = edge_blur_px(gray)
        if math.isfinite(blur) and blur > max_blur_px:
            return f"blurred (edges {blur:.1f} px wide) and {reason}"
    return reason


def _screen_image(
    img_name: str,
    arr: NDArray[Any],
    size: tuple[int, int],
    board: BoardSpec,
    detector: cv2.aruco.CharucoDetector | None,
    kept: list[BoardView],
    max_blur_px: float,
    duplicate_fraction: float,
) -> tuple[BoardView, NDArray[np.uint8]] | str:
    """One image's view and gray image, or why it is rejected: size, board, blur, duplicate."""
    h, w = arr.shape[:2]
    if (w, h) != size:
        return f"image is {w}x{h}, the others {size[0]}x{size[1]}"
    try:
        gray = to_gray(arr, "bgr")
    except MarkerServoError as exc:
        return str(exc)
    found = _find(gray, board, detector)
    if isinstance(found, str):
        return _not_found_reason(gray, found, max_blur_px)
    pts, obj, ids = found
    blur = edge_blur_px(gray, pts)
    if not blur <= max_blur_px:
        return f"blurred (edges {blur:.1f} px wide, limit {max_blur_px:g} px)"
    view = BoardView(img_name, pts, obj, ids, blur)
    dup = _duplicate_of(view, kept, duplicate_fraction * math.hypot(*size))
    if dup is not None:
        return f"duplicate of {dup} (board in nearly the same place)"
    return view, gray


def _screen_views(
    images: Iterable[tuple[str, NDArray[Any]]],
    board: BoardSpec,
    size: tuple[int, int] | None,
    max_blur_px: float,
    duplicate_fraction: float,
) -> _Screening:
    """Find the board in every image and sort the views into kept and rejected ones."""
    detector = _charuco_detector(board) if board.kind == "charuco" else None
    kept: list[BoardView] = []
    rejected: list[tuple[str, str]] = []
    first: NDArray[Any] | None = None
    for img_name, image in images:
        arr = np.asarray(image)
        if arr.ndim not in (2, 3) or arr.size == 0:
            rejected.append((img_name, "not an image"))
            continue
        if size is None:
            size = (arr.shape[1], arr.shape[0])
        screened = _screen_image(
            img_name, arr, size, board, detector, kept, max_blur_px, duplicate_fraction
        )
        if isinstance(screened, str):
            rejected.append((img_name, screened))
            continue
        view, gray = screened
        kept.append(view)
        if first is None:
            first = gray.copy()
    return _Screening(kept, rejected, size, first)


def _too_few(n: int, min_views: int, rejected: list[tuple[str, str]]) -> MarkerServoError:
    """The error for too few usable views, listing every rejected view and its reason."""
    lines = "; ".join(f"{n_}: {r}" for n_, r in rejected) or "none"
    return MarkerServoError(
        f"only {n} usable view(s) of the board, need at least {min_views}; "
        f"unusable: {lines}. Record more views: tilt the board up to ~45 degrees and "
        "move it over the whole image"
    )


def _without_corners(view: BoardView, bad: NDArray[np.bool_]) -> BoardView:
    """The view with the corners flagged in ``bad`` left out (and counted as dropped)."""
    assert view.ids is not None
    return replace(
        view,
        image_points=view.image_points[~bad],
        object_points=view.object_points[~bad],
        ids=view.ids[~bad],
        dropped=view.dropped + int(bad.sum()),
    )


def _trim_corners(
    views: list[BoardView], resid: list[FloatArray], need_corners: int
) -> list[BoardView] | None:
    """The views with their outlier ChArUco corners left out, or None when none lose any."""
    all_res = np.concatenate(resid)
    corner_limit = max(CORNER_OUTLIER_FACTOR * float(np.median(all_res)), MIN_CORNER_PX)
    out: list[BoardView] = []
    changed = False
    for v, e in zip(views, resid, strict=True):
        bad = e > corner_limit
        if v.ids is not None and bad.any() and int((~bad).sum()) >= need_corners:
            out.append(_without_corners(v, bad))
            changed = True
        else:
            out.append(v)
    return out if changed else None


def _view_outlier(
    resid: list[FloatArray], outlier_factor: float, min_views: int
) -> tuple[int, str] | None:
    """The index of the view far worse than the others and the reason, or None to keep all."""
    errs = [_rms(e) for e in resid]
    med = float(np.median(errs))
    worst = int(np.argmax(errs))
    if errs[worst] <= max(outlier_factor * med, MIN_OUTLIER_PX) or len(resid) <= min_views:
        return None
    return worst, f"reprojection outlier ({errs[worst]:.2f} px, median {med:.2f} px)"


def _drop_outliers(
    kept: list[BoardView],
    rejected: list[tuple[str, str]],
    fit: _Fit,
    refit: Callable[[list[BoardView]], _Fit],
    need_corners: int,
    outlier_factor: float,
    min_views: int,
) -> tuple[list[BoardView], list[tuple[str, str]], _Fit]:
    """Up to 8 passes of dropping outlier corners, else the worst view, each refitted."""
    for _ in range(8):
        trimmed = _trim_corners(kept, fit[2], need_corners)
        if trimmed is not None:
            kept = trimmed
        else:
            outlier = _view_outlier(fit[2], outlier_factor, min_views)
            if outlier is None:
                break
            k, reason = outlier
            rejected = [*rejected, (kept[k].name, reason)]
            kept = kept[:k] + kept[k + 1 :]
        fit = refit(kept)
    return kept, rejected, fit


def calibrate(
    images: Iterable[tuple[str, NDArray[Any]]],
    board: BoardSpec,
    model: Model = "plumb_bob",
    image_size: tuple[int, int] | None = None,
    *,
    k_coefficients: int = 2,
    max_blur_px: float = DEFAULT_MAX_BLUR_PX,
    duplicate_fraction: float = DEFAULT_DUPLICATE_FRACTION,
    outlier_factor: float = DEFAULT_OUTLIER_FACTOR,
    min_views: int = MIN_VIEWS,
    name: str = "camera",
) -> CalibrationResult:
    """Calibrate ``model`` from (name, image) pairs (BGR or gray) showing ``board``.

    ``k_coefficients`` (plumb_bob, as ROS ``--k-coefficients``): 2 fits k1 k2 p1 p2
    (k3 = 0, ROS's default), 3 adds k3, 6 the rational model (8 coefficients).
    Rejected views are listed with their reason; fewer than ``min_views`` usable views is
    a MarkerServoError that lists them.
    """
    _check_options(model, k_coefficients)
    screened = _screen_views(images, board, image_size, max_blur_px, duplicate_fraction)
    size = screened.size
    if size is None or len(screened.kept) < min_views:
        raise _too_few(len(screened.kept), min_views, screened.rejected)
    refit = partial(_fit, size=size, model=model, k_coefficients=k_coefficients)
    # Outlier passes. ChArUco views may lose single corners that landed on an edge of a
    # marker (steep views, thin white rings), as long as they keep min_corners; then whole
    # views far worse than the rest are dropped (mis-ordered corners, a bent board, motion
    # blur along the board), keeping at least min_views. Each change is followed by a fit.
    kept, rejected, (K, D, resid) = _drop_outliers(
        screened.kept,
        screened.rejected,
        refit(screened.kept),
        refit,
        min_corners(board),
        outlier_factor,
        min_views,
    )
    errs = [_rms(e) for e in resid]
    all_res = np.concatenate(resid)
    rms = _rms(all_res)
    K[0, 1] = 0.0  # no skew: CameraModel / ROS camera_info expect none
    camera = CameraModel(K, D, size[0], size[1], model, name)
    coverage, frac = coverage_image(kept, size, screened.first)
    return CalibrationResult(
        camera,
        rms,
        [(v.name, e) for v, e in zip(kept, errs, strict=True)],
        rejected,
        coverage,
        frac,
        kept,
    )
