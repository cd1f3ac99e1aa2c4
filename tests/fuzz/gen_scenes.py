"""Scenes corpus (issue 13): the built-in scene files, mutated, through ``sim render`` and
``sim BEHAVIOUR --scene``.

Each case starts from one built-in scene (parsed), changes it structurally (a value of
another type at a random path, a deleted or an unknown key, a duplicated, emptied or
enormous list, a value out of range) or as text (truncated, bytes flipped, tabs, a BOM,
not UTF-8), and writes it under ``root``. Most cases render it (``sim render F --ideal``);
every fourth runs the behaviour the base scene is for for 0.3 s of simulated time.

A valid scene must finish well inside the harness's 10 s; the generator stays within the
loader's bounds on purpose only where a valid-but-huge scene is what a user may write
(those bounds, not the generator, keep such scenes fast: see ``sim/scene.py``).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from tests.fuzz.harness import Case

SCENES = Path(__file__).resolve().parents[2] / "src" / "markerservo" / "sim" / "scenes"
CASES = 640
MAX_BYTES = 1_200_000  # a little over the loader's 1 MB: most enormous lists are parsed

# The behaviour each built-in scene is the set-up of (cli/simrun.py DEFAULT_SCENES).
BEHAVIOUR = {
    "chase": "chase",
    "chase_moving": "chase",
    "search": "search-and-stop",
    "robomaster_pick": "pick-and-follow",
    "overhead_arena": "overhead-nav",
}

Path_ = tuple[Any, ...]  # keys and indices from the document's root
Rng = np.random.Generator


def _weird(rng: Rng) -> Any:
    """A value of some other type, or an extreme one."""
    values: list[Any] = [
        "a string", "", [], [1, 2, 3], [[1, 2], [3]], {}, {"x": 1}, None, True, False,
        10**400, -(10**400), -1, 0, 1, math.nan, math.inf, -math.inf, 1e308, -1e308, 1e-320,
        2**63, "x" * 20_000, "ünïcødé ✓ 中文 🤖", "\x1b[2J\x07\r\n", "../../etc/passwd",
        "1.5", ".nan", [math.nan, math.nan, math.nan], [1e308, 1e308, 1e308],
        [10**400, 0, 0], ["a", "b", "c"], {"robot": ["x"]}, [None, None], -0.0,
    ]  # fmt: skip
    return copy.deepcopy(values[int(rng.integers(len(values)))])


def _paths(node: Any, prefix: Path_ = ()) -> list[Path_]:
    """Every path below ``node`` (not the root itself)."""
    out: list[Path_] = []
    items: list[tuple[Any, Any]] = []
    if isinstance(node, dict):
        items = list(node.items())
    elif isinstance(node, list):
        items = list(enumerate(node))
    for k, v in items:
        out.append((*prefix, k))
        out += _paths(v, (*prefix, k))
    return out


def _get(doc: Any, path: Path_) -> Any:
    for k in path:
        doc = doc[k]
    return doc


def _set(doc: Any, path: Path_, value: Any) -> None:
    _get(doc, path[:-1])[path[-1]] = value


def _pick(rng: Rng, items: list[Any]) -> Any:
    return items[int(rng.integers(len(items)))] if items else None


# --- structural mutations: each changes ``doc`` in place, returns a short label -----------
def _swap_type(doc: dict[str, Any], rng: Rng) -> str:
    path = _pick(rng, _paths(doc))
    if path is None:
        doc["robots"] = _weird(rng)
        return "swap"
    _set(doc, path, _weird(rng))
    return "swap"


def _delete(doc: dict[str, Any], rng: Rng) -> str:
    path = _pick(rng, [p for p in _paths(doc) if isinstance(_get(doc, p[:-1]), dict)])
    if path is None:
        return _swap_type(doc, rng)
    del _get(doc, path[:-1])[path[-1]]
    return "delete"


def _unknown_key(doc: dict[str, Any], rng: Rng) -> str:
    dicts = [()] + [p for p in _paths(doc) if isinstance(_get(doc, p), dict)]
    key = _pick(rng, ["colour", "extra", 5, True, None, 1.5, "ROBOTS", "z_deg", "\x1b[31m"])
    _get(doc, _pick(rng, dicts))[key] = _weird(rng)
    return "unknown-key"


def _duplicate(doc: dict[str, Any], rng: Rng) -> str:
    lists = [p for p in _paths(doc) if isinstance(_get(doc, p), list) and _get(doc, p)]
    if not lists:
        return _swap_type(doc, rng)
    lst = _get(doc, _pick(rng, lists))
    lst.append(copy.deepcopy(_pick(rng, lst)))
    return "duplicate"


def _empty(doc: dict[str, Any], rng: Rng) -> str:
    nodes = [p for p in _paths(doc) if isinstance(_get(doc, p), list | dict)]
    path = _pick(rng, nodes)
    if path is None:
        return _swap_type(doc, rng)
    _set(doc, path, [] if rng.random() < 0.5 else {})
    return "empty"


def _enormous(doc: dict[str, Any], rng: Rng) -> str:
    """A list or a mapping much longer than any scene needs (the file stays < 4 MB)."""
    n = int(_pick(rng, [300, 1000, 2000, 20_000, 100_000]))
    kind = _pick(rng, ["markers", "walls", "obstacles", "cameras", "robots", "path", "motion",
                       "dist", "K", "any"])  # fmt: skip
    if kind == "markers":
        dname = _pick(rng, ["DICT_4X4_1000", "DICT_ARUCO_ORIGINAL", "DICT_APRILTAG_36h11"])
        doc["markers"] = [  # valid up to the dictionary's size, then an id out of it
            {"id": i, "size": 0.05, "dictionary": dname,
             "upright": {"x": float(i % 40) * 0.1 - 2, "y": 1.5, "z": 0.1, "facing_deg": -90}}
            for i in range(min(n, 20_000))
        ]  # fmt: skip
    elif kind in ("walls", "obstacles"):
        items = {}
        for i in range(min(n, 20_000)):
            x = float(rng.uniform(-2, 2))
            items[f"w{i}"] = (
                {"from": [x, -1.5], "to": [x, -1.4]} if kind == "walls"
                else {"center": [x, 1.2], "size": [0.05, 0.05, 0.05]}
            )  # fmt: skip
        doc[kind] = items
    elif kind == "cameras":
        cams = doc.get("cameras") or {}
        first = copy.deepcopy(next(iter(cams.values()), {}))
        doc["cameras"] = {f"c{i}": copy.deepcopy(first) for i in range(min(n, 5000))}
    elif kind == "robots":
        doc["robots"] = {
            f"r{i}": {"type": "thymio", "pose": [float(i % 50) * 0.05, 1.0, 0]}
            for i in range(min(n, 20_000))
        }
        doc["robots"]["r0"]["controlled"] = True
        for cam in (doc.get("cameras") or {}).values():
            if isinstance(cam, dict) and "robot" in cam:
                cam["robot"] = "r0"
    elif kind == "path":
        robots = doc.get("robots") or {}
        name = _pick(rng, list(robots)) if robots else "x"
        doc.setdefault("robots", {}).setdefault(name, {"type": "thymio"})["path"] = [
            [math.cos(i / 50), math.sin(i / 50)] for i in range(n)
        ]
    elif kind == "motion":
        for m in doc.get("markers") or []:
            m["motion"] = {"path": [[0.5, i * 1e-4] for i in range(n)], "speed": 0.1}
    elif kind in ("dist", "K"):
        for cam in (doc.get("cameras") or {}).values():
            cam.setdefault("intrinsics", {})[kind] = [0.001] * n
    else:
        lists = [p for p in _paths(doc) if isinstance(_get(doc, p), list) and _get(doc, p)]
        if lists:
            path = _pick(rng, lists)
            _set(doc, path, [copy.deepcopy(_get(doc, path)[0]) for _ in range(min(n, 20_000))])
    return f"enormous-{kind}"


def _cam(doc: dict[str, Any], rng: Rng) -> dict[str, Any]:
    cams = doc.get("cameras") or {"c": {}}
    c: dict[str, Any] = cams[_pick(rng, list(cams))]
    return c


def _robot(doc: dict[str, Any], rng: Rng) -> dict[str, Any]:
    robots = doc.get("robots") or {"r": {}}
    r: dict[str, Any] = robots[_pick(rng, list(robots))]
    return r


def _intr(doc: dict[str, Any], rng: Rng) -> dict[str, Any]:
    cam = _cam(doc, rng)
    i = cam.get("intrinsics")
    if not isinstance(i, dict):
        i = cam["intrinsics"] = {}
    return i


def _marker(doc: dict[str, Any], rng: Rng) -> dict[str, Any]:
    ms = doc.get("markers") or [{}]
    m: dict[str, Any] = _pick(rng, ms)
    return m


def _out_of_range(doc: dict[str, Any], rng: Rng) -> str:
    """A value of the right type that no scene should have (or an odd but valid one)."""
    edits: list[tuple[str, Callable[[], None]]] = [
        ("fps0", lambda: _cam(doc, rng).__setitem__("fps", 0)),
        ("fps-tiny", lambda: _cam(doc, rng).__setitem__("fps", 1e-6)),
        ("fps-max", lambda: _cam(doc, rng).__setitem__("fps", 1000)),
        ("latency-huge", lambda: _cam(doc, rng).__setitem__("latency", 1e9)),
        ("image1x1", lambda: _intr(doc, rng).update(width=1, height=1)),
        ("image-odd", lambda: _intr(doc, rng).update(width=3, height=7000)),
        ("image-max", lambda: _intr(doc, rng).update(width=4096, height=2160)),
        ("image-over", lambda: _intr(doc, rng).update(width=8192, height=8192)),
        ("image-frac", lambda: _intr(doc, rng).update(width=640.7, height=0.5)),
        ("hfov", lambda: _intr(doc, rng).update(hfov_deg=_pick(rng, [1e-9, 179.9999, 180, 0.01]))),
        ("K0", lambda: _intr(doc, rng).update(K=[0, 0, 0, 0])),
        ("K-neg", lambda: _intr(doc, rng).update(K=[-500, 500, 320, 240])),
        ("K-huge", lambda: _intr(doc, rng).update(K=[1e300, 1e300, 1e300, 1e300])),
        ("K-singular", lambda: _intr(doc, rng).update(K=[0, 0, 0, 0, 0, 0, 0, 0, 0])),
        ("dist-huge", lambda: _intr(doc, rng).update(dist=[1e300, -1e300, 1e300, 1e300, 1e300])),
        ("model", lambda: _intr(doc, rng).update(model=_pick(rng, ["fisheye", "rational", 3]))),
        ("fisheye-wide", lambda: _intr(doc, rng).update(model="fisheye", hfov_deg=170)),
        ("physics1e9", lambda: doc.__setitem__("physics_hz", 1e9)),
        ("physics-tiny", lambda: doc.__setitem__("physics_hz", 1e-6)),
        ("physics-odd", lambda: doc.__setitem__("physics_hz", 7)),
        ("room-neg", lambda: doc.__setitem__("room", {"size": [-4, 4]})),
        ("room-huge", lambda: doc.__setitem__("room", {"size": [1e300, 1e300]})),
        ("room-tiny", lambda: doc.__setitem__("room", {"size": [1e-9, 1e-9]})),
        ("extent-inv", lambda: doc.__setitem__("floor", {"extent": [5, 5, -5, -5]})),
        ("extent-zero", lambda: doc.__setitem__("floor", {"extent": [0, 0, 0, 0]})),
        ("extent-huge", lambda: doc.__setitem__("floor", {"extent": [-1e300, -1e300, 1e300, 1e300]})),
        ("marker-size0", lambda: _marker(doc, rng).__setitem__("size", 0)),
        ("marker-size-neg", lambda: _marker(doc, rng).__setitem__("size", -0.1)),
        ("marker-size-huge", lambda: _marker(doc, rng).__setitem__("size", 1e300)),
        ("marker-size-big", lambda: _marker(doc, rng).__setitem__("size", 100.0)),
        ("marker-size-tiny", lambda: _marker(doc, rng).__setitem__("size", 1e-12)),
        ("marker-quiet", lambda: _marker(doc, rng).__setitem__("quiet_cells", 1e300)),
        ("marker-id-out", lambda: _marker(doc, rng).__setitem__("id", _pick(rng, [250, -1, 10**400, 2**64]))),
        ("marker-dict", lambda: _marker(doc, rng).__setitem__("dictionary", _pick(rng, ["DICT_9X9_1", "", "apriltag", "DICT_APRILTAG_36h11", "DICT_ARUCO_MIP_36h12", "aruco_original"]))),
        ("marker-same-id", lambda: (doc.get("markers") or []).append(copy.deepcopy(_marker(doc, rng)))),
        ("marker-far", lambda: _marker(doc, rng).__setitem__("upright", {"x": 1e12, "y": 0, "z": 0.1})),
        ("marker-under", lambda: _marker(doc, rng).__setitem__("flat", {"x": 0, "y": 0, "z": -5})),
        ("marker-pose-nan", lambda: _marker(doc, rng).__setitem__("pose", {"xyz": [math.nan, 0, 0]})),
        ("marker-mount-self", lambda: _marker(doc, rng).__setitem__("mount", {"object": "nothing"})),
        ("marker-mount-list", lambda: _marker(doc, rng).__setitem__("mount", {"robot": ["tb3"]})),
        ("marker-mount-dict", lambda: _marker(doc, rng).__setitem__("mount", {"robot": {"a": 1}, "object": 3})),
        ("motion-speed", lambda: _marker(doc, rng).__setitem__("motion", {"path": [[0, 0], [1, 1]], "speed": _pick(rng, [0, 1e300, -1, 1e6])})),
        ("motion-still", lambda: _marker(doc, rng).__setitem__("motion", {"path": [[0, 0], [0, 0]], "speed": 1.0, "mode": "loop"})),
        ("motion-face", lambda: _marker(doc, rng).__setitem__("motion", {"path": [[0, 0], [1, 0]], "speed": 0.1, "face": _pick(rng, [["tb3"], {"x": 1}, 5, "nobody"])})),
        ("camera-nothing", lambda: _cam(doc, rng).update(position=[0, 0, 2], look_at=[0, 0, 50], robot=None, mount=None)),
        ("camera-same", lambda: _cam(doc, rng).update(position=[1, 1, 1], look_at=[1, 1, 1], robot=None, mount=None)),
        ("camera-far", lambda: _cam(doc, rng).update(position=[1e200, 0, 1], look_at=[0, 0, 0], robot=None, mount=None)),
        ("camera-under", lambda: _cam(doc, rng).update(position=[0, 0, -3], look_at=[0, 0, -10], robot=None, mount=None)),
        ("camera-mount", lambda: _cam(doc, rng).__setitem__("mount", {"x": 1e300, "pitch_deg": 1e300})),
        ("camera-robot-list", lambda: _cam(doc, rng).__setitem__("robot", ["tb3"])),
        ("camera-robot-dict", lambda: _cam(doc, rng).__setitem__("robot", {"name": "tb3"})),
        ("effects", lambda: _cam(doc, rng).__setitem__("effects", {_pick(rng, ["noise_sigma", "brightness", "contrast", "gamma", "exposure", "blur_samples", "jpeg_quality", "lighting_swing", "lighting_period"]): _pick(rng, [0, -1, 1e300, 1e6, 0.5, 101, 64, 65, 1e-300])})),
        ("effects-blur", lambda: _cam(doc, rng).__setitem__("effects", {"exposure": _pick(rng, [1e300, 100.0, 0.05]), "blur_samples": _pick(rng, [1, 64, 1.5])})),
        ("robot-wall", lambda: _robot(doc, rng).__setitem__("pose", [2.0, 0.0, 0])),
        ("robot-far", lambda: _robot(doc, rng).__setitem__("pose", [1e300, -1e300, 1e300])),
        ("robot-stack", lambda: [r.__setitem__("pose", [0, 0, 0]) for r in (doc.get("robots") or {}).values() if isinstance(r, dict)]),
        ("robot-limits", lambda: _robot(doc, rng).__setitem__("limits", _pick(rng, [{"v_max": "fast"}, {"v_max": 0}, {"v_max": 1e300}, {"w_max": math.nan}, {"foo": 1}, {"v_max": 10**400}, {"v_max": [1]}, {"a_max": 1e-300}, "slow", [1, 2]]))),
        ("robot-noise", lambda: _robot(doc, rng).__setitem__("noise", _pick(rng, [{"slip": 1e300}, {"odom_drift": 1e6}, {"odom_scale": [1e300, 1, 1]}, {"slip": 5.0}, {"odom_scale": "x"}]))),
        ("robot-type", lambda: _robot(doc, rng).__setitem__("type", _pick(rng, [["thymio"], {"t": 1}, 3, None, "THYMIO"]))),
        ("robot-path", lambda: _robot(doc, rng).update(path=[[0, 0], [0, 0]], path_speed=_pick(rng, [1e300, 1e-300, 0.1]))),
        ("robot-path-far", lambda: _robot(doc, rng).update(path=[[0, 0], [1e300, 0]])),
        ("controlled", lambda: doc.__setitem__("controlled", _pick(rng, [["tb3"], {"a": 1}, 5, "nobody", ""]))),
        ("primary", lambda: doc.__setitem__("primary_camera", _pick(rng, [["front"], {"a": 1}, 5, "nobody"]))),
        ("name", lambda: doc.__setitem__("name", _pick(rng, [["x"], {"a": 1}, 5, None, "../../x", "x" * 5000]))),
        ("color", lambda: doc.__setitem__("background", _pick(rng, [[256, 0, 0], [-1, 0, 0], [0.5, 0.5, 0.5], "magenta", [1e300, 0, 0]]))),
        ("wall", lambda: doc.__setitem__("walls", {"w": {"from": [0, 0], "to": _pick(rng, [[0, 0], [1e300, 0], [1, 1]]), "thickness": _pick(rng, [1e-300, 1e300, 0.05])}})),
        ("box", lambda: doc.__setitem__("obstacles", {"b": {"center": [0.5, 0], "size": _pick(rng, [[1e300, 1, 1], [1e-300, 1e-300, 1e-300], [10, 10, 10]]), "z": _pick(rng, [0, 1e300, 100])}})),
        ("object-face", lambda: doc.__setitem__("objects", {"o": {"center": [0.5, 0], "size": [0.1, 0.1, 0.1], "markers": [{"id": 9, "size": _pick(rng, [0.05, 5.0]), "face": _pick(rng, ["top", "+z", ["-x"], None]), "offset": _pick(rng, [[0, 0], [1e300, 0], "x"])}]}})),
        ("name-clash", lambda: doc.__setitem__("obstacles", {n: {"center": [1.5, 1.5], "size": [0.1, 0.1, 0.1]} for n in (doc.get("robots") or {"x": 0})})),
        ("texture", lambda: doc.__setitem__("floor", {"texture": _pick(rng, ["/dev/zero", "/etc/passwd", "nope.png", ".", ["a"]])})),
        ("description", lambda: doc.__setitem__("description", _weird(rng))),
    ]  # fmt: skip
    label, edit = edits[int(rng.integers(len(edits)))]
    edit()
    return f"range-{label}"


STRUCTURAL: list[tuple[float, Callable[[dict[str, Any], Rng], str]]] = [
    (0.30, _swap_type), (0.08, _delete), (0.07, _unknown_key), (0.05, _duplicate),
    (0.05, _empty), (0.07, _enormous), (0.38, _out_of_range),
]  # fmt: skip


# --- text-level mutations ---------------------------------------------------------------
def _text(data: bytes, rng: Rng) -> tuple[bytes, str]:
    kind = _pick(rng, ["truncate", "flip", "tabs", "bom", "latin1", "nul", "bigint",
                       "deep", "keys", "tag", "crlf", "control"])  # fmt: skip
    if kind == "truncate":
        return data[: int(rng.integers(1, max(2, len(data))))], kind
    if kind == "flip":
        b = bytearray(data)
        for _ in range(int(rng.integers(1, 8))):
            b[int(rng.integers(len(b)))] = int(rng.integers(256))
        return bytes(b), kind
    if kind == "tabs":
        return data.replace(b"  ", b"\t", int(rng.integers(1, 6))), kind
    if kind == "bom":
        return b"\xef\xbb\xbf" + data, kind
    if kind == "latin1":
        return data.replace(b"name: ", "name: caf\u00e9 ".encode("latin-1"), 1), kind
    if kind == "nul":
        i = int(rng.integers(len(data)))
        return data[:i] + b"\x00" + data[i:], kind
    if kind == "bigint":  # more digits than int() converts (Python 3.11's 4300 limit)
        return data.replace(b"physics_hz: 100", b"physics_hz: " + b"9" * 5000, 1), kind
    if kind == "deep":
        return data + b"\nextra: " + b"[" * 5000 + b"]" * 5000 + b"\n", kind
    if kind == "keys":  # mapping keys that are not strings, unhashable or mixed
        key = _pick(rng, [b"5", b"[1, 2]", b"{a: 1}", b"null", b"true", b"1.5", b"? [x]"])
        return data + b"\n" + key + b": 1\n", kind
    if kind == "tag":
        tag = _pick(rng, [b"!!python/object:os.system", b"!!binary", b"!!set", b"!!timestamp"])
        return data.replace(b"name: ", b"name: " + tag + b" ", 1), kind
    if kind == "crlf":
        return data.replace(b"\n", b"\r\n"), kind
    return data.replace(b"name: ", b"name: \x1b]0;pwned\x07\x08", 1), kind


def _mutate(doc: dict[str, Any], rng: Rng, how: Callable[[dict[str, Any], Rng], str]) -> str:
    """``how(doc)``; when an earlier change left no place for it (a section that is no
    longer a mapping), a type swap instead."""
    try:
        return how(doc, rng)
    except (TypeError, KeyError, AttributeError, IndexError):
        return _swap_type(doc, rng)


def _dump(doc: Any) -> bytes:
    dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)  # libyaml: 50x faster on big lists
    return yaml.dump(doc, Dumper=dumper, allow_unicode=True, sort_keys=False, width=4096).encode()


def generate(root: Path, seed: int) -> list[Case]:
    root.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    bases = {p.stem: yaml.safe_load(p.read_text()) for p in sorted(SCENES.glob("*.yaml"))}
    names = sorted(bases)
    weights = np.array([w for w, _ in STRUCTURAL])
    cases: list[Case] = []
    for i in range(CASES):
        base = names[i % len(names)]
        doc = copy.deepcopy(bases[base])
        if rng.random() < 0.15:
            data, label = _text(_dump(doc), rng)
        else:
            k = int(rng.choice(len(STRUCTURAL), p=weights / weights.sum()))
            label = _mutate(doc, rng, STRUCTURAL[k][1])
            if rng.random() < 0.2:  # two changes at once sometimes
                label += "+" + _mutate(doc, rng, STRUCTURAL[int(rng.integers(len(STRUCTURAL)))][1])
            data = _dump(doc)
        if len(data) > MAX_BYTES:
            data = data[:MAX_BYTES]
            label += "-cut"
        f = root / f"{i:04d}-{base}.yaml"
        f.write_bytes(data)
        out = root / f"out-{i:04d}"
        if i % 4 == 3:
            argv = ("sim", BEHAVIOUR[base], "--scene", str(f), "--duration", "0.3",
                    "--no-video", "--out", str(out))  # fmt: skip
        else:
            argv = ("sim", "render", str(f), "--out", str(out), "--ideal")
        cases.append(Case(f"scenes/{label}-{i}", argv, inputs=(str(f),)))
    return cases
