"""The params YAML reader (``ros.params.load_params_file``) on hostile files, without ROS."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from markerservo.errors import MarkerServoError
from markerservo.ros import params


def test_yaml_aliases_are_refused_quickly(tmp_path: Path) -> None:
    """A "billion laughs" of 1 kB is one clear error naming the line and the alias."""
    lines = ['l0: &l0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    lines += [f"l{i}: &l{i} [{','.join([f'*l{i - 1}'] * 9)}]" for i in range(1, 10)]
    f = tmp_path / "laughs.yaml"
    f.write_text("\n".join(lines) + "\n/**:\n  ros__parameters:\n    ids: *l9\n")
    assert f.stat().st_size < 2000
    start = time.monotonic()
    with pytest.raises(MarkerServoError, match=r"laughs\.yaml: line 2: YAML aliases \(\*l0\)"):
        params.load_params_file(f, "markerservo_detector")
    assert time.monotonic() - start < 1.0


def test_a_merge_key_is_an_alias_too(tmp_path: Path) -> None:
    f = tmp_path / "merge.yaml"
    f.write_text(
        "base: &b {ros__parameters: {marker_size: 0.1}}\nmarkerservo_detector:\n  <<: *b\n"
    )
    with pytest.raises(MarkerServoError, match=r"line 3: YAML aliases \(\*b\) are not allowed"):
        params.load_params_file(f, "markerservo_detector")


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("a: [1, 2\n", "is not valid YAML"),
        ("/**:\n  ros__parameters:\n    n: " + "9" * 5000 + "\n", "is not valid YAML"),
        ("a: " + "[" * 2000 + "]" * 2000 + "\n", "is not valid YAML"),
    ],
)
def test_bad_yaml_is_one_error(tmp_path: Path, text: str, needle: str) -> None:
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(MarkerServoError, match=needle) as exc:
        params.load_params_file(f, "x")
    assert "\n" not in str(exc.value)


def test_not_utf8_and_a_bom(tmp_path: Path) -> None:
    f = tmp_path / "latin1.yaml"
    f.write_bytes("/**:\n  ros__parameters:\n    name: caf\u00e9\n".encode("latin-1"))
    with pytest.raises(MarkerServoError, match="is not valid YAML"):
        params.load_params_file(f, "x")
    f.write_bytes(b"\xef\xbb\xbf/**:\n  ros__parameters:\n    marker_size: 0.2\n")
    assert params.load_params_file(f, "x") == {"marker_size": 0.2}
