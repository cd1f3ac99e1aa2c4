"""Runs a corpus of bad inputs through the ``markerservo`` command, each in its own process.

A fuzz case is one command line (``Case.argv``) on files a generator wrote. The corpus
runner is a fresh interpreter (``python -m tests.fuzz.harness CATEGORY SEED DIR``) that
imports the CLI once and forks a child per case, so a case costs milliseconds of start-up,
a crash or a hang stays in its child, and the pytest worker's threads never meet a fork.
The child runs ``markerservo.cli.main(argv)``, exactly what the console script runs, with
its file descriptors 1 and 2 redirected to files (so OpenCV's and FFmpeg's own C-level
messages are caught too) and its address space capped, so a memory bomb fails the case
instead of the machine.

A case passes when its process exits by itself within ``HANG_S`` with a documented exit
code, prints no traceback and no library noise, ends an error (exit 1) with one
``error:`` line, peaks under ``MEMORY_LIMIT`` resident, and leaves its inputs unchanged.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import json
import os
import re
import resource
import shutil
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

HANG_S = 10.0  # the bound for one bad input
MEMORY_LIMIT = 1 << 30  # peak resident bytes per case
EXIT_CODES = {0, 1, 2, 3}  # docs: ok, error, usage, ran but did not succeed

# What OpenCV, FFmpeg, libpng/libjpeg/libtiff and GStreamer print on their own.
NOISE = re.compile(
    r"\[ ?(WARN|ERROR|INFO|DEBUG)[: ]|OpenCV\(\d|cv2\.error|@ 0x[0-9a-f]+\]|libpng|libtiff"
    r"|TIFF\w+:|Corrupt JPEG|Premature end of JPEG|GStreamer|gst_|Invalid data found"
)


@dataclass(frozen=True)
class Case:
    """One command line of the corpus.

    ``name``: category/kind-index, shown when it fails. ``argv``: the arguments after
    ``markerservo``. ``inputs``: files the case reads, which must be byte-identical after
    it. ``cwd``: where it runs (outputs with relative paths land there)."""

    name: str
    argv: tuple[str, ...]
    inputs: tuple[str, ...] = ()
    cwd: str = ""


@dataclass
class Outcome:
    name: str
    argv: list[str]
    code: int | None  # exit code; None when killed by a signal or the watchdog
    seconds: float
    peak_bytes: int
    stderr: str
    problems: list[str] = field(default_factory=list)


Generator = Callable[[Path, int], list[Case]]


def generator(category: str) -> Generator:
    """``tests/fuzz/gen_<category>.py``'s ``generate(root, seed)``."""
    module = importlib.import_module(f"tests.fuzz.gen_{category}")
    gen: Generator = module.generate
    return gen


def _digest(path: str) -> str:
    p = Path(path)
    if p.is_dir():
        return "dir:" + ",".join(sorted(c.name for c in p.iterdir()))
    if not p.exists():
        return "missing"
    return hashlib.sha256(p.read_bytes()).hexdigest()


def _child(case: Case, out_path: Path, err_path: Path) -> None:
    """In the forked child: run the command line, exit with its code. Never returns."""
    try:
        fd_out = os.open(out_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        fd_err = os.open(err_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        os.dup2(fd_out, 1)
        os.dup2(fd_err, 2)
        os.close(0)  # no case may wait for a keyboard
        os.open(os.devnull, os.O_RDONLY)
        if case.cwd:
            os.chdir(case.cwd)
        # a bomb meets MemoryError well before it could take the machine down
        limit = _address_space() + 4 * MEMORY_LIMIT
        _, hard = resource.getrlimit(resource.RLIMIT_AS)
        if hard == resource.RLIM_INFINITY or hard > limit:
            resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
        from markerservo.cli import main

        code = main(list(case.argv))
    except BaseException:  # what escapes main() is exactly a traceback a user would see
        import traceback

        traceback.print_exc()
        code = 99
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code if isinstance(code, int) else 98)


def _address_space() -> int:
    """This process's virtual size in bytes (the cap is set above it)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmSize:"):
            return int(line.split()[1]) * 1024
    return 0


def run_case(case: Case, scratch: Path) -> Outcome:
    """Fork, run ``case`` in the child under a watchdog, judge what it left."""
    before = {p: _digest(p) for p in case.inputs}
    out_path, err_path = scratch / "stdout", scratch / "stderr"
    sys.stdout.flush()
    sys.stderr.flush()
    start = time.monotonic()
    pid = os.fork()
    if pid == 0:
        _child(case, out_path, err_path)
    code: int | None = None
    peak = 0
    hung = False
    while True:  # a watchdog, not a timing: the child is killed when it outlives HANG_S
        done, status, usage = os.wait4(pid, os.WNOHANG)
        if done:
            code = os.waitstatus_to_exitcode(status)
            peak = usage.ru_maxrss * 1024
            break
        if time.monotonic() - start > HANG_S:
            hung = True
            os.kill(pid, signal.SIGKILL)
            _, status, usage = os.wait4(pid, 0)
            peak = usage.ru_maxrss * 1024
            break
        time.sleep(0.005)
    seconds = time.monotonic() - start
    stderr = err_path.read_text(errors="replace")
    stdout = out_path.read_text(errors="replace")
    problems: list[str] = []
    if hung:
        problems.append(f"hung over {HANG_S:.0f} s")
    elif code is None or code < 0:
        problems.append(f"killed by signal {-(code or 0)}")
    elif code not in EXIT_CODES:
        problems.append(f"exit code {code}")
    if "Traceback" in stderr or "Traceback" in stdout:
        problems.append("traceback")
    noise = [ln for ln in (stderr + "\n" + stdout).splitlines() if NOISE.search(ln)]
    if noise:
        problems.append(f"library noise: {noise[0][:200]!r}")
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    if code == 1:
        errors = [ln for ln in lines if ln.startswith("error:")]
        if len(errors) != 1 or lines[-1] is not errors[-1]:
            problems.append("an error exit must end with exactly one 'error:' line")
    if peak > MEMORY_LIMIT:
        problems.append(f"peak memory {peak / 2**20:.0f} MiB")
    changed = [p for p in case.inputs if _digest(p) != before[p]]
    if changed:
        problems.append(f"input changed: {changed[0]}")
    return Outcome(case.name, list(case.argv), None if hung else code, round(seconds, 3),
                   peak, stderr[-2000:], problems)  # fmt: skip


def run_corpus(category: str, seed: int, root: Path) -> list[Outcome]:
    """Generate ``category``'s cases under ``root`` and run each one."""
    root.mkdir(parents=True, exist_ok=True)
    shutil.rmtree(root / "cases", ignore_errors=True)  # a fresh corpus, even in an old folder
    cases = generator(category)(root / "cases", seed)
    scratch = root / "scratch"
    scratch.mkdir(exist_ok=True)
    # imported once, so every child inherits them; none of these starts a thread
    for name in ("numpy", "cv2", "yaml", "matplotlib.pyplot", "markerservo.cli"):
        importlib.import_module(name)
    # typer imports pydantic on a command's first call (0.1 s in each child otherwise)
    for name in ("typer._adapters", "typer._coercion"):
        with contextlib.suppress(ImportError):
            importlib.import_module(name)

    return [run_case(c, scratch) for c in cases]


def main(argv: list[str]) -> int:
    """``python -m tests.fuzz.harness CATEGORY SEED DIR``: writes DIR/outcomes.json."""
    category, seed, root = argv[0], int(argv[1]), Path(argv[2])
    outcomes = run_corpus(category, seed, root)
    (root / "outcomes.json").write_text(json.dumps([asdict(o) for o in outcomes], indent=1))
    bad = [o for o in outcomes if o.problems]
    print(f"{category}: {len(outcomes)} cases, {len(bad)} with problems")
    for o in bad[:50]:
        print(f"  {o.name}: {'; '.join(o.problems)}  argv={o.argv}")
        tail = [ln for ln in o.stderr.splitlines() if ln.strip()][-3:]
        for ln in tail:
            print(f"      {ln[:300]}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
