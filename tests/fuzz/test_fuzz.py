"""The fuzz corpus (issue 13): seeded bad inputs through the CLI, 0 tracebacks, 0 hangs.

Each category's generator (``tests/fuzz/gen_<category>.py``) writes its files and command
lines; ``tests/fuzz/harness.py`` runs every one in its own forked process (see there for
what a case must do to pass). Run one category by hand, with a report of each failure:
``python -m tests.fuzz.harness scenes 0 /tmp/fuzz-scenes``.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

# category -> fewest cases its generator must give (together at least the 2,000)
MINIMUM = {"calibration": 500, "images": 400, "videos": 120, "scenes": 600, "params": 400,
           "options": 450}


def test_the_corpus_is_at_least_2000_cases() -> None:
    assert sum(MINIMUM.values()) >= 2000


@pytest.mark.parametrize("category", sorted(MINIMUM))
def test_no_bad_input_gives_a_traceback_a_hang_or_a_bomb(category: str, tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "tests.fuzz.harness", category, "0", str(tmp_path)],
        cwd=ROOT, capture_output=True, text=True, timeout=3000,
    )  # fmt: skip
    outcomes = json.loads((tmp_path / "outcomes.json").read_text())
    assert len(outcomes) >= MINIMUM[category]
    assert proc.returncode == 0, proc.stdout[-6000:] + proc.stderr[-2000:]
    assert all(not o["problems"] for o in outcomes)
