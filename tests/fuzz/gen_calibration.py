"""Calibration files (issue 13): every format ``camera_files`` reads, valid and broken.

Valid seeds come from the project's own writers (``dump_camera``) and from hand-written
files in the layouts other tools write (ROS ``ost.yaml``, a ``ros2 topic echo`` CameraInfo,
OpenCV FileStorage under other key names, MATLAB v5 structs and v7.3 variables). Each seed
is then truncated, byte-flipped and spliced; each field of the structured ones is replaced
by a value of the wrong kind or removed; and the files no calibration should be (deep
nesting, aliases, huge declared sizes, empty, binary, directories, over-long paths,
unreadable files) are added. Commands: ``camera show [--json]``, ``camera convert`` to
every extension, and ``detect`` on a small PNG with the file as ``--camera``.
"""

from __future__ import annotations

import contextlib
import json
import os
import stat
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import scipy.io
import yaml

from markerservo.camera import CameraModel
from markerservo.camera_files import dump_camera
from tests.fuzz.harness import Case

REAL_MATLAB = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real" / "matlab"
OUT_EXTS = (".yaml", ".yml", ".xml", ".json", ".mat")
IMAGE_W, IMAGE_H = 160, 120  # the detect cases' PNG

K = [[612.5, 0.25, 80.0], [0.0, 610.75, 60.0], [0.0, 0.0, 1.0]]
DIST5 = [0.12, -0.25, 1e-3, -2e-4, 0.03]

# Values of the wrong kind for any field (None stands for "remove the field").
BAD_VALUES: list[Any] = [
    None, "abc", "", [], [1.0, 2.0], [[1.0, 2.0], [3.0]], {"a": 1}, {"rows": 3},
    float("nan"), float("inf"), -float("inf"), 10**400, -640, 0, 1e308, True, [[[[1]]]],
]  # fmt: skip

OST_YAML = """\
image_width: {w}
image_height: {h}
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [244.09275, 0.0, 79.49266, 0.0, 243.87081, 59.51607, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.010984, -0.005869, -0.000289, -0.000152, 0.000000]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1., 0., 0., 0., 1., 0., 0., 0., 1.]
projection_matrix:
  rows: 3
  cols: 4
  data: [243.48383, 0.0, 79.36791, 0.0, 0.0, 243.34265, 59.06598, 0.0, 0.0, 0.0, 1.0, 0.0]
"""

CAMERA_INFO = """\
header:
  stamp:
    sec: 1700000000
    nanosec: 5
  frame_id: camera_optical_frame
height: {h}
width: {w}
distortion_model: plumb_bob
d:
- 0.1
- -0.2
- 0.001
- 0.002
- 0.0
k:
- 300.0
- 0.0
- 79.5
- 0.0
- 300.0
- 59.5
- 0.0
- 0.0
- 1.0
r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
p: [300.0, 0.0, 79.5, 0.0, 0.0, 300.0, 59.5, 0.0, 0.0, 0.0, 1.0, 0.0]
binning_x: 0
binning_y: 0
roi:
  x_offset: 0
  y_offset: 0
  height: 0
  width: 0
  do_rectify: false
---
"""


class _Corpus:
    def __init__(self, root: Path, seed: int) -> None:
        self.root = root
        self.rng = np.random.default_rng(seed)
        self.cases: list[Case] = []
        self.n = 0
        self.png = root / "frame.png"

    def file(self, name: str, data: bytes | str) -> Path:
        self.n += 1
        p = self.root / "files" / f"{self.n:04d}-{name}"
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data.encode() if isinstance(data, str) else data)
        return p

    def add(
        self, kind: str, argv: tuple[str, ...], inputs: tuple[Path, ...] = (), cwd: str = ""
    ) -> None:
        name = f"calibration/{kind}-{len(self.cases)}"
        self.cases.append(Case(name, argv, tuple(map(str, inputs)), cwd))

    def commands(self, kind: str, path: Path, all_commands: bool = False) -> None:
        """``camera show`` always; every convert, ``show --json`` and a detect with
        ``all_commands``, else one convert half the time and a detect now and then."""
        self.add(kind, ("camera", "show", str(path)), (path,))
        exts = OUT_EXTS if all_commands else (self.choice(list(OUT_EXTS)),)
        if not all_commands and self.rng.random() < 0.5:
            exts = ()
        for ext in exts:
            out = self.root / "out" / f"{self.n:04d}{ext}"
            self.add(kind, ("camera", "convert", str(path), str(out), "--force"), (path,))
        if all_commands:
            self.add(kind, ("camera", "show", str(path), "--json"), (path,))
        if all_commands or self.rng.random() < 0.08:
            self.detect(kind, path)

    def detect(self, kind: str, path: Path) -> None:
        argv = ("detect", str(self.png), "--camera", str(path), "--marker-size", "0.1")
        self.add(kind, argv, (path, self.png))

    def sample(self, items: list[Any], n: int) -> list[Any]:
        return [items[int(i)] for i in self.rng.permutation(len(items))[:n]]

    def choice(self, items: list[Any]) -> Any:
        return items[int(self.rng.integers(len(items)))]


# --- seeds -------------------------------------------------------------------------------


def _models() -> dict[str, CameraModel]:
    K_ = np.array(K)
    return {
        "plumb5": CameraModel(K_, np.array(DIST5), IMAGE_W, IMAGE_H, name="front"),
        "plumb4": CameraModel(K_, np.array(DIST5[:4]), IMAGE_W, IMAGE_H, name="front camera: left"),
        "rational8": CameraModel(K_, np.array([*DIST5, 0.01, 0.02, 1e-20]), 1280, 720, name="r8"),
        "fisheye": CameraModel(K_, np.array([0.03, -0.007, 1e-5, -3e-7]), 800, 600, "fisheye", "fish"),
        "nosize": CameraModel(K_, np.array(DIST5)),
    }  # fmt: skip


def _matlab_struct(fields: dict[str, Any]) -> bytes:
    import io

    buf = io.BytesIO()
    scipy.io.savemat(buf, {"cameraParams": fields}, do_compression=bool(len(fields) % 2))
    return buf.getvalue()


def _matlab_fields() -> dict[str, dict[str, Any]]:
    K_mat = np.array(K)
    K_mat[0, 2] += 1
    K_mat[1, 2] += 1
    return {
        "K": {
            "K": K_mat, "RadialDistortion": np.array([[0.1, -0.2, 0.01]]),
            "TangentialDistortion": np.array([[1e-3, 2e-3]]),
            "ImageSize": np.array([[float(IMAGE_H), float(IMAGE_W)]]),
        },
        # older releases: IntrinsicMatrix = K', often saved without an image size
        "IntrinsicMatrix": {
            "IntrinsicMatrix": K_mat.T, "RadialDistortion": np.array([[0.1, -0.2]]),
            "TangentialDistortion": np.array([[0.0, 0.0]]),
        },
        "FocalLength": {
            "FocalLength": np.array([[600.0, 601.0]]), "PrincipalPoint": np.array([[80.5, 60.5]]),
            "Skew": np.array([[0.0]]), "ImageSize": np.array([[float(IMAGE_H), float(IMAGE_W)]]),
            "RadialDistortion": np.array([[0.05, 0.01]]),
        },
    }  # fmt: skip


def _v73(fields: dict[str, Any]) -> bytes | None:
    try:
        import h5py  # noqa: F401
        from matio import save_to_mat
    except ImportError:
        return None
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "c.mat"
        save_to_mat(
            str(p), {k: np.asarray(v, dtype=np.float64) for k, v in fields.items()}, version="v7.3"
        )
        return p.read_bytes()


def _opencv_yaml(doc: dict[str, Any]) -> str:
    """A FileStorage-style YAML (``%YAML:1.0``, ``!!opencv-matrix``) from a plain dict."""
    lines = ["%YAML:1.0", "---"]
    for key, value in doc.items():
        if isinstance(value, dict) and "data" in value:
            lines.append(f"{key}: !!opencv-matrix")
            for k2, v2 in value.items():
                lines.append(f"  {k2}: {json.dumps(v2) if k2 == 'data' else v2}")
        else:
            lines.append(f"{key}: {json.dumps(value)}")
    return "\n".join(lines) + "\n"


def _opencv_xml(doc: dict[str, Any]) -> str:
    out = ['<?xml version="1.0"?>', "<opencv_storage>"]
    for key, value in doc.items():
        if isinstance(value, dict):
            inner = "".join(
                f"<{k}>{' '.join(map(str, v)) if isinstance(v, list) else v}</{k}>"
                for k, v in value.items()
            )
            out.append(f'<{key} type_id="opencv-matrix">{inner}</{key}>')
        else:
            out.append(
                f"<{key}>{' '.join(map(str, value)) if isinstance(value, list) else value}</{key}>"
            )
    out.append("</opencv_storage>")
    return "\n".join(out) + "\n"


def _structured() -> dict[str, tuple[dict[str, Any], Callable[[dict[str, Any]], str]]]:
    """Dict-shaped seeds with the writer that turns a (mutated) dict into the file."""
    k9 = [v for row in K for v in row]

    def ros_text(d: dict[str, Any]) -> str:
        return yaml.safe_dump(d, sort_keys=False)

    def json_text(d: dict[str, Any]) -> str:
        return json.dumps(d)

    ros = {
        "image_width": IMAGE_W,
        "image_height": IMAGE_H,
        "camera_name": "cam",
        "camera_matrix": {"rows": 3, "cols": 3, "data": k9},
        "distortion_model": "plumb_bob",
        "distortion_coefficients": {"rows": 1, "cols": 5, "data": DIST5},
    }
    msg = {
        "header": {"frame_id": "cam"},
        "height": IMAGE_H,
        "width": IMAGE_W,
        "distortion_model": "plumb_bob",
        "d": DIST5,
        "k": k9,
    }
    js = {
        "model": "plumb_bob",
        "width": IMAGE_W,
        "height": IMAGE_H,
        "K": K,
        "dist": DIST5,
        "name": "j",
    }
    ocv = {
        "image_width": IMAGE_W,
        "image_height": IMAGE_H,
        "camera_matrix": {"rows": 3, "cols": 3, "dt": "d", "data": k9},
        "distortion_coefficients": {"rows": 1, "cols": 5, "dt": "d", "data": DIST5},
    }
    ocv_xml = {
        "image_width": IMAGE_W,
        "image_height": IMAGE_H,
        "camera_matrix": {"rows": 3, "cols": 3, "dt": "d", "data": k9},
        "distortion_coefficients": {"rows": 1, "cols": 5, "dt": "d", "data": DIST5},
    }
    return {
        "ros.yaml": (ros, ros_text), "msg.yaml": (msg, ros_text), "cam.json": (js, json_text),
        "ocv.yml": (ocv, _opencv_yaml), "ocv.xml": (ocv_xml, _opencv_xml),
    }  # fmt: skip


def _paths(doc: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every key path of a nested dict (lists are leaves)."""
    out: list[tuple[Any, ...]] = []
    if isinstance(doc, dict):
        for k, v in doc.items():
            out.append((*prefix, k))
            out += _paths(v, (*prefix, k))
    return out


def _replace(doc: Any, path: tuple[Any, ...], value: Any) -> Any:
    import copy

    d = copy.deepcopy(doc)
    holder = d
    for k in path[:-1]:
        holder = holder[k]
    if value is None:
        del holder[path[-1]]
    else:
        holder[path[-1]] = value
    return d


def _text_of(writer: Callable[[dict[str, Any]], str], doc: dict[str, Any]) -> str | None:
    try:
        return writer(doc)
    except (ValueError, TypeError, OverflowError):
        return None


# --- mutations --------------------------------------------------------------------------


def _truncate(c: _Corpus, data: bytes) -> bytes:
    return data[: int(c.rng.integers(1, max(2, len(data))))]


def _flip(c: _Corpus, data: bytes, text: bool) -> bytes:
    b = bytearray(data)
    for _ in range(int(c.rng.integers(1, 5))):
        i = int(c.rng.integers(len(b)))
        b[i] = ord(c.choice(list("09-.e,:[]{}<>/ \n&*!a\"'"))) if text else int(c.rng.integers(256))
    return bytes(b)


def _splice(c: _Corpus, data: bytes) -> bytes:
    i = int(c.rng.integers(len(data)))
    j = i + int(c.rng.integers(1, 40))
    junk = c.rng.integers(0, 256, int(c.rng.integers(0, 12)), dtype=np.uint8).tobytes()
    return data[:i] + junk + data[j:]


def _mutants(c: _Corpus, kind: str, name: str, data: bytes, text: bool, n: int) -> None:
    for i in range(n):
        op = i % 3
        mutated = (
            _truncate(c, data) if op == 0 else _flip(c, data, text) if op == 1 else _splice(c, data)
        )
        c.commands(f"{kind}-{('truncated', 'flipped', 'spliced')[op]}", c.file(name, mutated))


def _special(c: _Corpus) -> None:
    """Files no calibration should be."""
    k9 = ", ".join(str(v) for row in K for v in row)
    deep = 5_000
    texts: dict[str, str | bytes] = {
        "deep.xml": "<opencv_storage>" + "<a>" * deep + "1" + "</a>" * deep + "</opencv_storage>",
        "deep-k.xml": "<opencv_storage><camera_matrix>"
        + "<_>" * deep
        + "1"
        + "</_>" * deep
        + "</camera_matrix></opencv_storage>",
        "deep.yaml": "camera_matrix: " + "[" * deep + "]" * deep + "\n",
        "deep-map.yaml": "camera_matrix:\n"
        + "".join(" " * i + "a:\n" for i in range(1, 400))
        + " " * 400
        + "1\n",
        "deep.json": '{"K": ' + "[" * deep + "]" * deep + "}",
        "deep-dist.json": '{"K": [[1,0,1],[0,1,1],[0,0,1]], "dist": '
        + "[" * deep
        + "]" * deep
        + "}",
        "deep.yml": "%YAML:1.0\ncamera_matrix: " + "[" * deep + "]" * deep + "\n",
        "bomb.yaml": "a0: &a0 [x,x,x,x,x,x,x,x,x]\n"
        + "".join(f"a{i}: &a{i} [{','.join([f'*a{i - 1}'] * 9)}]\n" for i in range(1, 10))
        + "camera_matrix: *a9\n",
        "bomb.yml": "%YAML:1.0\na0: &a0 [x,x,x,x,x,x,x,x,x]\n"
        + "".join(f"a{i}: &a{i} [{','.join([f'*a{i - 1}'] * 9)}]\n" for i in range(1, 10))
        + "camera_matrix: *a9\n",
        "alias.yaml": f"camera_matrix: &k {{rows: 3, cols: 3, data: [{k9}]}}\nprojection: *k\n",
        "merge.yaml": f"base: &b {{rows: 3, cols: 3}}\ncamera_matrix: {{<<: *b, data: [{k9}]}}\n",
        "huge-rows.yaml": f"camera_matrix: {{rows: 100000, cols: 100000, data: [{k9}]}}\n",
        "huge-rows.yml": f"%YAML:1.0\ncamera_matrix: !!opencv-matrix\n  rows: 1000000000\n  cols: 1000000000\n  dt: d\n  data: [{k9}]\n",
        "huge-sizes.yml": f"%YAML:1.0\ncamera_matrix: !!opencv-nd-matrix\n  sizes: [1000000000, 1000000000]\n  dt: d\n  data: [{k9}]\n",
        "huge-size.yaml": f"image_width: 1000000000000\nimage_height: 1000000000000\ncamera_matrix: [{k9}]\n",
        "huge-int.yaml": f"image_width: {'9' * 5000}\ncamera_matrix: [{k9}]\n",
        "huge-int.json": '{"K": [[1,0,1],[0,1,1],[0,0,1]], "width": ' + "9" * 5000 + "}",
        "long-line.yaml": "camera_matrix: [" + "1," * 1_000_000 + "1]\n",
        "empty.yaml": "",
        "blank.yaml": "   \n\n\t\n",
        "empty.mat": "",
        "empty.xml": "",
        "bom.yaml": "\ufeff",
        "nul.yaml": b"\0" * 64,
        "garbage.bin": b"",
        "doctype.xml": '<?xml version="1.0"?><!DOCTYPE x [<!ENTITY a "b">]><opencv_storage/>',
        "not-opencv.xml": "<root><a>1</a></root>",
        "list.json": "[1, 2, 3]",
        "scalar.yaml": "hello\n",
        "null.yaml": "~\n",
        "multi.yaml": "---\n---\n---\n",
        "tabs.yaml": "camera_matrix:\n\trows: 3\n",
        "bad-utf8.yaml": b"camera_name: \xff\xfe\ncamera_matrix: [1]\n",
        "utf16.yaml": "camera_matrix: [1]\n".encode("utf-16"),
        "mat-header.mat": b"MATLAB 5.0 MAT-file" + b" " * 97 + b"\0" * 8 + b"\x00\x01IM",
        "hdf5-magic.mat": b"\x89HDF\r\n\x1a\n" + b"\0" * 200,
        "hdf5-magic.yaml": b"\x89HDF\r\n\x1a\n" + b"\0" * 200,
        "matlab-text.yaml": "MATLAB is not a calibration\n",
    }
    rng = c.rng
    texts["garbage.bin"] = rng.integers(0, 256, 4096, dtype=np.uint8).tobytes()
    texts["garbage.mat"] = (
        b"MATLAB 5.0 MAT-file" + rng.integers(0, 256, 2000, dtype=np.uint8).tobytes()
    )
    for name, text in texts.items():
        c.commands(f"special-{name}", c.file(name, text))
    # a sparse file far beyond any calibration (no disk used)
    big = c.file("sparse.yaml", "")
    os.truncate(big, 5 * 1024**3)
    c.commands("special-sparse", big)


def _filesystem(c: _Corpus, valid: Path) -> None:
    """Directories, links, FIFOs, unreadable files, over-long paths."""
    d = c.root / "files" / "a-dir.yaml"
    d.mkdir(parents=True, exist_ok=True)
    c.commands("fs-directory", d)
    c.add("fs-missing", ("camera", "show", str(c.root / "files" / "nope.yaml")))
    c.add(
        "fs-missing",
        (
            "camera",
            "convert",
            str(c.root / "files" / "nope.yaml"),
            str(c.root / "out" / "x.yaml"),
            "--force",
        ),
    )
    c.add("fs-through-file", ("camera", "show", str(valid / "x.yaml")))
    loop = c.root / "files" / "loop.yaml"
    if not loop.is_symlink():
        os.symlink(loop.name, loop)
    c.add("fs-symlink-loop", ("camera", "show", str(loop)))
    dangling = c.root / "files" / "dangling.yaml"
    if not dangling.is_symlink():
        os.symlink("does-not-exist.yaml", dangling)
    c.add("fs-dangling", ("camera", "show", str(dangling)))
    fifo = c.root / "files" / "fifo.yaml"
    if not fifo.exists():
        os.mkfifo(fifo)
    c.add("fs-fifo", ("camera", "show", str(fifo)))
    c.add("fs-dev-null", ("camera", "show", "/dev/null"))
    c.add("fs-dev-zero", ("camera", "show", "/dev/zero"))
    # unreadable: chmod 000 (root still reads it, so the case is "reads like any file"),
    # and a file whose read fails even for root: a link to /proc/self/mem (EIO at 0)
    locked = c.file("locked.yaml", valid.read_bytes())
    os.chmod(locked, 0)
    c.commands("fs-chmod000", locked)
    locked_dir = c.root / "files" / "locked-dir"
    locked_dir.mkdir(exist_ok=True)
    inside = locked_dir / "c.yaml"
    inside.write_bytes(valid.read_bytes())
    os.chmod(locked_dir, 0)
    c.add("fs-chmod000-dir", ("camera", "show", str(inside)))
    mem = c.root / "files" / "mem.yaml"
    if not mem.is_symlink():
        os.symlink("/proc/self/mem", mem)
    c.add("fs-eio", ("camera", "show", str(mem)))
    c.add("fs-eio", ("camera", "convert", str(mem), str(c.root / "out" / "mem.json"), "--force"))
    # over-long paths: one component > 255, a whole path > 4096 (PATH_MAX)
    c.add("fs-long-component", ("camera", "show", str(c.root / ("x" * 300 + ".yaml"))))
    c.add("fs-long-path", ("camera", "show", str(c.root / "/".join(["d" * 200] * 25) / "c.yaml")))
    c.add("fs-long-path", ("camera", "show", "x" * 5000))
    c.add(
        "fs-long-out",
        ("camera", "convert", str(valid), str(c.root / ("o" * 300 + ".yaml")), "--force"),
        (valid,),
    )
    c.add(
        "fs-long-out",
        ("camera", "convert", str(valid), "/".join(["o" * 200] * 25) + ".json", "--force"),
        (valid,),
        cwd=str(c.root),
    )
    c.add(
        "fs-long-detect",
        ("detect", str(c.png), "--camera", "c" * 5000 + ".yaml", "--marker-size", "0.1"),
        (c.png,),
    )
    # a real file at a path longer than PATH_MAX, reached relative to a deep cwd
    deep_rel = _deep_file(c.root / "files" / "deep", valid.read_bytes())
    if deep_rel is not None:
        c.add("fs-long-real", ("camera", "show", str(c.root / "files" / "deep" / deep_rel)))
    # outputs that cannot be written
    c.add("fs-out-dir", ("camera", "convert", str(valid), str(d), "--force"), (valid,))
    c.add(
        "fs-out-missing-dir",
        ("camera", "convert", str(valid), str(c.root / "no" / "x.yml"), "--force"),
        (valid,),
    )
    c.add(
        "fs-out-dir-ext",
        ("camera", "convert", str(valid), str(c.root / "files" / "outdir.json"), "--force"),
        (valid,),
    )
    (c.root / "files" / "outdir.json").mkdir(exist_ok=True)
    c.add("fs-out-same", ("camera", "convert", str(valid), str(valid), "--force"), (valid,))
    c.add(
        "fs-out-proc", ("camera", "convert", str(valid), "/proc/self/x.yaml", "--force"), (valid,)
    )
    c.add(
        "fs-out-through-file",
        ("camera", "convert", str(valid), str(valid / "x.yaml"), "--force"),
        (valid,),
    )
    c.add(
        "fs-out-no-ext",
        ("camera", "convert", str(valid), str(c.root / "out" / "noext"), "--force"),
        (valid,),
    )


def _deep_file(base: Path, data: bytes) -> str | None:
    """Write ``data`` at base/ddd.../c.yaml, a path longer than PATH_MAX (made one
    directory at a time with dir_fd); returns the relative part."""
    parts = ["d" * 250] * 18
    base.mkdir(parents=True, exist_ok=True)
    fd = os.open(base, os.O_RDONLY)
    try:
        for p in parts:
            with contextlib.suppress(FileExistsError):
                os.mkdir(p, dir_fd=fd)
            nfd = os.open(p, os.O_RDONLY, dir_fd=fd)
            os.close(fd)
            fd = nfd
        wfd = os.open("c.yaml", os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644, dir_fd=fd)
        os.write(wfd, data)
        os.close(wfd)
    except OSError:
        return None
    finally:
        os.close(fd)
    return "/".join([*parts, "c.yaml"])


def _size_cases(c: _Corpus) -> None:
    """No image size, a principal point outside the image, sizes of the wrong kind."""
    k = np.array(K)
    for label, (cx, cy) in {"pp-outside": (500.0, 60.0), "pp-negative": (-10.0, 60.0),
                            "pp-below": (80.0, 900.0), "pp-edge": (float(IMAGE_W), 0.0)}.items():  # fmt: skip
        kk = k.copy()
        kk[0, 2], kk[1, 2] = cx, cy
        cam = CameraModel(kk, np.array(DIST5), IMAGE_W, IMAGE_H)
        for fmt, ext in (("ros-yaml", ".yaml"), ("json", ".json"), ("opencv-xml", ".xml")):
            c.commands(
                f"size-{label}", c.file(f"{label}{ext}", dump_camera(cam, fmt)), ext == ".json"
            )
    nosize = CameraModel(k, np.array(DIST5))
    for fmt, ext in (
        ("json", ".json"),
        ("opencv-yaml", ".yml"),
        ("opencv-xml", ".xml"),
        ("matlab", ".mat"),
    ):
        c.commands("size-none", c.file(f"nosize{ext}", dump_camera(nosize, fmt)), True)
    c.commands("size-none-ros0", c.file("zero.yaml", OST_YAML.format(w=0, h=0)), True)
    c.commands("size-none-msg0", c.file("zero-msg.yaml", CAMERA_INFO.format(w=0, h=0)), True)
    c.commands(
        "size-none-mat", c.file("im.mat", _matlab_struct(_matlab_fields()["IntrinsicMatrix"])), True
    )
    c.commands("size-half", c.file("half.yaml", OST_YAML.format(w=IMAGE_W, h=0)), True)
    c.commands("size-mismatch", c.file("other.yaml", OST_YAML.format(w=640, h=480)), True)
    for w, h in (
        (-640, 480),
        (640.5, 480),
        ("640", "480"),
        ("wide", "tall"),
        (10**400, 1),
        (float("nan"), 1),
    ):
        text = _text_of(lambda d: yaml.safe_dump(d), {"image_width": w, "image_height": h,
                        "camera_matrix": {"rows": 3, "cols": 3, "data": [v for r in K for v in r]}})  # fmt: skip
        if text is not None:
            c.commands("size-bad", c.file("badsize.yaml", text))


def _structured_cases(c: _Corpus) -> None:
    for name, (doc, writer) in _structured().items():
        text = writer(doc)
        c.commands(f"struct-{name}-valid", c.file(name, text), True)
        for path in _paths(doc):
            for value in [None, *c.sample(BAD_VALUES[1:], 2)]:
                mutated = _text_of(writer, _replace(doc, path, value))
                if mutated is not None:
                    c.commands(f"struct-{name}-{'.'.join(map(str, path))}", c.file(name, mutated))
        # distortion lists cut short, the closing bracket lost, the last line lost
        lines = text.splitlines(keepends=True)
        for cut in range(1, len(lines)):
            c.commands(f"struct-{name}-lines", c.file(name, "".join(lines[:cut])))
        _mutants(c, f"struct-{name}", name, text.encode(), True, 6)


def _matlab_cases(c: _Corpus) -> None:
    bad_arrays: list[Any] = [
        np.array([[np.nan, 1.0]]), np.array([[np.inf] * 3] * 3), np.zeros((0, 0)), np.array(["abc"]),
        np.array([[1.0, 2.0, 3.0, 4.0]]), np.ones((3, 3, 3)), np.array([[-480.0, -640.0]]),
        np.array([[1e308, 1e308]]), np.array([[480.5, 640.0]]), {"nested": np.array([[1.0]])},
        np.array([[True, False]]), np.array([[1, 2]], dtype=np.int64), np.ones((2, 2)),
    ]  # fmt: skip
    for style, fields in _matlab_fields().items():
        data = _matlab_struct(fields)
        c.commands(f"mat-{style}-valid", c.file(f"{style}.mat", data), True)
        for field in fields:
            for value in [None, *c.sample(bad_arrays, 2)]:
                f2 = {k: v for k, v in fields.items() if k != field}
                if value is not None:
                    f2[field] = value
                try:
                    mutated = _matlab_struct(f2)
                except (ValueError, TypeError):
                    continue
                c.commands(f"mat-{style}-{field}", c.file(f"{style}.mat", mutated))
        _mutants(c, f"mat-{style}", f"{style}.mat", data, False, 6)
        if not len(fields) % 2:  # uncompressed: each array's flags say "complex", in turn
            flags_tag = b"\x06\x00\x00\x00\x08\x00\x00\x00"  # miUINT32, 8 bytes
            at = [i for i in range(len(data)) if data.startswith(flags_tag, i)]
            for i in at[:6]:
                b = bytearray(data)
                b[i + 9] |= 0x08
                c.commands(f"mat-{style}-complex-flag", c.file(f"{style}.mat", bytes(b)))
        v73 = _v73({k: v for k, v in fields.items()})
        if v73 is not None:
            c.commands(f"mat73-{style}-valid", c.file(f"{style}-73.mat", v73), True)
            _mutants(c, f"mat73-{style}", f"{style}-73.mat", v73, False, 4)
    # two cameras in one file, variables at the top level, an object of another class
    import io

    buf = io.BytesIO()
    scipy.io.savemat(buf, {"a": _matlab_fields()["K"], "b": _matlab_fields()["K"]})
    c.commands("mat-two", c.file("two.mat", buf.getvalue()))
    buf = io.BytesIO()
    scipy.io.savemat(buf, _matlab_fields()["K"])
    c.commands("mat-top", c.file("top.mat", buf.getvalue()), True)
    if REAL_MATLAB.is_dir():  # optional: the real files, read in place and mutated copies
        for real in sorted(REAL_MATLAB.glob("*.mat")):
            c.commands("mat-real", real, True)
            _mutants(c, "mat-real", real.name, real.read_bytes(), False, 4)


def _seed_cases(c: _Corpus) -> Path:
    """The project's own writers (every model x format), hand-written layouts of other
    tools; each valid, then truncated, flipped and spliced. Returns one valid ROS file."""
    first: Path | None = None
    for label, cam in _models().items():
        for fmt, ext in (("ros-yaml", ".yaml"), ("opencv-yaml", ".yml"), ("opencv-xml", ".xml"),
                         ("json", ".json"), ("matlab", ".mat")):  # fmt: skip
            try:
                data = dump_camera(cam, fmt)
            except Exception:  # e.g. MATLAB has no fisheye, ROS needs a size: nothing to fuzz
                continue
            p = c.file(f"{label}{ext}", data)
            first = first or p
            c.commands(f"seed-{label}{ext}", p, True)
            _mutants(c, f"seed-{label}{ext}", f"{label}{ext}", data, ext != ".mat", 3)
    hand = {
        "ost.yaml": OST_YAML.format(w=IMAGE_W, h=IMAGE_H),
        "camera_info.yaml": CAMERA_INFO.format(w=IMAGE_W, h=IMAGE_H),
        "camera_info.json": json.dumps(yaml.safe_load(CAMERA_INFO.format(w=IMAGE_W, h=IMAGE_H).split("---")[0])),
        "headerless.yml": "cameraMatrix: [300, 0, 79.5, 0, 300, 59.5, 0, 0, 1]\ndistCoeffs: [0.1, 0.01, 0, 0, 0]\n"
        "image_size: [160, 120]\n",
        "nd.yml": "%YAML 1.2\n---\ncamera_matrix: !!opencv-matrix\n  rows: 3\n  cols: 3\n  dt: d\n"
        "  data: [300., 0., 79.5, 0., 300., 59.5, 0., 0., 1.]\ndistortion_coefficients: !!opencv-nd-matrix\n"
        "  sizes: [5]\n  dt: d\n  data: [0.1, 0.01, 0., 0., 0.]\n",
    }  # fmt: skip
    fs = cv2.FileStorage(".xml", cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_MEMORY)
    fs.write("cameraMatrix", np.array(K))
    fs.write("dist_coeffs", np.array([DIST5]))
    fs.write("cameraResolution", np.array([[IMAGE_W, IMAGE_H]], dtype=np.int32))
    hand["opencv-names.xml"] = fs.releaseAndGetString()
    for name, text in hand.items():
        p = c.file(name, text)
        c.commands(f"hand-{name}", p, True)
        _mutants(c, f"hand-{name}", name, text.encode(), True, 5)
    assert first is not None
    return first


def generate(root: Path, seed: int) -> list[Case]:
    root.mkdir(parents=True, exist_ok=True)
    # a previous run's chmod 000 directory would stop the rewrite
    for locked in root.glob("files/locked*"):
        os.chmod(locked, stat.S_IRWXU)
    c = _Corpus(root, seed)
    (root / "out").mkdir(exist_ok=True)
    # the detect cases' frame: one marker of the default dictionary (5X5_250) on white
    img = np.full((IMAGE_H, IMAGE_W), 255, np.uint8)
    marker = cv2.aruco.generateImageMarker(
        cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_5X5_250), 3, 60
    )
    img[30:90, 50:110] = marker
    cv2.imwrite(str(c.png), img)
    valid = _seed_cases(c)
    _structured_cases(c)
    _matlab_cases(c)
    _size_cases(c)
    _special(c)
    _filesystem(c, valid)
    return c.cases
