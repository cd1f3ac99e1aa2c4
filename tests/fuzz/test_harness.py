"""The fuzz harness judges what it is meant to: a clean one-line error passes; a hang,
a crash, a changed input and a wrong exit code do not."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_the_harness_passes_clean_errors_and_catches_the_rest(tmp_path: Path) -> None:
    # run in a fresh interpreter, as the corpus is: the harness forks
    script = textwrap.dedent(f"""
        import json, os, sys
        from pathlib import Path
        from tests.fuzz.harness import Case, run_case
        root = Path({str(tmp_path)!r})
        bad = root / "bad.yaml"
        bad.write_text("camera_matrix: [1, 2\\n")
        cases = [
            Case("missing", ("camera", "show", str(root / "nope.yaml"))),
            Case("malformed", ("camera", "show", str(bad)), inputs=(str(bad),)),
            Case("usage", ("camera", "show")),
            Case("help", ("--help",)),
            Case("hang", ("sim", "chase", "--duration", "600", "--realtime", "--no-video",
                          "--ideal", "--out", str(root / "run"))),
        ]
        out = {{c.name: run_case(c, root) for c in cases}}
        print(json.dumps({{k: [o.code, o.problems] for k, o in out.items()}}))
    """)
    proc = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True,
                          text=True, timeout=300, env={**os.environ, "PYTHONPATH": str(ROOT)})  # fmt: skip
    import json

    got = json.loads(proc.stdout.strip().splitlines()[-1])
    assert got["missing"] == [1, []] and got["malformed"] == [1, []]
    assert got["usage"] == [2, []] and got["help"] == [0, []]
    assert got["hang"][0] is None and got["hang"][1] == ["hung over 10 s"]
