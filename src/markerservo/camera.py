"""Camera models: pinhole with plumb_bob distortion, and equidistant fisheye.

Seed 000 eq. (1): lambda [u v 1]^T = K [R|t] [X Y Z 1]^T, with lens distortion applied
to the normalised coordinates before K. File formats live in ``camera_files``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from markerservo.errors import CameraFileError, MarkerServoError

Model = Literal["plumb_bob", "fisheye"]
FloatArray = NDArray[np.float64]

_PLUMB_BOB_LENGTHS = (4, 5, 8)  # k1 k2 p1 p2 [k3 [k4 k5 k6]]


class ImageSizeWarning(UserWarning):
    """A camera model without an image size was used on an image: its size is taken from
    the image, which is only right if the calibration was made at that resolution."""


def principal_point_problem(K: NDArray[Any], width: int, height: int) -> str | None:
    """Why (cx, cy) cannot belong to a width x height image, or None when it can.

    0-based pixel centres: the image spans [-0.5, W - 0.5] x [-0.5, H - 0.5]. A principal
    point outside it is a unit mix-up (mm, normalised), a swapped width/height or a
    calibration of another resolution, never a lens."""
    cx, cy = float(K[0, 2]), float(K[1, 2])
    if -0.5 <= cx <= width - 0.5 and -0.5 <= cy <= height - 0.5:
        return None
    return (
        f"principal point ({cx:.6g}, {cy:.6g}) lies outside the {width}x{height} image; "
        "check that the image size and camera matrix belong to the same calibration"
    )


@dataclass(frozen=True, eq=False)
class CameraModel:
    """Intrinsics K (OpenCV convention, 0-based principal point), distortion and size.

    ``dist`` is (k1, k2, p1, p2[, k3[, k4, k5, k6]]) for ``plumb_bob`` and (k1..k4) for
    ``fisheye``. ``width``/``height`` are None when a file does not store them.
    """

    K: FloatArray
    dist: FloatArray = field(default_factory=lambda: np.zeros(5))
    width: int | None = None
    height: int | None = None
    model: Model = "plumb_bob"
    name: str = ""
    _maps: dict[Any, Any] = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        K = np.asarray(self.K, dtype=np.float64)
        if K.shape != (3, 3):
            raise CameraFileError(f"camera matrix K must be 3x3, got shape {K.shape}")
        if not np.all(np.isfinite(K)):
            raise CameraFileError("camera matrix K contains NaN or inf")
        if K[0, 0] <= 0 or K[1, 1] <= 0:
            raise CameraFileError(
                f"focal lengths must be positive (fx={K[0, 0]}, fy={K[1, 1]}); "
                "check that the calibration was saved correctly"
            )
        if not np.allclose(K[2], [0.0, 0.0, 1.0]) or K[1, 0] != 0 or abs(K[2, 0]) > 0:
            raise CameraFileError(
                f"camera matrix K must be upper triangular with K[2]=[0,0,1]; got {K.tolist()}"
            )
        dist = np.asarray(self.dist, dtype=np.float64).reshape(-1)
        if not np.all(np.isfinite(dist)):
            raise CameraFileError("distortion coefficients contain NaN or inf")
        if self.model == "plumb_bob":
            if dist.size == 0:
                dist = np.zeros(5)
            if dist.size not in _PLUMB_BOB_LENGTHS:
                raise CameraFileError(
                    f"plumb_bob distortion needs 4, 5 or 8 coefficients, got {dist.size}"
                )
        elif self.model == "fisheye":
            if dist.size == 0:
                dist = np.zeros(4)
            if dist.size != 4:
                raise CameraFileError(
                    f"fisheye distortion needs 4 coefficients (k1..k4), got {dist.size}"
                )
        else:
            raise CameraFileError(
                f"unknown camera model {self.model!r}; use 'plumb_bob' or 'fisheye'"
            )
        for label, value in (("width", self.width), ("height", self.height)):
            if value is not None and (int(value) != value or value <= 0):
                raise CameraFileError(f"image {label} must be a positive integer, got {value}")
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "dist", dist)
        if self.width is not None:
            object.__setattr__(self, "width", int(self.width))
        if self.height is not None:
            object.__setattr__(self, "height", int(self.height))

    # --- construction -------------------------------------------------------------
    @classmethod
    def from_fov(
        cls,
        width: int,
        height: int,
        hfov_deg: float,
        vfov_deg: float | None = None,
        name: str = "",
    ) -> CameraModel:
        """Ideal pinhole from the field of view (seed 001's "optimal camera matrix").

        f_x = (W/2) / tan(hfov/2); f_y likewise from vfov, or f_y = f_x (square pixels);
        the principal point at the image centre ((W-1)/2, (H-1)/2 in 0-based pixels).
        """
        if not (0 < hfov_deg < 180) or (vfov_deg is not None and not (0 < vfov_deg < 180)):
            raise MarkerServoError("field of view must be between 0 and 180 degrees")
        fx = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
        fy = fx if vfov_deg is None else (height / 2.0) / math.tan(math.radians(vfov_deg) / 2.0)
        K = np.array([[fx, 0, (width - 1) / 2.0], [0, fy, (height - 1) / 2.0], [0, 0, 1]])
        return cls(K=K, dist=np.zeros(5), width=width, height=height, name=name)

    @classmethod
    def load(cls, path: str | Path) -> CameraModel:
        """Load any supported calibration file (recognised by content)."""
        from markerservo.camera_files import load_camera

        return load_camera(path)

    def save(self, path: str | Path) -> None:
        """Save in the format the extension names (.yaml ROS, .xml/.yml OpenCV, .json, .mat)."""
        from markerservo.camera_files import save_camera

        save_camera(self, path)

    # --- accessors ----------------------------------------------------------------
    @property
    def fx(self) -> float:
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        return float(self.K[1, 2])

    @property
    def size(self) -> tuple[int, int]:
        """(width, height); raises when the model does not know its size."""
        if self.width is None or self.height is None:
            raise MarkerServoError(
                "this camera model has no image size; give width/height (e.g. camera.with_size(640, 480))"
            )
        return self.width, self.height

    def with_size(self, width: int, height: int) -> CameraModel:
        return CameraModel(self.K, self.dist, width, height, self.model, self.name)

    def for_image(self, width: int, height: int, source: str = "the image") -> CameraModel:
        """This model for a ``width`` x ``height`` image from ``source``.

        A model that knows its size must match the image (else a ``CameraFileError``). A
        model without one takes the image's, and says so once per model and size with an
        ``ImageSizeWarning``: K is only right at the resolution it was calibrated at, which
        the file did not record. Either way a principal point outside the image is refused.
        """
        if self.width is not None and self.height is not None:
            if (self.width, self.height) != (width, height):
                raise CameraFileError(
                    f"{source} is {width}x{height} but the camera was calibrated at "
                    f"{self.width}x{self.height}; give the calibration of this resolution "
                    "(or camera.rescale(w, h) for the same lens)"
                )
            sized = self
        else:
            key = ("for_image", width, height)
            if key in self._maps:  # warned already; the same sized copy every frame
                cached: CameraModel = self._maps[key]
                return cached
            sized = self.with_size(width, height)
            self._maps[key] = sized
            warnings.warn(
                ImageSizeWarning(
                    f"camera model{f' {self.name!r}' if self.name else ''} has no image size; "
                    f"assuming {width}x{height} from {source} (the calibration's resolution "
                    "must be this one)"
                ),
                stacklevel=2,
            )
        problem = principal_point_problem(self.K, width, height)
        if problem is not None:
            raise CameraFileError(f"{source}: {problem}")
        return sized

    def for_image_noted(
        self, width: int, height: int, source: str = "the image"
    ) -> tuple[CameraModel, list[str]]:
        """``for_image``, with its ``ImageSizeWarning`` returned as text (for a command to
        print as its own ``warning:`` line) instead of raised through ``warnings``."""
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", ImageSizeWarning)
            cam = self.for_image(width, height, source)
        return cam, [str(c.message) for c in caught if issubclass(c.category, ImageSizeWarning)]

    def to_dict(self) -> dict[str, Any]:
        """The plain JSON form (what ``camera show --json`` prints)."""
        return {
            "model": self.model,
            "width": self.width,
            "height": self.height,
            "K": self.K.tolist(),
            "dist": self.dist.tolist(),
            "name": self.name,
        }

    @property
    def distorted(self) -> bool:
        """True for a fisheye or any non-zero distortion coefficient."""
        return self.model == "fisheye" or bool(np.any(self.dist != 0))

    # --- geometry -----------------------------------------------------------------
    def project(self, points_cam: NDArray[Any]) -> FloatArray:
        """Project Nx3 points in the optical frame to Nx2 pixels (distortion applied).

        Points with z <= 0 are behind the camera and come back as NaN.
        """
        pts = np.asarray(points_cam, dtype=np.float64).reshape(-1, 3)
        out = np.full((pts.shape[0], 2), np.nan)
        front = pts[:, 2] > 1e-9
        if np.any(front):
            out[front] = self.distort_normalized(pts[front, :2] / pts[front, 2:3])
        return out

    def project_rt(self, obj: NDArray[Any], rvec: NDArray[Any], tvec: NDArray[Any]) -> FloatArray:
        """Object points (Nx3) seen from the pose (rvec, tvec) -> Nx2 pixels, in one OpenCV call.

        The fast path for reprojection errors; unlike ``project`` it does not mask points
        behind the camera, so use it for poses known to be in front (z > 0).
        """
        o = np.asarray(obj, dtype=np.float64).reshape(-1, 1, 3)
        r = np.asarray(rvec, dtype=np.float64).reshape(3, 1)
        t = np.asarray(tvec, dtype=np.float64).reshape(3, 1)
        if self.model == "fisheye":
            pix, _ = cv2.fisheye.projectPoints(o, r, t, self.K, self.dist)
        else:
            pix, _ = cv2.projectPoints(o, r, t, self.K, self.dist)
        return np.asarray(pix, dtype=np.float64).reshape(-1, 2)

    def distort_normalized(self, xy: NDArray[Any]) -> FloatArray:
        """Normalised image coordinates (x/z, y/z) -> distorted pixels."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        if xy.shape[0] == 0:
            return np.zeros((0, 2))
        if self.model == "fisheye":
            pix = cv2.fisheye.distortPoints(xy.reshape(-1, 1, 2), self.K, self.dist)
            return np.asarray(pix, dtype=np.float64).reshape(-1, 2)
        obj = np.hstack([xy, np.ones((xy.shape[0], 1))])
        pix, _ = cv2.projectPoints(obj, np.zeros(3), np.zeros(3), self.K, self.dist)
        return np.asarray(pix, dtype=np.float64).reshape(-1, 2)

    def undistort_points(self, pixels: NDArray[Any]) -> FloatArray:
        """Distorted pixels (Nx2) -> normalised coordinates (x/z, y/z) of the rays."""
        pix = np.asarray(pixels, dtype=np.float64).reshape(-1, 1, 2)
        if pix.shape[0] == 0:
            return np.zeros((0, 2))
        if self.model == "fisheye":
            und = cv2.fisheye.undistortPoints(pix, self.K, self.dist)
        else:
            crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-10)
            # Iterate to convergence: the 5-iteration default leaves pixels of error at the
            # corners of strongly distorted lenses. (4.x names this undistortPointsIter.)
            if hasattr(cv2, "undistortPointsIter"):
                und = cv2.undistortPointsIter(pix, self.K, self.dist, None, None, crit)
            else:
                und = cv2.undistortPoints(pix, self.K, self.dist, R=None, P=None, criteria=crit)
        return np.asarray(und, dtype=np.float64).reshape(-1, 2)

    def unproject(self, pixels: NDArray[Any], depth: float | NDArray[Any] = 1.0) -> FloatArray:
        """Pixels -> Nx3 points in the optical frame at the given depth (z)."""
        xy = self.undistort_points(pixels)
        z = np.broadcast_to(np.asarray(depth, dtype=np.float64), (xy.shape[0],))
        return np.column_stack([xy * z[:, None], z])

    # --- images -------------------------------------------------------------------
    def undistorted(self, alpha: float = 0.0) -> CameraModel:
        """The ideal pinhole camera that ``undistort_image`` produces (same K by default)."""
        return CameraModel(
            self.K.copy(), np.zeros(5), self.width, self.height, "plumb_bob", self.name
        )

    def _undistort_maps(self) -> tuple[NDArray[Any], NDArray[Any]]:
        key = "undistort"
        if key not in self._maps:
            size = self.size
            if self.model == "fisheye":
                m1, m2 = cv2.fisheye.initUndistortRectifyMap(
                    self.K, self.dist, np.eye(3), self.K, size, cv2.CV_16SC2
                )
            else:
                m1, m2 = cv2.initUndistortRectifyMap(
                    self.K, self.dist, np.eye(3), self.K, size, cv2.CV_16SC2
                )
            self._maps[key] = (m1, m2)
        maps: tuple[NDArray[Any], NDArray[Any]] = self._maps[key]
        return maps

    def undistort_image(self, image: NDArray[Any]) -> NDArray[Any]:
        """Remove lens distortion; the result follows ``self.undistorted()`` (maps cached).

        A model without an image size takes the image's (``for_image``: warned once) and
        is left as it is: it used to adopt the first image's size for good."""
        h, w = image.shape[:2]
        m1, m2 = self.for_image(w, h)._undistort_maps()
        return cv2.remap(image, m1, m2, cv2.INTER_LINEAR)

    def rescale(self, width: int, height: int) -> CameraModel:
        """The same lens at another resolution: K scales with the image, distortion does not.

        With 0-based pixel centres, u' = (u + 0.5) * s - 0.5.
        """
        w0, h0 = self.size
        sx, sy = width / w0, height / h0
        K = self.K.copy()
        K[0, 0] *= sx
        K[0, 1] *= sx
        K[0, 2] = (K[0, 2] + 0.5) * sx - 0.5
        K[1, 1] *= sy
        K[1, 2] = (K[1, 2] + 0.5) * sy - 0.5
        return CameraModel(K, self.dist.copy(), width, height, self.model, self.name)
