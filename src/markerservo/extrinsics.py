"""A fixed camera's pose from a file: ``T_world_cam`` (the camera's optical frame in the
world, floor z = 0) or ``T_cam_floor``, a 4x4 matrix in YAML or JSON, at the top level or
under ``extrinsics:``, as a list of rows, 16 numbers or OpenCV's ``{rows, cols, data}``.
``markerservo sim render`` writes ``<camera>_extrinsics.yaml`` in this form.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from markerservo.camera_files import MAX_TEXT_BYTES, NoAliasLoader, YamlAliasError
from markerservo.errors import CameraFileError

KEYS = ("T_world_cam", "T_cam_floor")


def _matrix(value: Any, key: str, path: Path) -> NDArray[np.float64]:
    if isinstance(value, dict) and "data" in value:  # ROS/OpenCV style {rows, cols, data}
        value = value["data"]
    try:
        M = np.asarray(value, dtype=np.float64).reshape(4, 4)
    except (TypeError, ValueError, OverflowError):  # OverflowError: an int like 10**400
        raise CameraFileError(f"{path}: {key} must be a 4x4 matrix (16 numbers)") from None
    R = M[:3, :3]
    if not (
        np.all(np.isfinite(M))
        and np.allclose(M[3], [0, 0, 0, 1])
        and np.allclose(R.T @ R, np.eye(3), atol=1e-4)
        and np.linalg.det(R) > 0
    ):
        raise CameraFileError(
            f"{path}: {key} is not a rigid transform (rotation, translation, last row 0 0 0 1)"
        )
    return M


def read_extrinsics(path: str | Path) -> tuple[str, NDArray[np.float64]] | None:
    """('T_world_cam' | 'T_cam_floor', 4x4) from a YAML/JSON file, or None if it has none
    (a calibration file without extrinsics, a binary .mat)."""
    p = Path(path)
    try:
        if p.stat().st_size > MAX_TEXT_BYTES:  # a MATLAB file beside them, not YAML/JSON
            return None
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    try:
        # no aliases: a 1 kB YAML of nested aliases expands to gigabytes ("billion laughs")
        doc = yaml.load(text.replace("%YAML:1.0", "", 1), Loader=NoAliasLoader)
    except YamlAliasError as exc:
        raise CameraFileError(f"{p}: {exc}") from None
    except yaml.YAMLError:
        return None  # not YAML (XML, JSON with tabs, ...): no extrinsics in it
    except ValueError:  # an integer of thousands of digits
        return None
    except RecursionError:
        raise CameraFileError(f"{p}: YAML is nested too deeply to hold extrinsics") from None
    if not isinstance(doc, dict):
        return None
    for key in KEYS:
        for holder in (doc, doc.get("extrinsics")):
            if isinstance(holder, dict) and key in holder:
                return key, _matrix(holder[key], key, p)
    return None


def load_extrinsics(path: str | Path) -> NDArray[np.float64]:
    """T_world_cam from a file that must hold it (T_cam_floor is inverted), else a
    CameraFileError saying what the file should contain."""
    p = Path(path)
    if not p.is_file():
        raise CameraFileError(f"extrinsics file {p} not found")
    size = p.stat().st_size
    if size > MAX_TEXT_BYTES:  # not read: a pose file is a few hundred bytes
        raise CameraFileError(f"{p}: is {size} bytes, too large for an extrinsics file")
    found = read_extrinsics(p)
    if found is None:
        raise CameraFileError(
            f"{p} holds no T_world_cam (nor T_cam_floor): write a 4x4 matrix under that key, "
            "as `markerservo sim render` does in <camera>_extrinsics.yaml"
        )
    key, M = found
    return M if key == "T_world_cam" else np.asarray(np.linalg.inv(M), dtype=np.float64)
