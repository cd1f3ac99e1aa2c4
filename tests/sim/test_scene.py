"""Scene files: built-ins load and show what they promise; bad files fail with clear errors."""

from __future__ import annotations

import copy
from dataclasses import replace
from pathlib import Path

import pytest
import yaml

from markerservo.errors import MarkerServoError
from markerservo.markers import Detector
from markerservo.sim import World
from markerservo.sim.scenes import list_scenes, load_scene

GOOD = """
name: mine
robots:
  tb3: {type: turtlebot3_burger, pose: [0, 0, 0], controlled: true}
cameras:
  front:
    robot: tb3
    mount: {x: 0.04, z: 0.1}
    intrinsics: {width: 320, height: 240, hfov_deg: 60}
markers:
  - {id: 3, size: 0.1, upright: {x: 1.0, y: 0.0, z: 0.1, facing_deg: 180}}
"""


def write(tmp_path: Path, text: str, name: str = "scene.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def changed(changes: dict[str, object], delete_none: bool = True) -> dict[str, object]:
    """GOOD with ``changes`` made: a key ``a__0__b`` is the path data["a"][0]["b"]; a None
    value deletes the key (unless ``delete_none`` is False: then it sets None)."""
    data = yaml.safe_load(GOOD)
    for path, value in changes.items():
        node = data
        keys = path.split("__")
        for k in keys[:-1]:
            node = node[int(k)] if isinstance(node, list) else node[k]
        if value is None and delete_none:
            del node[keys[-1]]
        else:
            node[keys[-1]] = value
    return data  # type: ignore[no-any-return]


def edited(**changes: object) -> str:
    return yaml.safe_dump(changed(changes))


def test_builtin_scenes_listed_and_load() -> None:
    names = list_scenes()
    for n in ("chase", "chase_moving", "search", "robomaster_pick", "overhead_arena"):
        assert n in names
        load_scene(n)


def test_user_scene_file_loads(tmp_path: Path) -> None:
    world = World.from_scene(write(tmp_path, GOOD), seed=1)
    obs = world.step()
    assert [d.id for d in Detector().detect(obs.images["front"])] == [3]


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        (
            edited(robots__tb3__type="tortoisebot"),
            "robots.tb3.type: unknown robot type 'tortoisebot'",
        ),
        (edited(markers__0__id=250), "markers[0].id: marker id 250 is not in DICT_5X5_250"),
        (edited(markers__0__size=-0.1), "markers[0].size: must be positive"),
        (edited(cameras__front__intrinsics=None), "cameras.front.intrinsics: missing intrinsics"),
        (
            edited(cameras__front__intrinsics={"hfov_deg": 60}),
            "cameras.front.intrinsics: missing intrinsics: width and height",
        ),
        (
            edited(markers__0__dictionary="DICT_9X9_1"),
            "markers[0].dictionary: unknown marker dictionary",
        ),
        (edited(cameras__front__robot="r2d2"), "cameras.front.robot: no robot named 'r2d2'"),
        (edited(colour="red"), "colour: unknown key"),
        (edited(cameras__front__effects={"noise": 2}), "cameras.front.effects: unknown effect"),
    ],
)
def test_validation_names_file_and_field(tmp_path: Path, text: str, needle: str) -> None:
    p = write(tmp_path, text, "bad_scene.yaml")
    with pytest.raises(MarkerServoError) as exc:
        load_scene(p)
    msg = str(exc.value)
    assert msg.startswith("bad_scene.yaml: ")
    assert needle in msg


def test_not_yaml(tmp_path: Path) -> None:
    p = write(tmp_path, "robots: [unclosed\n  : {", "broken.yaml")
    with pytest.raises(MarkerServoError, match=r"broken.yaml: not a valid YAML file"):
        load_scene(p)
    p = write(tmp_path, "- just\n- a list\n", "list.yaml")
    with pytest.raises(MarkerServoError, match=r"list.yaml: a scene file must be a YAML mapping"):
        load_scene(p)
    png = tmp_path / "image.yaml"
    png.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe")
    with pytest.raises(MarkerServoError, match=r"image.yaml: not a valid YAML file"):
        load_scene(png)


def test_unknown_scene_name() -> None:
    with pytest.raises(MarkerServoError, match=r"built-in scenes: .*chase"):
        load_scene("no_such_scene")


def test_overrides_are_merged() -> None:
    world = World.from_scene(
        "chase", overrides={"cameras": {"front": {"fps": 15, "effects": {"noise_sigma": 0}}}}
    )
    assert world.dt == pytest.approx(1 / 15)
    assert world.cameras["front"].effects.noise_sigma == 0


def test_seed_scenes_show_their_markers() -> None:
    det = Detector("DICT_5X5_250")
    expect = {
        "chase": {"front": [0]},
        "overhead_arena": {"overhead": [0, 1]},
        "robomaster_pick": {"arm": [55, 56, 57]},
        "search": {"front": []},
    }
    for name, cams in expect.items():
        world = World.from_scene(name, seed=0)
        for cam, ids in cams.items():
            img = world.render_camera(cam)
            assert [d.id for d in det.detect(img)] == ids, (name, cam)
            assert [v.id for v in world.visible_markers(cam)] == ids
    rm = World.from_scene("robomaster_pick")
    assert rm.controlled == "robomaster"
    assert rm.cameras["arm"].T_base_cam is not None
    oa = World.from_scene("overhead_arena")
    assert oa.cameras["overhead"].model.model == "fisheye"
    assert oa.cameras["overhead"].T_world_cam is not None and oa.cameras["overhead"].robot is None


def test_cli_render_writes_frames_and_top_view(tmp_path: Path) -> None:
    import cv2

    from markerservo.cli import main

    def run(args: list[str]) -> int | str | None:
        try:
            return main(args)
        except SystemExit as exc:  # typer exits with the command's code
            return exc.code

    out = tmp_path / "render"
    assert run(["sim", "render", "overhead_arena", "--out", str(out)]) == 0
    for name in ("overhead", "front", "top"):
        img = cv2.imread(str(out / f"{name}.png"))
        assert img is not None and img.ndim == 3
    # Seed 002's red blocks show up red for its colour mask.
    img = cv2.imread(str(out / "overhead.png"))
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
    red = cv2.inRange(hsv, (0, 120, 80), (10, 255, 255)) | cv2.inRange(
        hsv, (170, 120, 80), (180, 255, 255)
    )
    _n, _labels, stats, _c = cv2.connectedComponentsWithStats(red)
    assert sum(1 for s in stats[1:] if s[cv2.CC_STAT_AREA] > 100) == 3
    assert run(["sim", "render", "no_such_scene", "--out", str(out)]) == 1


def test_floor_texture(tmp_path: Path) -> None:
    import cv2
    import numpy as np

    tex = np.zeros((64, 64, 3), np.uint8)
    tex[:32] = (0, 200, 0)  # texture top = world +y = left of a robot looking along +x
    cv2.imwrite(str(tmp_path / "floor.png"), tex)
    text = GOOD + "floor: {texture: floor.png, extent: [-1, -1, 3, 1]}\n"
    world = World.from_scene(write(tmp_path, text))
    img = world.render_camera("front")
    assert (img[-5:, :100, 1] > 150).all()
    assert (img[-5:, -100:, 1] < 50).all()


def test_typo_in_a_key_is_an_error(tmp_path: Path) -> None:
    p = write(tmp_path, edited(cameras__front__fsp=30), "typo.yaml")
    with pytest.raises(MarkerServoError, match=r"typo.yaml: cameras.front.fsp: unknown key"):
        load_scene(p)
    p = write(tmp_path, edited(markers__0__upright={"x": 1, "facing": 180}), "typo2.yaml")
    with pytest.raises(MarkerServoError, match=r"markers\[0\].upright.facing: unknown key"):
        load_scene(p)


def test_yaml_aliases_are_refused_quickly(tmp_path: Path) -> None:
    """A "billion laughs" of 1 kB (9 levels of 9 aliases) is one clear error, not GBs."""
    import time

    lines = ['l0: &l0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    lines += [f"l{i}: &l{i} [{','.join([f'*l{i - 1}'] * 9)}]" for i in range(1, 10)]
    text = "\n".join(lines).replace("l0:", "name:", 1) + "\nwalls: *l9\n"
    p = write(tmp_path, text, "laughs.yaml")
    assert p.stat().st_size < 2000
    start = time.monotonic()
    with pytest.raises(MarkerServoError, match=r"^laughs\.yaml: line 2: YAML aliases \(\*l0\)"):
        load_scene(p)
    assert time.monotonic() - start < 1.0
    big = write(tmp_path, "# " + "x" * (5 * 1024 * 1024) + "\n" + GOOD, "big.yaml")
    with pytest.raises(MarkerServoError, match=r"^big\.yaml: .* too large for a scene file"):
        load_scene(big)


@pytest.mark.parametrize("name", ["../../x", "/abs/x", "a/b", "..", "", "cam\x1b[2J", "a b"])
@pytest.mark.parametrize("kind", ["cameras", "robots", "objects", "obstacles", "walls"])
def test_names_must_be_plain(tmp_path: Path, kind: str, name: str) -> None:
    data = yaml.safe_load(GOOD)
    if kind == "cameras":
        data["cameras"] = {name: data["cameras"]["front"]}
    elif kind == "robots":
        data["robots"] = {name: data["robots"]["tb3"]}
        data["cameras"]["front"]["robot"] = name
    elif kind == "walls":
        data["walls"] = {name: {"from": [2, -1], "to": [2, 1]}}
    else:
        data[kind] = {name: {"center": [2, 0], "size": [0.2, 0.2, 0.2]}}
    p = write(tmp_path, yaml.safe_dump(data), "names.yaml")
    with pytest.raises(MarkerServoError) as exc:
        load_scene(p)
    msg = str(exc.value)
    assert msg.startswith(f"names.yaml: {kind}: name {name!r} is not allowed")
    assert "\x1b" not in msg and "\n" not in msg


def test_names_of_a_scene_built_in_code_are_checked() -> None:
    scene = load_scene("chase")
    scene.cameras[0].name = "../escape"
    scene.primary_camera = None
    with pytest.raises(MarkerServoError, match=r"cameras: name '\.\./escape' is not allowed"):
        World(scene)


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        ({"physics_hz": 1e6}, "scene.physics_hz: must be at most 1000"),
        ({"cameras__front__fps": 1e5}, "cameras.front.fps: must be at most 240"),
        (
            {"cameras__front__intrinsics": {"width": 100_000, "height": 240, "hfov_deg": 60}},
            "cameras.front.intrinsics.width: must be a whole number in 1..4096",
        ),
        (
            {"cameras__front__intrinsics": {"width": 320, "height": 10**6, "hfov_deg": 60}},
            "cameras.front.intrinsics.height: must be a whole number in 1..4096",
        ),
        (
            {"cameras__front__effects": {"exposure": 0.01, "blur_samples": 10**9}},
            "cameras.front.effects.blur_samples: must be a whole number in 1..64",
        ),
    ],
)
def test_rates_and_sizes_are_bounded(
    tmp_path: Path, change: dict[str, object], needle: str
) -> None:
    p = write(tmp_path, edited(**change), "huge.yaml")
    with pytest.raises(MarkerServoError) as exc:
        load_scene(p)
    assert str(exc.value).startswith("huge.yaml: ") and needle in str(exc.value)


def test_bounds_hold_for_scenes_built_in_code() -> None:
    scene = load_scene("chase")
    scene.physics_hz = 1e6
    with pytest.raises(MarkerServoError, match=r"physics_hz: must be in \[10, 1000\]"):
        World(scene)
    scene = load_scene("chase")
    scene.cameras[0].fps = 1e5
    with pytest.raises(MarkerServoError, match=r"fps must be in \[1, 240\]"):
        World(scene)
    scene = load_scene("chase")
    scene.cameras[0].model = scene.cameras[0].model.with_size(20_000, 20_000)
    with pytest.raises(MarkerServoError, match=r"image 20000x20000 is larger than the simulator"):
        World(scene)
    scene = load_scene("chase")
    scene.cameras[0].model = scene.cameras[0].model.with_size(4096, 4096)  # sides ok, area not
    with pytest.raises(MarkerServoError, match=r"image 4096x4096 is larger than the simulator"):
        World(scene)
    scene = load_scene("chase")
    scene.robots += [replace(scene.robots[0], name=f"r{i}") for i in range(16)]
    with pytest.raises(MarkerServoError, match=r"robots: 17 robots, at most 16"):
        World(scene)


# --- issue 13: mutated scenes fail with one error naming the field, never a traceback -----
NAN = float("nan")
CAM = {"robot": "tb3", "intrinsics": {"width": 320, "height": 240, "hfov_deg": 60}}


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        # numbers: huge integers (float() overflows on them), NaN, inf, text, out of range
        ({"physics_hz": 10**400}, "scene.physics_hz: must be at most 1000"),
        ({"physics_hz": 1}, "scene.physics_hz: must be at least 10"),
        ({"robots__tb3__pose": [10**400, 0, 0]}, "robots.tb3.pose: expected numbers between"),
        ({"robots__tb3__pose": [NAN, 0, 0]}, "robots.tb3.pose: expected numbers between"),
        ({"robots__tb3__pose": [1e300, 0, 0]}, "robots.tb3.pose: expected numbers between"),
        ({"markers__0__upright": {"x": NAN}}, "markers[0].upright.x: must be a number, got nan"),
        ({"markers__0__upright": {"x": 1e12}}, "markers[0].upright.x: must be at most 10000"),
        ({"markers__0__size": 10**400}, "markers[0].size: must be at most 10"),
        ({"markers__0__size": 100.0}, "markers[0].size: must be at most 10"),
        ({"markers__0__quiet_cells": 1e300}, "markers[0].quiet_cells: must be at most 10"),
        ({"markers__0__id": 10**400}, "markers[0].id: marker id 1000000000"),
        ({"cameras__front__fps": 0}, "cameras.front.fps: must be at least 1"),
        ({"cameras__front__fps": 1e-6}, "cameras.front.fps: must be at least 1"),
        ({"cameras__front__latency": 1e9}, "cameras.front.latency: must be at most 1"),
        ({"cameras__front__intrinsics__width": 320.5}, "intrinsics.width: must be a whole number"),
        ({"cameras__front__intrinsics__hfov_deg": 180}, "intrinsics.hfov_deg: must be below 180"),
        ({"cameras__front__intrinsics__model": 3}, "intrinsics.model: must be plumb_bob or"),
        (
            {"cameras__front__intrinsics": {"width": 320, "height": 240, "K": [1e300] * 4}},
            "cameras.front.intrinsics.K: expected numbers between -1e+07 and 1e+07",
        ),
        ({"cameras__front__effects": {"blur_samples": 1.5}}, "effects.blur_samples: must be a"),
        ({"cameras__front__effects": {"exposure": 100.0}}, "effects.exposure: must be at most 1"),
        ({"cameras__front__effects": {"jpeg_quality": 101}}, "effects.jpeg_quality: must be a"),
        ({"cameras__front__effects": {True: 1, "x": 2}}, "unknown effect(s) ['True', 'x']"),
        ({"floor": {"extent": [5, 5, -5, -5]}}, "floor.extent: must be [x0, y0, x1, y1] with"),
        ({"room": {"size": [1e-9, 1e-9]}}, "room.size: must be at least 0.01 m"),
        ({"background": [1e300, 0, 0]}, "background: expected numbers between"),
        ({"robots__tb3__noise": {"slip": 5.0}}, "robots.tb3.noise.slip: must be at most 1"),
        # a robot limit as text, a list, a huge number or unknown
        ({"robots__tb3__limits": {"v_max": "fast"}}, "robots.tb3.limits.v_max: must be a number"),
        ({"robots__tb3__limits": {"v_max": [1]}}, "robots.tb3.limits.v_max: must be a number"),
        ({"robots__tb3__limits": {"v_max": 10**400}}, "robots.tb3.limits.v_max: must be at most"),
        ({"robots__tb3__limits": {"v_max": 0}}, "robots.tb3.limits.v_max: must be positive"),
        ({"robots__tb3__limits": {"speed": 1}}, "robots.tb3.limits.speed: unknown key"),
        ({"robots__tb3__limits": "slow"}, "robots.tb3.limits: expected a mapping, got str"),
        # a list, a mapping or a number where a name is expected
        ({"robots__tb3__type": ["thymio"]}, "robots.tb3.type: unknown robot type ['thymio']"),
        ({"robots__tb3__type": {"t": 1}}, "robots.tb3.type: unknown robot type {'t': 1}"),
        ({"cameras__front__robot": ["tb3"]}, "cameras.front.robot: no robot named ['tb3']"),
        ({"cameras__front__robot": {"name": "tb3"}}, "cameras.front.robot: no robot named {"),
        ({"markers__0__mount": {"robot": ["tb3"]}}, "markers[0].mount.robot: no robot named"),
        ({"markers__0__mount": {"robot": "tb3", "object": "b"}}, "markers[0].mount: give exactly"),
        ({"markers__0__dictionary": ["DICT_4X4_50"]}, "markers[0].dictionary: expected a"),
        (
            {"markers__0__motion": {"path": [[0, 0], [1, 0]], "speed": 0.1, "face": {"x": 1}}},
            "markers[0].motion.face: no robot named {'x': 1}",
        ),
        (
            {
                "objects": {
                    "box": {
                        "center": [1, 0],
                        "size": [0.1, 0.1, 0.1],
                        "markers": [{"id": 9, "size": 0.05, "face": ["-x"]}],
                    }
                }
            },
            "objects.box.markers[0].face: must be one of",
        ),
        ({"controlled": ["tb3"]}, "controlled: no robot named ['tb3']"),
        ({"primary_camera": {"a": 1}}, "primary_camera: no camera named {'a': 1}"),
        ({"name": ["x"]}, "name: must be text"),
        ({"description": {"a": 1}}, "description: must be text"),
        ({"robots__tb3__controlled": "yes"}, "robots.tb3.controlled: must be true or false"),
        (
            {"obstacles": {"b": {"center": [1, 0], "size": [0.1, 0.1, 0.1], "collidable": "no"}}},
            "obstacles.b.collidable: must be true or false",
        ),
        (
            {"robots__r2": {"type": "thymio", "controlled": True}},
            "is controlled already; mark one robot",
        ),
        # cameras: a fixed one at the point it looks at; too many, too many pixels
        (
            {
                "cameras__front": {
                    "position": [1, 1, 1],
                    "look_at": [1, 1, 1],
                    "intrinsics": CAM["intrinsics"],
                }
            },
            "cameras.front.look_at: camera position and look_at are the same point",
        ),
        (
            {"cameras": {f"c{i}": copy.deepcopy(CAM) for i in range(9)}},
            "cameras: 9 entries, at most 8",
        ),
        (
            {
                "cameras": {
                    f"c{i}": {
                        "robot": "tb3",
                        "fps": 240,
                        "intrinsics": {"width": 4096, "height": 2160, "hfov_deg": 60},
                    }
                    for i in range(2)
                }
            },
            "cameras: together they render",
        ),
        (
            {
                "cameras__front__latency": 1.0,
                "cameras__front__fps": 240,
                "cameras__front__intrinsics": {"width": 4096, "height": 2160, "hfov_deg": 60},
            },
            "cameras.front.latency: 1 s at 240 fps keeps",
        ),
        # counts: refused before the entries are read
        ({"walls": {f"w{i}": {"from": [0, 0], "to": [1, 0]} for i in range(300)}}, "walls: 300"),
        ({"robots": {f"r{i}": {"type": "thymio"} for i in range(17)}}, "robots: 17 entries"),
        (
            {
                "room": {"size": [4, 4]},
                "obstacles": {f"o{i}": {"center": [1, 1], "size": [1, 1, 1]} for i in range(253)},
            },
            "walls, obstacles, objects: 257 bodies (room walls included), at most 256",
        ),
    ],
)
def test_bad_values_name_the_field(tmp_path: Path, change: dict[str, object], needle: str) -> None:
    data = changed(change, delete_none=False)
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.dump(data, Dumper=yaml.SafeDumper))
    with pytest.raises(MarkerServoError) as exc:
        load_scene(p)
    msg = str(exc.value)
    assert msg.startswith("bad.yaml: ") and needle in msg, msg
    assert "\n" not in msg and len(msg) < 600


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        (GOOD + "5: 1\ntrue: 2\n", "bad.yaml: 5, True: unknown key(s)"),
        (
            GOOD + "physics_hz: " + "9" * 5000 + "\n",
            "not a valid YAML file (line 2: cannot read a value (ValueError: Exceeds",
        ),
        (GOOD.replace("name: mine", "name: !!timestamp mine"), "not a valid YAML file"),
        (GOOD.replace("name: mine", "name: !!python/object:os.system x"), "not a valid YAML"),
        (GOOD + "extra: " + "[" * 3000 + "]" * 3000 + "\n", "not a valid YAML file"),
        (GOOD.replace("  tb3:", "\ttb3:"), "not a valid YAML file (line 4: found character"),
        ("robots:\n  ~: {type: thymio}\n", "robots: name 'None' is not allowed"),
    ],
)
def test_bad_yaml_is_one_error(tmp_path: Path, text: str, needle: str) -> None:
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    with pytest.raises(MarkerServoError) as exc:
        load_scene(p)
    assert needle in str(exc.value) and "\n" not in str(exc.value), str(exc.value)


def test_a_bom_and_crlf_line_ends_are_fine(tmp_path: Path) -> None:
    p = tmp_path / "windows.yaml"
    p.write_bytes(b"\xef\xbb\xbf" + GOOD.replace("\n", "\r\n").encode())
    assert load_scene(p).name == "mine"


def test_a_large_scene_file_is_refused_before_it_is_parsed(tmp_path: Path) -> None:
    p = write(tmp_path, GOOD + "description: " + "x" * (1024 * 1024) + "\n", "big.yaml")
    with pytest.raises(MarkerServoError, match=r"too large for a scene file \(limit 1048576\)"):
        load_scene(p)


def test_odd_but_valid_scenes_render(tmp_path: Path) -> None:
    """A camera looking at the sky, a robot inside a wall, a 1x1 image, a 4K camera."""
    from markerservo.sim import World

    data = yaml.safe_load(GOOD)
    data["room"] = {"size": [4, 4]}
    data["robots"]["tb3"]["pose"] = [2.0, 0.0, 0]  # in the east wall
    data["cameras"]["sky"] = {"position": [0, 0, 2], "look_at": [0, 0, 50], "intrinsics": {
        "width": 1, "height": 1, "hfov_deg": 60}}  # fmt: skip
    data["cameras"]["big"] = {"position": [0, 0, 2], "look_at": [0, 0, 0], "fps": 1,
                              "intrinsics": {"width": 4096, "height": 2160, "hfov_deg": 90},
                              "effects": {"noise_sigma": 2.0}}  # fmt: skip
    world = World(load_scene(write(tmp_path, yaml.safe_dump(data), "odd.yaml")))
    assert world.render_camera("sky").shape == (1, 1, 3)
    assert world.render_camera("big").shape == (2160, 4096, 3)
    world.step()
    assert world.top_view().shape == (800, 800, 3)


def test_a_bad_scene_writes_no_run_directory(tmp_path: Path) -> None:
    from markerservo.cli import main

    p = write(tmp_path, edited(robots__tb3__limits={"v_max": "fast"}), "bad.yaml")
    out = tmp_path / "run"
    assert main(["sim", "chase", "--scene", str(p), "--duration", "0.3", "--no-video",
                 "--out", str(out)]) == 1  # fmt: skip
    assert not out.exists()
    assert main(["sim", "render", str(p), "--out", str(out)]) == 1
    assert not out.exists()


def test_marker_count_is_bounded(tmp_path: Path) -> None:
    data = yaml.safe_load(GOOD)
    data["markers"] = [
        {"id": i, "size": 0.05, "dictionary": "DICT_4X4_1000",
         "upright": {"x": 2.0, "y": i * 0.01, "z": 0.1, "facing_deg": 180}}
        for i in range(1000)
    ]  # fmt: skip
    p = write(tmp_path, yaml.dump(data, Dumper=yaml.CSafeDumper), "many.yaml")
    with pytest.raises(MarkerServoError, match=r"many\.yaml: markers: more than 128 markers"):
        load_scene(p)
    data["markers"] = data["markers"][:128]
    assert len(load_scene(write(tmp_path, yaml.safe_dump(data), "ok.yaml")).markers) == 128
