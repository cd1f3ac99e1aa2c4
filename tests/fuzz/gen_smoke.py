"""A handful of cases that check the harness itself (not part of the corpus)."""

from __future__ import annotations

from pathlib import Path

from tests.fuzz.harness import Case


def generate(root: Path, seed: int) -> list[Case]:
    root.mkdir(parents=True, exist_ok=True)
    bad = root / "bad.yaml"
    bad.write_text("camera_matrix: [1, 2\n")
    return [
        Case("smoke/missing", ("camera", "show", str(root / "nope.yaml"))),
        Case("smoke/bad", ("camera", "show", str(bad)), inputs=(str(bad),)),
        Case("smoke/usage", ("camera", "show")),
        Case("smoke/help", ("--help",)),
    ]
