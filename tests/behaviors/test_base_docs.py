"""docs/behaviors.md's complete example runs as written (in a temporary directory) and its
user-written behaviour reaches its goal in the simulator, judged on ground truth."""

from __future__ import annotations

import importlib
import json
import re
import sys
from pathlib import Path
from types import ModuleType

import pytest

DOC = Path(__file__).resolve().parents[2] / "docs" / "behaviors.md"


def _import(code: str, folder: Path, monkeypatch: pytest.MonkeyPatch) -> ModuleType:
    """The code as a module of its own (dataclasses look their module up in sys.modules)."""
    (folder / "docs_example.py").write_text(code, encoding="utf-8")
    monkeypatch.syspath_prepend(str(folder))
    monkeypatch.delitem(sys.modules, "docs_example", raising=False)
    return importlib.import_module("docs_example")


def test_the_user_written_behaviour_in_the_docs_runs_and_reaches_its_goal(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), re.S)
    assert len(blocks) == 1
    code = blocks[0]
    # only public names: nothing private is imported or called from outside the class
    assert not re.search(r"import _|from markerservo\.\w+\._", code)
    monkeypatch.chdir(tmp_path)
    _import(code, tmp_path, monkeypatch)
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("True"), out
    metrics = json.loads((tmp_path / "runs" / "approach" / "metrics.json").read_text())
    assert metrics["success"] is True and metrics["behavior"] == "approach"
    assert abs(metrics["true_final_distance_error_m"]) < 0.05
    for name in ("errors.png", "commands.png", "trajectory.png", "events.jsonl"):
        assert (tmp_path / "runs" / "approach" / name).is_file(), name


def test_the_example_checks_its_parameters(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from markerservo.errors import MarkerServoError

    code = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), re.S)[0]
    mod = _import(code.split("result = run(")[0], tmp_path, monkeypatch)
    with pytest.raises(MarkerServoError, match="approach: distance"):
        mod.Approach(distance=-1.0)
