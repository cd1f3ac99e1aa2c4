"""Camera calibration files: ROS camera_info YAML, OpenCV FileStorage, MATLAB .mat, JSON.

Files are recognised by their content, not their extension; the extension only chooses the
format when saving (``.yaml`` ROS, ``.yml``/``.xml`` OpenCV, ``.json``, ``.mat`` MATLAB).
Everything a file can get wrong becomes one ``CameraFileError`` (a ``MarkerServoError``)
naming the file. A MAT-file that reaches outside itself (HDF5 external links, external
storage, virtual datasets) or expands far beyond a calibration (``MAX_MAT_ELEMENTS``,
``MAX_MAT_DECODED_BYTES``) is refused before it is read.

Conventions (all models use OpenCV's: 0-based principal point, dist = k1 k2 p1 p2 [k3 ...]):

- ROS ``camera_calibration`` (``ost.yaml``): distortion_model ``plumb_bob`` (5 coefficients),
  ``rational_polynomial`` (8) or ``equidistant`` (4, OpenCV fisheye). ROS pixels are 0-based.
- MATLAB (``cameraIntrinsicsToOpenCV``): pixels are 1-based, so cx_cv = cx_matlab - 1; older
  releases store ``IntrinsicMatrix`` = K'; RadialDistortion [k1 k2 (k3)] and
  TangentialDistortion [p1 p2] become (k1, k2, p1, p2, k3); ImageSize is [height width].
"""

from __future__ import annotations

import contextlib
import errno
import io
import json
import math
import re
import stat
import struct
import warnings
import xml.etree.ElementTree as ET
import zlib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import cv2
import numpy as np
import yaml
from numpy.typing import NDArray

from markerservo.camera import CameraModel, principal_point_problem
from markerservo.errors import CameraFileError, MarkerServoError

FORMATS: dict[str, str] = {
    "ros-yaml": "ROS camera_info YAML",
    "ros-camera-info": "ROS CameraInfo message YAML (ros2 topic echo)",
    "opencv-yaml": "OpenCV FileStorage YAML",
    "opencv-xml": "OpenCV FileStorage XML",
    "matlab": "MATLAB .mat",
    "json": "markerservo JSON",
}

#: Which format ``save_camera`` writes for an extension.
SAVE_EXTENSIONS: dict[str, str] = {
    ".yaml": "ros-yaml",
    ".yml": "opencv-yaml",
    ".xml": "opencv-xml",
    ".json": "json",
    ".mat": "matlab",
}
_SAVE_FORMATS = ("ros-yaml", "opencv-yaml", "opencv-xml", "json", "matlab")

# Calibration files are a few kB; a text limit keeps a hostile file from eating memory.
# (MATLAB objects carry per-view extrinsics and keypoints, so they get more room.)
MAX_TEXT_BYTES = 1024 * 1024  # even libyaml takes about 2 s to read a 1 MB list
MAX_MAT_BYTES = 64 * 1024 * 1024
# What a MAT-file may expand to (zlib in v7, chunked compressed datasets in v7.3): a
# calibration holds thousands of numbers, so a bigger array is a decompression bomb.
MAX_MAT_ELEMENTS = 1_000_000  # in any one array
MAX_MAT_DECODED_BYTES = MAX_MAT_BYTES  # decompressed, all arrays together
MAX_MAT_OBJECTS = 100_000  # HDF5 groups, datasets and links
_MAT_MAX_DEPTH = 64

_ROS_MODELS: dict[str, str] = {
    "plumb_bob": "plumb_bob",
    "rational_polynomial": "plumb_bob",  # OpenCV's 8-coefficient form of the same model
    "equidistant": "fisheye",
    "fisheye": "fisheye",
}
_MATLAB_CLASSES = ("cameraParameters", "cameraIntrinsics")
_OPENCV_K_NAMES = ("camera_matrix", "cameraMatrix", "K", "intrinsics")
_OPENCV_D_NAMES = ("distortion_coefficients", "dist_coeffs", "distCoeffs", "D", "dist")


@dataclass(frozen=True)
class CameraFileInfo:
    """Where a camera model came from: the file, the format it was read as, and a detail."""

    path: Path
    format: str
    detail: str = ""

    @property
    def description(self) -> str:
        return FORMATS.get(self.format, self.format)


_MAX_SHOWN_PATH = 200  # characters of a path a message quotes in full


def _shown(path: Path) -> str:
    """The path as a message quotes it: a path of thousands of characters (the kernel's
    limit is 4096) is cut in the middle so the one-line message stays readable."""
    text = str(path)
    if len(text) <= _MAX_SHOWN_PATH:
        return text
    return f"{text[:80]}...({len(text)} characters)...{text[-80:]}"


def _err(path: Path, what: str) -> CameraFileError:
    return CameraFileError(f"{_shown(path)}: {what}", path)


# --- reading -------------------------------------------------------------------------


@dataclass(frozen=True)
class _Sniffed:
    format: str
    text: str = ""
    doc: Any = None  # the parsed YAML/JSON document, when parsing was needed to decide


def _os_problem(exc: OSError) -> str:
    """An OSError in words (ENAMETOOLONG, ELOOP, EACCES, EIO, ...)."""
    if exc.errno == errno.ENAMETOOLONG:
        return "path is too long for the file system (a name over 255 or a path over 4096 bytes)"
    return exc.strerror or type(exc).__name__


def _read_bytes(path: Path) -> bytes:
    try:
        st = path.stat()
    except FileNotFoundError:
        raise _err(path, "no such file; check the path to the calibration file") from None
    except OSError as exc:  # too long, a symlink loop, a component that is a file, no access
        raise _err(path, f"cannot be opened ({_os_problem(exc)})") from None
    except ValueError:  # a NUL byte in the path
        raise _err(path, "is not a valid path (it contains a NUL byte)") from None
    if stat.S_ISDIR(st.st_mode):
        raise _err(path, "is not a file (a directory?); give a calibration file")
    if not stat.S_ISREG(st.st_mode):  # a FIFO or device would block or never end
        raise _err(path, "is not a regular file (a pipe or device?); give a calibration file")
    size = st.st_size
    limit = MAX_MAT_BYTES if path.suffix.lower() == ".mat" else MAX_TEXT_BYTES
    if size > limit:
        raise _err(path, f"is {size} bytes, too large for a calibration file (limit {limit})")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise _err(path, f"cannot be read ({_os_problem(exc)})") from None
    if not data.strip():
        raise _err(
            path, "is empty; expected a camera calibration (ROS/OpenCV YAML, XML, .mat, JSON)"
        )
    return data


def _is_matlab(data: bytes) -> bool:
    # v5/v7 files start with a text header "MATLAB 5.0 MAT-file"; v7.3 is HDF5 with that
    # header in its 512-byte user block.
    return data.startswith(b"MATLAB") or data[:8] == b"\x89HDF\r\n\x1a\n"


class YamlAliasError(yaml.YAMLError):
    """A YAML alias (``*name``) in a file that must not have any."""


# libyaml's parser when PyYAML has it: the pure-Python one needs about 13 s for 1 MB of
# numbers, beyond the 10 s a bad input may take (the constructor stays Python either way)
_YamlLoader: type = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class NoAliasLoader(_YamlLoader):
    """safe_load that refuses aliases (``YamlAliasError``): no calibration needs them, and
    alias expansion is how a "billion laughs" YAML bomb turns a few hundred bytes into
    gigabytes. An alias is the same node met a second time (this works with libyaml's
    composer too, which a Python compose_node override would not see)."""

    def construct_object(self, node: yaml.Node, deep: bool = False) -> Any:
        if node in self.constructed_objects or node in self.recursive_objects:
            raise YamlAliasError(
                "YAML aliases (*name) are not allowed in calibration files (the node at "
                f"line {node.start_mark.line + 1} is used again)"
            )
        return super().construct_object(node, deep)


def _load_yaml(text: str, path: Path) -> Any:
    try:
        docs = [d for d in yaml.load_all(text, Loader=NoAliasLoader) if d is not None]
    except YamlAliasError as exc:
        raise _err(path, str(exc)) from None
    except (yaml.YAMLError, ValueError) as exc:  # ValueError: e.g. a 5000-digit integer
        why = " ".join(str(exc).replace('"<unicode string>", ', "").split())
        raise _err(path, f"is not valid YAML: {why}") from None
    except RecursionError:
        raise _err(path, "YAML is nested too deeply to be a calibration file") from None
    if not docs:
        raise _err(path, "YAML holds no data; expected a camera calibration")
    # `ros2 topic echo` ends each message with '---'; take the first document.
    return docs[0]


def _sniff(path: Path, data: bytes) -> _Sniffed:
    if _is_matlab(data):
        return _Sniffed("matlab")
    head = data[:8192]
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = ""
    if b"\0" in head or not text:
        if path.suffix.lower() == ".mat":
            return _Sniffed("matlab")  # e.g. a header-less v4 MAT-file; matio decides
        raise _err(
            path,
            "is a binary file, not a camera calibration "
            "(supported: ROS/OpenCV YAML, OpenCV XML, MATLAB .mat, JSON)",
        )
    body = text.lstrip()
    if body.startswith("<"):
        if "<!DOCTYPE" in body or "<!ENTITY" in body:
            raise _err(path, "XML with a DOCTYPE/ENTITY declaration is not accepted")
        if "<opencv_storage" not in body:
            raise _err(path, "is XML but not OpenCV FileStorage (no <opencv_storage> root)")
        return _Sniffed("opencv-xml", text)
    if body.startswith("{") or body.startswith("["):
        return _Sniffed("json", text)
    first = body.splitlines()[0] if body else ""
    # OpenCV 4 writes "%YAML:1.0" (not YAML PyYAML accepts), OpenCV 5 "%YAML 1.2"; both tag
    # matrices with !!opencv-matrix.
    if first.startswith("%YAML:") or "!!opencv-" in text:
        return _Sniffed("opencv-yaml", text)
    if first.startswith("%YAML"):
        return _Sniffed("opencv-yaml", text)
    doc = _load_yaml(text, path)
    if not isinstance(doc, Mapping):
        raise _err(path, "YAML is not a mapping of calibration fields")
    keys = set(_normalise_keys(doc))
    if "camera_matrix" in keys:
        return _Sniffed("ros-yaml", text, doc)
    if {"k", "K"} & keys and ({"d", "D", "distortion_model"} & keys):
        return _Sniffed("ros-camera-info", text, doc)
    if set(_OPENCV_K_NAMES) & keys:
        # OpenCV-style names without the %YAML header: FileStorage reads header-less YAML
        return _Sniffed("opencv-yaml", text)
    raise _err(
        path,
        "YAML does not look like a camera calibration: found keys "
        f"{sorted(map(str, keys))[:12]}, expected camera_matrix (ROS/OpenCV) or k/d (CameraInfo)",
    )


def detect_format(path: str | Path) -> str:
    """The format of a calibration file by its content: one of ``FORMATS``."""
    p = Path(path)
    return _sniff(p, _read_bytes(p)).format


def load_camera(path: str | Path) -> CameraModel:
    """Load any supported calibration file (recognised by content)."""
    return read_camera(path)[0]


def read_camera(path: str | Path) -> tuple[CameraModel, CameraFileInfo]:
    """Load a calibration file and say which format it was read as."""
    p = Path(path)
    data = _read_bytes(p)
    sniffed = _sniff(p, data)
    try:
        if sniffed.format == "matlab":
            _check_mat(p, data)
            camera, detail = _read_matlab(p)
        elif sniffed.format in ("opencv-yaml", "opencv-xml"):
            camera, detail = _read_opencv(p, sniffed.text, sniffed.format)
        elif sniffed.format == "json":
            camera, detail = _read_json(p, sniffed.text)
        elif sniffed.format == "ros-yaml":
            camera, detail = _read_ros(p, sniffed.doc)
        else:
            camera, detail = _read_ros_msg(p, sniffed.doc)
    except MarkerServoError as exc:
        if isinstance(exc, CameraFileError) and exc.path == p:
            raise  # names the file already
        raise _err(p, f"{exc} (read as {FORMATS[sniffed.format]})") from None
    return camera, CameraFileInfo(p, sniffed.format, detail)


# --- value helpers ---------------------------------------------------------------------


def _normalise_keys(doc: Mapping[Any, Any]) -> dict[str, Any]:
    # Lenient about OCR/hand-typed spellings like "image height" or "camera-matrix".
    return {re.sub(r"[\s\-]+", "_", str(k).strip()): v for k, v in doc.items()}


def _number(value: Any, label: str) -> float:
    if isinstance(value, bool) or value is None:
        raise CameraFileError(f"{label} is {value!r}, not a number")
    if isinstance(value, int) and abs(value) > 2**63:
        raise CameraFileError(f"{label} is {str(value)[:20]}..., out of range")
    if isinstance(value, int | float | np.integer | np.floating):
        return float(value)
    if isinstance(value, str):
        try:
            return float(value)  # e.g. "1e-05", which YAML 1.1 reads as a string
        except ValueError:
            pass
    raise CameraFileError(f"{label} is {value!r}, not a number")


def _numbers(values: Any, label: str) -> NDArray[np.float64]:
    if isinstance(values, str | bytes | Mapping) or not hasattr(values, "__iter__"):
        raise CameraFileError(f"{label} must be a list of numbers, got {values!r:.60}")
    return np.array([_number(v, f"{label}[{i}]") for i, v in enumerate(values)], dtype=np.float64)


def _ros_matrix(value: Any, label: str) -> NDArray[np.float64]:
    """A ROS/OpenCV {rows, cols, data} mapping (or a plain list) -> 2-D array."""
    if isinstance(value, Mapping):
        m = _normalise_keys(value)
        dt = str(m.get("dt", ""))
        if re.match(r"[2-9]", dt):
            raise CameraFileError(f"{label} has {dt[0]} channels (dt {dt!r}); expected 1")
        if "sizes" in m and "rows" not in m:  # OpenCV 5 writes 1-D arrays as opencv-nd-matrix
            sizes = [_count(v, f"{label}.sizes") for v in _numbers(m["sizes"], f"{label}.sizes")]
            data = _numbers(m.get("data", []), f"{label}.data")
            if len(sizes) not in (1, 2) or math.prod(sizes) != data.size:
                raise CameraFileError(f"{label} has sizes {sizes} but {data.size} data values")
            return data.reshape(sizes if len(sizes) == 2 else (1, -1))
        missing = [k for k in ("rows", "cols", "data") if k not in m]
        if missing:
            raise CameraFileError(
                f"{label} needs rows, cols and data; missing {', '.join(missing)}"
            )
        rows = _count(m["rows"], f"{label}.rows")
        cols = _count(m["cols"], f"{label}.cols")
        data = _numbers(m["data"], f"{label}.data")
        if rows * cols != data.size:
            raise CameraFileError(
                f"{label} says {rows}x{cols} = {rows * cols} values but data has {data.size}"
            )
        return data.reshape(rows, cols)
    if isinstance(value, list) and value and all(isinstance(r, list) for r in value):
        rows_ = [_numbers(r, f"{label}[{i}]") for i, r in enumerate(value)]
        if len({r.size for r in rows_}) != 1:
            raise CameraFileError(f"{label} rows have different lengths")
        return np.vstack(rows_)
    return _numbers(value, label).reshape(1, -1)


def _count(value: Any, label: str) -> int:
    v = _number(value, label)
    if not math.isfinite(v) or v != int(v) or v < 0:
        raise CameraFileError(f"{label} must be a non-negative integer, got {value!r}")
    return int(v)


def _as_K(m: NDArray[np.float64], label: str) -> NDArray[np.float64]:
    if m.shape == (3, 3):
        return m
    if m.shape == (1, 9):  # a plain list of 9
        return m.reshape(3, 3)
    raise CameraFileError(f"{label} must be a 3x3 matrix, got {m.shape[0]}x{m.shape[1]}")


def _as_vector(m: NDArray[np.float64], label: str) -> NDArray[np.float64]:
    if m.ndim == 2 and min(m.shape) > 1:
        raise CameraFileError(
            f"{label} must be a single row or column, got {m.shape[0]}x{m.shape[1]}"
        )
    return m.reshape(-1)


MAX_IMAGE_SIDE = 1_000_000  # pixels; a larger "size" is a typo or a hostile file


def _size(value: Any, label: str) -> int | None:
    if value is None:
        return None
    v = _number(value, label)
    if not math.isfinite(v) or v != int(v) or v < 0:
        raise CameraFileError(f"{label} must be a positive integer, got {value!r:.40}")
    if v > MAX_IMAGE_SIDE:
        raise CameraFileError(
            f"{label} is {int(v)} pixels, not a plausible image size (at most {MAX_IMAGE_SIDE})"
        )
    return int(v) or None  # ROS writes 0 for "not set"


def _ros_model(name: Any, ndist: int) -> tuple[str, str]:
    """ROS distortion_model name -> (CameraModel model, note)."""
    if name is None or name == "":
        return ("plumb_bob", "distortion_model missing; assumed plumb_bob")
    if not isinstance(name, str) or name.strip().lower() not in _ROS_MODELS:
        raise CameraFileError(
            f"unknown distortion_model {name!r:.60}; supported: {', '.join(_ROS_MODELS)}"
        )
    key = name.strip().lower()
    if key == "rational_polynomial" and ndist not in (0, 8):
        raise CameraFileError(f"rational_polynomial needs 8 coefficients, got {ndist}")
    return (_ROS_MODELS[key], "")


def _build(path: Path, **kwargs: Any) -> CameraModel:
    width, height = kwargs.get("width"), kwargs.get("height")
    if (width is None) != (height is None):
        given, missing = ("width", "height") if height is None else ("height", "width")
        raise _err(
            path,
            f"stores the image {given} but not its {missing}; give both (or neither, "
            "when the resolution is unknown)",
        )
    try:
        camera = CameraModel(**kwargs)
    except MarkerServoError as exc:
        raise _err(path, str(exc)) from None
    if camera.width is not None and camera.height is not None:
        problem = principal_point_problem(camera.K, camera.width, camera.height)
        if problem is not None:
            raise _err(path, problem)
    return camera


# --- ROS -----------------------------------------------------------------------------


def _read_ros(path: Path, doc: Mapping[Any, Any]) -> tuple[CameraModel, str]:
    d = _normalise_keys(doc)
    K = _as_K(_ros_matrix(d["camera_matrix"], "camera_matrix"), "camera_matrix")
    d_name = next((n for n in _OPENCV_D_NAMES if n in d), None)
    if d_name is None:
        # ost.yaml always has them (after camera_matrix): a file cut short, not a lens
        # without distortion, which ROS writes as five zeros
        raise CameraFileError(
            "has no distortion_coefficients (is the file cut short?); ROS camera_info "
            "stores them after camera_matrix, as {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]} "
            "for none"
        )
    dist = _as_vector(_ros_matrix(d[d_name], d_name), d_name)
    model_name = d.get("distortion_model", d.get("camera_model"))
    model, note = _ros_model(model_name, dist.size)
    name = _text(d.get("camera_name"))
    camera = _build(
        path,
        K=K,
        dist=dist,
        width=_size(d.get("image_width"), "image_width"),
        height=_size(d.get("image_height"), "image_height"),
        model=model,
        name=str(name),
    )
    return camera, note


def _read_ros_msg(path: Path, doc: Mapping[Any, Any]) -> tuple[CameraModel, str]:
    d = {str(k).lower(): v for k, v in doc.items()}
    if d.get("k") is None:
        raise CameraFileError("CameraInfo has no k (the 3x3 camera matrix, 9 numbers)")
    K = _as_K(_ros_matrix(d["k"], "k"), "k")
    if "d" not in d:
        # every CameraInfo has d (empty for none): a message without it was cut short
        raise CameraFileError(
            "CameraInfo has no d (is the file cut short?); write d: [] for no distortion"
        )
    dist = _as_vector(_ros_matrix(d["d"] or [], "d"), "d")
    model, note = _ros_model(d.get("distortion_model"), dist.size)
    header = d.get("header")
    frame = header.get("frame_id", "") if isinstance(header, Mapping) else ""
    camera = _build(
        path,
        K=K,
        dist=dist,
        width=_size(d.get("width"), "width"),
        height=_size(d.get("height"), "height"),
        model=model,
        name=_text(frame),
    )
    return camera, note


def _text(value: Any) -> str:
    """A name field as text: YAML reads a bare ``camera_name: 123`` as a number."""
    return "" if value is None else str(value)


def _fmt(x: float) -> str:
    # repr round-trips exactly; YAML 1.1 (PyYAML) only reads "1e-05" as a float with a dot.
    s = repr(float(x))
    if "e" in s and "." not in s.split("e")[0]:
        m, e = s.split("e")
        s = f"{m}.0e{e}"
    return s


def _yaml_str(text: str) -> str:
    """``text`` as a YAML scalar that reads back as exactly this string: bare when YAML
    would not retype it (``yes``, ``null``, ``1.50`` and ``0x1F`` are not strings to YAML
    1.1), else double-quoted with only escapes both PyYAML and OpenCV's reader know
    (``\\x`` for control characters; ``\\u`` only for what PyYAML takes as a line break)."""
    if re.fullmatch(r"[A-Za-z_][A-Za-z0-9_./-]*", text) and yaml.safe_load(text) == text:
        return text
    out = []
    for ch in text:
        cp = ord(ch)
        if ch in '"\\':
            out.append("\\" + ch)
        elif ch in "\n\t\r":
            out.append({"\n": "\\n", "\t": "\\t", "\r": "\\r"}[ch])
        elif cp < 0x20 or 0x7F <= cp <= 0x9F:
            out.append(f"\\x{cp:02x}")
        elif cp in (0x2028, 0x2029, 0xFEFF, 0xFFFE, 0xFFFF) or 0xD800 <= cp <= 0xDFFF:
            out.append(f"\\u{cp:04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _ros_block(name: str, m: NDArray[np.float64]) -> str:
    rows, cols = m.shape
    lines = []
    for r in range(rows):
        lines.append(", ".join(_fmt(v) for v in m[r]))
    data = (",\n" + " " * 10).join(lines)
    return f"{name}:\n  rows: {rows}\n  cols: {cols}\n  data: [{data}]\n"


def _dump_ros(model: CameraModel) -> bytes:
    """The layout ROS camera_calibration writes to ost.yaml (P = [K|0]: the rectified camera
    of a monocular calibration is the undistorted one, as ``CameraModel.undistorted``)."""
    if model.model == "fisheye":
        ros_model = "equidistant"
    else:
        ros_model = "rational_polynomial" if model.dist.size == 8 else "plumb_bob"
    if model.width is None or model.height is None:
        # ROS reads image_width/height (0 is "unknown" to no ROS tool: camera_info_manager
        # and image_proc compare it with the images), so no bogus 0 is written
        raise CameraFileError(
            "ROS camera_info needs the image size, which this camera model does not store; "
            "give it (camera convert --size WIDTHxHEIGHT) or save as .yml, .xml, .json or .mat"
        )
    out = [
        f"image_width: {model.width}\n",
        f"image_height: {model.height}\n",
        f"camera_name: {_yaml_str(model.name)}\n",
        _ros_block("camera_matrix", model.K),
        f"distortion_model: {ros_model}\n",
        _ros_block("distortion_coefficients", model.dist.reshape(1, -1)),
        _ros_block("rectification_matrix", np.eye(3)),
        _ros_block("projection_matrix", np.hstack([model.K, np.zeros((3, 1))])),
    ]
    return "".join(out).encode()


# --- OpenCV FileStorage ----------------------------------------------------------------


# Reading does not use cv2.FileStorage: its parsers corrupt the heap on some malformed files
# (double free / abort found by fuzzing 5.1; see opencv/opencv#28619 for one such overflow),
# which a Python caller cannot catch. FileStorage YAML is YAML apart from the "%YAML:1.0"
# directive and the !!opencv-matrix tag, and its XML is plain XML, so both are read with the
# pure-Python PyYAML and ElementTree, which fail with exceptions. Writing uses FileStorage.


class _OpenCVYamlLoader(NoAliasLoader):
    """NoAliasLoader that reads OpenCV's !!opencv-matrix (a {rows, cols, dt, data} map).

    FileStorage knows numbers and strings only, so a bare ``yes``, ``null`` or a date is
    a string to it (``camera_name: yes``), not YAML 1.1's bool, None or timestamp."""

    yaml_implicit_resolvers: ClassVar[dict[Any, list[tuple[str, re.Pattern[str]]]]] = {
        first: [
            (tag, regexp)
            for tag, regexp in resolvers
            if tag.rsplit(":", 1)[-1] not in ("bool", "null", "timestamp")
        ]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }


def _construct_opencv(loader: yaml.SafeLoader, suffix: str, node: yaml.Node) -> Any:
    if isinstance(node, yaml.MappingNode):
        return loader.construct_mapping(node, deep=True)
    if isinstance(node, yaml.SequenceNode):
        return loader.construct_sequence(node, deep=True)
    return loader.construct_scalar(node)  # type: ignore[arg-type]


yaml.add_multi_constructor("tag:yaml.org,2002:opencv-", _construct_opencv, Loader=_OpenCVYamlLoader)


def _opencv_yaml_doc(path: Path, text: str) -> Any:
    lines = text.splitlines()
    first = next((i for i, line in enumerate(lines) if line.strip()), 0)
    if lines and lines[first].startswith("%YAML"):
        lines[first] = ""  # "%YAML:1.0" is OpenCV's spelling; PyYAML reads 1.1 anyway
    try:
        docs = [
            d for d in yaml.load_all("\n".join(lines), Loader=_OpenCVYamlLoader) if d is not None
        ]
    except YamlAliasError as exc:
        raise _err(path, str(exc)) from None
    except (yaml.YAMLError, ValueError) as exc:  # ValueError: e.g. a 5000-digit integer
        why = " ".join(str(exc).replace('"<unicode string>", ', "").split())
        raise _err(path, f"is not valid OpenCV FileStorage YAML: {why}") from None
    except RecursionError:
        raise _err(path, "YAML is nested too deeply to be a calibration file") from None
    return docs[0] if docs else None


# FileStorage writes control characters in strings as character references (&#x1b;),
# which XML 1.0 forbids and ElementTree refuses; they stand in for the parse as
# private-use characters (plane 15) and are put back in the values.
_XML_CONTROL_REF = re.compile(
    r"&#(?:x0*([0-8bcefBCEF]|1[0-9a-fA-F])|0*([0-8]|1[124-9]|2[0-9]|3[01]));"
)
_XML_STAND_IN = 0xF0000


def _xml_stand_in(m: re.Match[str]) -> str:
    cp = int(m.group(1), 16) if m.group(1) else int(m.group(2))
    return chr(_XML_STAND_IN + cp)


def _xml_text(text: str) -> str:
    return re.sub("[\U000f0000-\U000f001f]", lambda m: chr(ord(m.group()) - _XML_STAND_IN), text)


def _xml_value(el: ET.Element) -> Any:
    children = list(el)
    if children:
        if all(c.tag == "_" for c in children):  # OpenCV's sequence items
            return [_xml_value(c) for c in children]
        return {c.tag: _xml_value(c) for c in children}
    text = _xml_text(el.text or "").strip()
    if el.tag in ("data", "sizes"):
        return text.split()
    # FileStorage quotes a string with spaces or markup ("front camera: left") and
    # writes the quotes inside it as &quot;: a quoted value is one string, whole
    if text.startswith('"'):
        if len(text) < 2 or not text.endswith('"'):
            raise CameraFileError(f"<{el.tag}> has an unbalanced quote")
        return text[1:-1]
    tokens = text.split()
    return tokens if len(tokens) != 1 else tokens[0]


def _opencv_xml_doc(path: Path, text: str) -> Any:
    try:
        root = ET.fromstring(_XML_CONTROL_REF.sub(_xml_stand_in, text))
    except ET.ParseError as exc:
        raise _err(path, f"is not valid XML: {exc}") from None
    except RecursionError:
        raise _err(path, "XML is nested too deeply to be a calibration file") from None
    if root.tag != "opencv_storage":
        raise _err(path, f"XML root is <{root.tag}>, not OpenCV's <opencv_storage>")
    try:
        value = _xml_value(root)  # expat parses any depth; this recursion does not
    except RecursionError:
        raise _err(path, "XML is nested too deeply to be a calibration file") from None
    return value if isinstance(value, dict) else {}


def _read_opencv(path: Path, text: str, fmt: str) -> tuple[CameraModel, str]:
    doc = _opencv_yaml_doc(path, text) if fmt == "opencv-yaml" else _opencv_xml_doc(path, text)
    if not isinstance(doc, Mapping):
        raise CameraFileError("FileStorage holds no mapping of calibration fields")
    d = {str(k): v for k, v in doc.items()}
    k_name = next((n for n in _OPENCV_K_NAMES if d.get(n) is not None), None)
    if k_name is None:
        raise CameraFileError(
            f"no camera matrix (looked for {', '.join(_OPENCV_K_NAMES)}; found {list(d)[:12]})"
        )
    K = _as_K(_ros_matrix(d[k_name], k_name), k_name)
    d_name = next((n for n in _OPENCV_D_NAMES if d.get(n) is not None), None)
    if d_name is None and ("distortion_model" in d or "fisheye_model" in d):
        # a file that names its distortion model wrote the coefficients too (they come
        # last in markerservo's files): without them it was cut short
        raise CameraFileError(
            "names a distortion model but has no distortion_coefficients (is the file cut "
            "short?); write [0, 0, 0, 0, 0] for none"
        )
    dist = _as_vector(_ros_matrix(d[d_name], d_name), d_name) if d_name else np.zeros(0)
    width = height = None
    if d.get("image_width") is not None and d.get("image_height") is not None:
        width = _size(d["image_width"], "image_width")
        height = _size(d["image_height"], "image_height")
    else:
        for size_name in ("image_size", "imageSize", "cameraResolution"):
            if d.get(size_name) is not None:
                wh = _ros_matrix(d[size_name], size_name).reshape(-1)
                if wh.size != 2:
                    raise CameraFileError(f"{size_name} must be [width, height]")
                width, height = _size(wh[0], size_name), _size(wh[1], size_name)
                break
    if d.get("distortion_model") is not None:
        model, note = _ros_model(d["distortion_model"], dist.size)
    elif d.get("fisheye_model") is not None:
        model = "fisheye" if _number(d["fisheye_model"], "fisheye_model") else "plumb_bob"
        note = ""
    else:
        model, note = "plumb_bob", ""
    name = d.get("camera_name")
    detail = k_name + (f" / {d_name}" if d_name else ", no distortion coefficients: assumed none")
    camera = _build(
        path,
        K=K,
        dist=dist,
        width=width,
        height=height,
        model=model,
        name=_text(name) if not isinstance(name, list | dict) else "",
    )
    return camera, f"{detail}; {note}" if note else detail


def _dump_opencv(model: CameraModel, ext: str) -> bytes:
    """FileStorage's layout with the model first and camera_matrix last: a copy cut short
    anywhere then lacks K or the coefficients, and is refused, never read as distortion-free."""
    fs = cv2.FileStorage(ext, cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_MEMORY)
    if model.width is not None and model.height is not None:
        fs.write("image_width", model.width)
        fs.write("image_height", model.height)
    # distortion_model in ROS words for readers that look for it; fisheye_model is the key
    # OpenCV's camera_calibration tutorial writes.
    ros_model = "equidistant" if model.model == "fisheye" else "plumb_bob"
    if model.model == "plumb_bob" and model.dist.size == 8:
        ros_model = "rational_polynomial"
    fs.write("distortion_model", ros_model)
    fs.write("fisheye_model", int(model.model == "fisheye"))
    fs.write("distortion_coefficients", model.dist.reshape(1, -1))
    fs.write("camera_matrix", model.K)
    text: str = fs.releaseAndGetString()
    # FileStorage writes a name bare when it has no space (so '"a"' reads back as 'a', to
    # OpenCV too), and in YAML yes/null bare and ' as \' (a bool, None or an error to
    # YAML): the name goes in as a string both readers take
    if ext == ".yml":
        head, sep, rest = text.partition("---\n")
        text = f"{head}{sep}camera_name: {_yaml_str(model.name)}\n{rest}"
    else:
        head, sep, rest = text.partition("<opencv_storage>\n")
        text = f'{head}{sep}<camera_name>"{_xml_str(model.name)}"</camera_name>\n{rest}'
    return text.encode()


def _xml_str(text: str) -> str:
    """Text inside FileStorage's XML quotes: markup and quotes as entities, control
    characters as character references (as FileStorage writes them; see _XML_CONTROL_REF)."""
    out = []
    for ch in text:
        cp = ord(ch)
        if ch in "&<>\"'":  # OpenCV refuses a literal ' or > too
            out.append({"&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&apos;"}[ch])
        elif cp < 0x20 or cp == 0x7F:
            out.append(f"&#x{cp:02x};")
        else:
            out.append(ch)
    return "".join(out)


# --- JSON ----------------------------------------------------------------------------


def _reject_constant(name: str) -> float:
    raise CameraFileError(f"JSON contains {name}; calibration values must be finite numbers")


def _read_json(path: Path, text: str) -> tuple[CameraModel, str]:
    try:
        doc = json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as exc:
        raise _err(
            path, f"is not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}"
        ) from None
    except ValueError as exc:  # e.g. an integer longer than Python's 4300-digit limit
        raise _err(path, f"is not valid JSON: {exc}") from None
    except RecursionError:
        raise _err(path, "JSON is nested too deeply to be a calibration file") from None
    if not isinstance(doc, dict) or "K" not in doc:
        raise CameraFileError(
            'JSON must be an object {"model", "width", "height", "K", "dist"} (camera show --json)'
        )
    K = _as_K(_ros_matrix(doc["K"], "K"), "K")
    dist = _as_vector(_ros_matrix(doc.get("dist") or [], "dist"), "dist")
    model_name = doc.get("model", "plumb_bob")
    if model_name in ("plumb_bob", "fisheye"):
        model = model_name
    else:
        model = _ros_model(model_name, dist.size)[0]
    camera = _build(
        path,
        K=K,
        dist=dist,
        width=_size(doc.get("width"), "width"),
        height=_size(doc.get("height"), "height"),
        model=model,
        name=str(doc.get("name") or ""),
    )
    return camera, ""


def _dump_json(model: CameraModel) -> bytes:
    return (json.dumps(model.to_dict(), indent=2) + "\n").encode()


# --- MATLAB --------------------------------------------------------------------------


def _struct_fields(value: Any) -> dict[str, Any] | None:
    """A 1x1 MATLAB struct (numpy record array) -> {field: value}; None if not a struct."""
    if isinstance(value, np.ndarray) and value.dtype.names:
        if value.size != 1:
            return None
        rec = value.reshape(-1)[0]
        return {n: rec[n] for n in value.dtype.names}
    if isinstance(value, Mapping):
        return dict(value)
    return None


def _object_fields(obj: Any) -> dict[str, Any]:
    props = getattr(obj, "properties", None)
    fields = _struct_fields(props) or {}
    # cameraParameters/cameraIntrinsics save through saveobj: the real values sit in the
    # "any" struct; the top-level properties are the class defaults (identity K, zeros).
    saved = _struct_fields(fields.get("any"))
    return saved if saved is not None else fields


def _is_camera_fields(fields: Mapping[str, Any]) -> bool:
    return any(k in fields for k in ("K", "IntrinsicMatrix", "FocalLength"))


def _mat_array(fields: Mapping[str, Any], name: str) -> NDArray[np.float64] | None:
    if name not in fields:
        return None
    value = fields[name]
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise CameraFileError(f"MATLAB field {name} is not numeric") from None
    return None if arr.size == 0 else arr


def _matlab_camera(path: Path, fields: Mapping[str, Any]) -> tuple[CameraModel, str]:
    """MATLAB -> OpenCV as ``cameraIntrinsicsToOpenCV``: principal point minus 1, K from
    IntrinsicMatrix' in older releases, (k1, k2, p1, p2, k3) from Radial/Tangential."""
    K_m = _mat_array(fields, "K")
    im = _mat_array(fields, "IntrinsicMatrix")
    if K_m is not None:
        K = _as_K(K_m.reshape(K_m.shape[0], -1), "K")
        source = "K"
    elif im is not None:
        K = _as_K(im.reshape(im.shape[0], -1), "IntrinsicMatrix").T
        source = "IntrinsicMatrix'"
    else:
        f = _mat_array(fields, "FocalLength")
        pp = _mat_array(fields, "PrincipalPoint")
        if f is None or pp is None or f.size != 2 or pp.size != 2:
            raise CameraFileError(
                "MATLAB camera needs K, IntrinsicMatrix or FocalLength+PrincipalPoint"
            )
        skew_arr = _mat_array(fields, "Skew")
        skew = float(skew_arr.reshape(-1)[0]) if skew_arr is not None else 0.0
        f, pp = f.reshape(-1), pp.reshape(-1)
        K = np.array([[f[0], skew, pp[0]], [0.0, f[1], pp[1]], [0.0, 0.0, 1.0]])
        source = "FocalLength/PrincipalPoint"
    K = np.array(K, dtype=np.float64)
    if source == "K" and not np.allclose(K[2], [0, 0, 1]) and np.allclose(K[:, 2], [0, 0, 1]):
        raise CameraFileError(
            "K looks transposed (its last row is [cx cy 1]); name it IntrinsicMatrix, "
            "which MATLAB stores as K'"
        )
    K[0, 2] -= 1.0  # MATLAB's first pixel centre is (1, 1), OpenCV's (0, 0)
    K[1, 2] -= 1.0
    if "RadialDistortion" not in fields:
        # every MATLAB camera (object, toStruct, cameraIntrinsics) has it: a file without
        # it lost it (a variable not saved, a file cut short), not a lens without one
        raise CameraFileError(
            "MATLAB camera has no RadialDistortion (is the file cut short?); save "
            "RadialDistortion = [0 0] for none"
        )
    radial = _mat_array(fields, "RadialDistortion")
    tangential = _mat_array(fields, "TangentialDistortion")
    r = np.zeros(3)
    if radial is not None:
        radial = radial.reshape(-1)
        if radial.size not in (2, 3):
            raise CameraFileError(f"RadialDistortion must have 2 or 3 values, got {radial.size}")
        r[: radial.size] = radial
    t = np.zeros(2)
    if tangential is not None:
        tangential = tangential.reshape(-1)
        if tangential.size != 2:
            raise CameraFileError(f"TangentialDistortion must have 2 values, got {tangential.size}")
        t = tangential
    dist = np.array([r[0], r[1], t[0], t[1], r[2]])
    exact = _mat_array(fields, "OpenCVDistortion")
    if exact is not None and exact.size in (4, 8):
        # markerservo's own files keep OpenCV's vector too (4 or 8 coefficients, which
        # MATLAB writes as 5); used only when it is the same lens as MATLAB's fields
        padded = np.zeros(max(exact.size, 5))
        padded[: exact.size] = exact.reshape(-1)
        if np.array_equal(padded[:5], dist) and not np.any(padded[5:]):
            dist = exact.reshape(-1)
    width = height = None
    size = _mat_array(fields, "ImageSize")
    if size is not None:
        size = size.reshape(-1)
        if size.size != 2:
            raise CameraFileError(f"ImageSize must be [height width], got {size.size} values")
        height, width = _size(size[0], "ImageSize(1)"), _size(size[1], "ImageSize(2)")
    camera = _build(
        path, K=K, dist=dist, width=width, height=height, model="plumb_bob",
        name=_mat_text(fields.get("CameraName")),
    )  # fmt: skip
    return camera, source


def _mat_text(value: Any) -> str:
    """A MATLAB char array (as the readers give it: str, or an array of str) as text;
    ``_mat_name`` JSON-quotes a name that is not plain ASCII."""
    if isinstance(value, np.ndarray) and value.dtype.kind == "U":
        value = "".join(str(v) for v in value.reshape(-1))
    if not isinstance(value, str):
        return ""
    if value.startswith('"'):
        with contextlib.suppress(ValueError):
            decoded = json.loads(value)
            if isinstance(decoded, str):
                return decoded
    return value


def _mat_name(name: str) -> str:
    # scipy writes non-ASCII chars as UTF-8 but counts characters, which mat-io reads as
    # bytes (the name is cut or undecodable): such a name goes in JSON-quoted, ASCII only
    # (jsondecode in MATLAB)
    return name if name.isascii() and not name.startswith('"') else json.dumps(name)


def _check_mat(path: Path, data: bytes) -> None:
    """Refuse what the MAT-file reader would follow out of the file or expand far beyond
    it: HDF5 (v7.3) external links, external raw data files and virtual datasets (each
    reads another file), and arrays or compressed data far larger than a calibration."""
    import h5py

    if h5py.is_hdf5(str(path)):
        _check_hdf5(path)
    order = data[126:128]
    if order in (b"IM", b"MI") and data[125 if order == b"IM" else 124] == 1:  # v5/v7
        try:
            _check_v5_stream(path, memoryview(data)[128:], "<" if order == b"IM" else ">", 0)
        except _CorruptV5 as exc:
            raise _err(path, f"is not a readable MAT-file ({exc})") from None
        except (struct.error, ValueError):  # other malformations: the reader says so
            pass


def _check_hdf5(path: Path) -> None:
    import h5py

    seen: set[tuple[int, int]] = set()
    decoded = 0

    def refuse(what: str) -> CameraFileError:
        return _err(path, f"MAT-file (HDF5) {what}; refused (a calibration file is self-contained)")

    def visit(obj: Any, name: str) -> None:
        nonlocal decoded
        info = h5py.h5o.get_info(obj.id)
        if (info.fileno, info.addr) in seen:
            return
        seen.add((info.fileno, info.addr))
        if len(seen) > MAX_MAT_OBJECTS:
            raise _err(path, f"MAT-file (HDF5) has over {MAX_MAT_OBJECTS} objects; refused")
        if isinstance(obj, h5py.Group):
            for key in obj:
                link = obj.get(key, getlink=True)
                where = f"{name.rstrip('/')}/{key}"
                if isinstance(link, h5py.ExternalLink):
                    raise refuse(f"has an external link {where} -> {link.filename}:{link.path}")
                if isinstance(link, h5py.HardLink):
                    visit(obj[key], where)
                elif not isinstance(link, h5py.SoftLink):
                    raise refuse(f"has a user-defined link {where}")
        elif isinstance(obj, h5py.Dataset):
            if obj.is_virtual:
                raise refuse(f"dataset {name} is a virtual dataset (data from other files)")
            if obj.external:
                files = ", ".join(str(e[0]) for e in obj.external)
                raise refuse(f"dataset {name} keeps its data in external file(s) {files}")
            n = int(obj.size or 0)
            if n > MAX_MAT_ELEMENTS:
                raise _err(path, _too_big(n, obj.shape))
            decoded += n * obj.dtype.itemsize
            if decoded > MAX_MAT_DECODED_BYTES:
                raise _err(path, f"MAT-file data expands beyond {MAX_MAT_DECODED_BYTES} bytes")
            if n and h5py.check_dtype(ref=obj.dtype) is not None:  # MATLAB cells, objects
                for ref in np.asarray(obj[()]).reshape(-1):
                    if ref:
                        visit(obj.file[ref], f"{name}[ref]")

    try:
        with h5py.File(path, "r") as f:
            visit(f, "/")
    except (OSError, ValueError, KeyError, TypeError, RuntimeError) as exc:
        raise _err(path, f"is not a readable MAT-file ({type(exc).__name__}: {exc})") from None


def _too_big(n: int, shape: Any) -> str:
    dims = "x".join(map(str, shape)) if shape else "?"
    return (
        f"MAT-file holds an array of {n} elements ({dims}), far more than a calibration "
        f"(limit {MAX_MAT_ELEMENTS}); refused"
    )


_MI_UINT8, _MI_INT32, _MI_MATRIX, _MI_COMPRESSED = 2, 5, 14, 15
# The data types a MAT v5 tag may name (8, 10 and 11 are reserved). The readers (scipy's
# and mat-io's shared Cython code) index tables with the type unchecked: a corrupt one is a
# segmentation fault, not an exception, so it is refused before they see it.
_MI_TYPES = frozenset({1, 2, 3, 4, 5, 6, 7, 9, 12, 13, 14, 15, 16, 17, 18})


class _CorruptV5(Exception):
    """A MAT v5 data element no reader can take (said in the message)."""


def _v5_elements(buf: memoryview, endian: str, padded: bool) -> Iterator[tuple[int, memoryview]]:
    """(type, data) of the tagged data elements in ``buf`` (MAT v5 format); a tag with an
    unknown type or a size beyond ``buf`` raises ``_CorruptV5``."""
    pos = 0
    while pos + 8 <= len(buf):
        mdtype, nbytes = struct.unpack_from(endian + "II", buf, pos)
        small = mdtype >> 16
        kind = mdtype & 0xFFFF if small else mdtype
        if kind not in _MI_TYPES or small > 4:
            raise _CorruptV5(f"corrupt data element: type {kind}, size {small or nbytes}")
        if small:  # small data element: its (<= 4) bytes sit in the tag
            yield kind, buf[pos + 4 : pos + 4 + small]
            pos += 8
            continue
        if pos + 8 + nbytes > len(buf):
            raise _CorruptV5(f"a data element of {nbytes} bytes runs past the end of the file")
        yield mdtype, buf[pos + 8 : pos + 8 + nbytes]
        pos += 8 + nbytes + (-nbytes % 8 if padded else 0)


def _check_v5_stream(
    path: Path, buf: memoryview, endian: str, depth: int, budget: list[int] | None = None
) -> None:
    """Refuse arrays of more than MAX_MAT_ELEMENTS (the reader allocates what the
    dimensions say) and compressed variables that inflate beyond MAX_MAT_DECODED_BYTES."""
    budget = [MAX_MAT_DECODED_BYTES] if budget is None else budget
    if depth > _MAT_MAX_DEPTH:
        raise _err(path, "MAT-file arrays are nested too deeply to be a calibration; refused")
    for mdtype, body in _v5_elements(buf, endian, padded=False):
        if mdtype == _MI_COMPRESSED:
            try:
                out = zlib.decompressobj().decompress(body, budget[0] + 1)
            except zlib.error:
                return  # corrupt: the reader says so
            budget[0] -= len(out)
            if budget[0] < 0:
                raise _err(
                    path, f"MAT-file data expands beyond {MAX_MAT_DECODED_BYTES} bytes; refused"
                )
            _check_v5_stream(path, memoryview(out), endian, depth + 1, budget)
        elif mdtype == _MI_MATRIX:
            _check_v5_matrix(path, body, endian, depth + 1, budget)


def _check_v5_matrix(
    path: Path, body: memoryview, endian: str, depth: int, budget: list[int]
) -> None:
    if depth > _MAT_MAX_DEPTH:
        raise _err(path, "MAT-file arrays are nested too deeply to be a calibration; refused")
    subs = list(_v5_elements(body, endian, padded=True))
    _check_v5_flags(subs, endian)
    if len(subs) > 1 and subs[1][0] == _MI_INT32:  # flags, dimensions (opaque objects: none)
        dims = struct.unpack(
            f"{endian}{len(subs[1][1]) // 4}i", subs[1][1][: len(subs[1][1]) // 4 * 4]
        )
        n = math.prod(abs(d) for d in dims)
        if n > MAX_MAT_ELEMENTS:
            raise _err(path, _too_big(n, dims))
    for mdtype, sub in subs[1:]:
        if mdtype == _MI_MATRIX:  # cells, struct fields, object properties
            _check_v5_matrix(path, sub, endian, depth + 1, budget)
        elif mdtype == _MI_UINT8 and len(sub) >= 16 and bytes(sub[2:4]) in (b"IM", b"MI"):
            # the subsystem (MATLAB objects' data): a MAT stream inside a uint8 array
            order = "<" if bytes(sub[2:4]) == b"IM" else ">"
            _check_v5_stream(path, sub[8:], order, depth + 1, budget)


_MX_NUMERIC = range(6, 16)  # mxDOUBLE_CLASS .. mxUINT64_CLASS
_MX_SPARSE = 5
_MX_FLAG_BITS = 0x0E  # complex 0x08, global 0x04, logical 0x02


def _check_v5_flags(subs: list[tuple[int, memoryview]], endian: str) -> None:
    """The array flags of one miMATRIX, and the parts they promise: a "complex" array
    without its imaginary part sends the readers past the array (a segmentation fault)."""
    if not subs:
        return  # a 0-byte miMATRIX: MATLAB's empty placeholder
    kind, flags_data = subs[0]
    if kind != 6 or len(flags_data) != 8:  # miUINT32 [flags, nzmax]
        raise _CorruptV5("an array without its array flags")
    flags = struct.unpack_from(endian + "I", flags_data)[0]
    cls, bits = flags & 0xFF, (flags >> 8) & 0xFF
    if not 1 <= cls <= 17 or bits & ~_MX_FLAG_BITS:
        raise _CorruptV5(f"array flags 0x{flags:x} name no MATLAB class")
    complex_ = bool(bits & 0x08)
    # flags, dimensions, name, then the data: real [imaginary]; sparse: ir, jc, real [imag]
    need = {_MX_SPARSE: 6 + complex_}.get(cls, 4 + complex_ if cls in _MX_NUMERIC else 0)
    if need and len(subs) != need:
        raise _CorruptV5(
            f"an array of class {cls} with {len(subs)} parts, not the {need} its flags say"
        )


def _read_matlab(path: Path) -> tuple[CameraModel, str]:
    with warnings.catch_warnings():  # mat-io's table support sets a deprecated pandas option
        warnings.simplefilter("ignore")
        from matio import load_from_mat

    try:
        variables = load_from_mat(str(path))
    except Exception as exc:  # matio raises many types for a corrupt file; report any
        raise _err(path, f"is not a readable MAT-file ({type(exc).__name__}: {exc})") from None
    cameras: list[tuple[str, str, dict[str, Any]]] = []
    unknown: list[str] = []
    for name, value in variables.items():
        if name.startswith("__"):
            continue
        classname = getattr(value, "classname", None)
        if classname is not None:
            if classname in _MATLAB_CLASSES:
                cameras.append((name, f"{classname} object", _object_fields(value)))
            else:
                unknown.append(f"{name} ({classname})")
            continue
        fields = _struct_fields(value)
        if fields is not None and _is_camera_fields(fields):
            cameras.append((name, "struct", fields))
    if not cameras:
        top = {k: v for k, v in variables.items() if not k.startswith("__")}
        if _is_camera_fields(top):
            cameras.append(("", "variables", top))
    if not cameras:
        if unknown:
            raise _err(
                path,
                f"MATLAB object of unsupported class: {', '.join(unknown)}; save a "
                "cameraParameters or cameraIntrinsics object (fisheyeParameters use the "
                "Scaramuzza model, which has no OpenCV equivalent)",
            )
        names = [k for k in variables if not k.startswith("__")]
        raise _err(
            path,
            f"no camera in this MAT-file (variables: {names[:12]}); expected a cameraParameters "
            "or cameraIntrinsics object, a toStruct struct, or K/RadialDistortion variables",
        )
    if len(cameras) > 1:
        raise _err(
            path,
            f"holds {len(cameras)} cameras ({', '.join(c[0] for c in cameras)}); save only one",
        )
    name, kind, fields = cameras[0]
    camera, source = _matlab_camera(path, fields)
    where = f"variable '{name}' ({kind})" if name else "plain variables"
    return camera, f"{where}, {source}, 1-based principal point"


def _dump_matlab(model: CameraModel) -> bytes:
    """A ``toStruct``-like struct ``cameraParams`` in MATLAB's conventions (inverse of
    ``_matlab_camera``): 1-based principal point, RadialDistortion [k1 k2 k3]. In MATLAB:
    ``s = load(f).cameraParams; cameraIntrinsics([s.K(1,1) s.K(2,2)], s.K(1:2,3)',
    s.ImageSize, RadialDistortion=s.RadialDistortion, ...)``."""
    import scipy.io

    if model.model == "fisheye":
        raise CameraFileError(
            "MATLAB cameraParameters have no equidistant (OpenCV fisheye) model; "
            "save as .yaml, .yml, .xml or .json instead"
        )
    d = np.zeros(5)
    d[: min(5, model.dist.size)] = model.dist[:5]
    if model.dist.size == 8 and np.any(model.dist[5:] != 0):
        raise CameraFileError(
            "MATLAB cameraParameters have no rational (k4..k6) distortion terms; "
            "save as .yaml, .yml, .xml or .json instead"
        )
    K = model.K.copy()
    K[0, 2] += 1.0
    K[1, 2] += 1.0
    struct: dict[str, Any] = {
        "K": K,
        "RadialDistortion": np.array([[d[0], d[1], d[4]]]),
        "TangentialDistortion": np.array([[d[2], d[3]]]),
        "ImageSize": (
            np.array([[float(model.height), float(model.width)]])
            if model.width is not None and model.height is not None
            else np.zeros((0, 0))
        ),
        # not MATLAB's: what the other formats keep and MATLAB has no field for
        "CameraName": _mat_name(model.name),
        "OpenCVDistortion": np.array([model.dist]),
    }
    buf = io.BytesIO()
    scipy.io.savemat(buf, {"cameraParams": struct}, do_compression=True)
    return buf.getvalue()


# --- saving --------------------------------------------------------------------------


def format_for_path(path: str | Path) -> str:
    """The format ``save_camera`` writes for this file name."""
    p = Path(path)
    fmt = SAVE_EXTENSIONS.get(p.suffix.lower())
    if fmt is None:
        raise CameraFileError(
            f"{p}: cannot tell the format from the extension {p.suffix!r}; use "
            + ", ".join(
                f"{ext} ({FORMATS[f].split(' (')[0]})" for ext, f in SAVE_EXTENSIONS.items()
            )
        )
    return fmt


def dump_camera(model: CameraModel, format: str) -> bytes:
    """Serialise a camera model in one of the save formats (see ``SAVE_EXTENSIONS``)."""
    if format == "ros-yaml":
        return _dump_ros(model)
    if format == "opencv-yaml":
        return _dump_opencv(model, ".yml")
    if format == "opencv-xml":
        return _dump_opencv(model, ".xml")
    if format == "json":
        return _dump_json(model)
    if format == "matlab":
        return _dump_matlab(model)
    raise CameraFileError(f"cannot save format {format!r}; use one of {', '.join(_SAVE_FORMATS)}")


def save_camera(model: CameraModel, path: str | Path, format: str | None = None) -> str:
    """Save ``model`` in the format the extension names (or ``format``); returns the format.

    ``.yaml`` ROS camera_info, ``.yml``/``.xml`` OpenCV FileStorage, ``.json``, ``.mat``.
    """
    p = Path(path)
    fmt = format or format_for_path(p)
    try:
        data = dump_camera(model, fmt)
    except MarkerServoError as exc:
        raise _err(p, str(exc)) from None
    try:
        folder_ok = p.parent.is_dir()
    except (OSError, ValueError):  # a path too long to look up: the write says why
        folder_ok = True
    if not folder_ok:
        raise _err(p, f"folder {_shown(p.parent)} does not exist")
    try:
        p.write_bytes(data)
    except OSError as exc:
        raise _err(p, f"cannot be written ({_os_problem(exc)})") from None
    except ValueError:  # a NUL byte in the path
        raise _err(p, "is not a valid path (it contains a NUL byte)") from None
    return fmt


def fov_deg(model: CameraModel) -> tuple[float, float] | None:
    """Horizontal and vertical field of view in degrees, ignoring distortion (None if the
    size is unknown): pinhole 2 atan(W / 2 f_x) (inverse of ``CameraModel.from_fov``);
    equidistant fisheye theta = r / f, so W / f_x."""
    if model.width is None or model.height is None:
        return None
    if model.model == "fisheye":
        return (math.degrees(model.width / model.fx), math.degrees(model.height / model.fy))
    return (
        math.degrees(2 * math.atan(model.width / (2 * model.fx))),
        math.degrees(2 * math.atan(model.height / (2 * model.fy))),
    )
