"""Real ROS 1 for tests: a roscore per test on its own port, node processes, a probe.

Nothing here imports rospy: the pytest process may hold ROS 2's message packages, which
share ROS 1's names. Every ROS 1 endpoint is a process of its own: ``roscore`` (Debian's
ros-core), the ``markerservo ros1 ...`` nodes, and ``probe.py`` (the test's subscriber and
publisher), talking TCPROS over loopback. Waits are on events (a line from a process,
a message matching a condition) with deadlines, never sleeps.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]
PROBE = Path(__file__).with_name("probe.py")
MARKERSERVO = [str(Path(sys.executable).with_name("markerservo")), "ros1"]


def ros1_missing() -> str:
    """Why ROS 1 cannot run here ('' when it can)."""
    from markerservo.ros1._rospy import APT_COMMAND, debian_missing

    missing = debian_missing()
    if shutil.which("roscore") is None:
        missing.append("roscore")
    return f"ROS 1 packages missing ({', '.join(missing)}): {APT_COMMAND}" if missing else ""


def require_ros1() -> None:
    """Skip only where ROS 1 is absent and cannot be installed (not root); as root (CI,
    where ./run installs it) a missing install is a failure, never a silent skip."""
    why = ros1_missing()
    if not why:
        return
    if os.geteuid() == 0:
        pytest.fail(f"{why} (running as root, where ./run test installs them)")
    pytest.skip(why)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Lines:
    """A process's output lines, read by a thread; ``wait(pred)`` wakes on each new line."""

    def __init__(self, stream: Any) -> None:
        self.lines: list[str] = []
        self.cond = threading.Condition()
        self.closed = False
        self.thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self.thread.start()

    def _read(self, stream: Any) -> None:
        for line in iter(stream.readline, ""):
            with self.cond:
                self.lines.append(line.rstrip("\n"))
                self.cond.notify_all()
        with self.cond:
            self.closed = True
            self.cond.notify_all()

    def wait(self, pred: Callable[[], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        with self.cond:
            while not pred():
                left = deadline - time.monotonic()
                if left <= 0 or self.closed:
                    return pred()
                self.cond.wait(left)
        return True

    def text(self) -> str:
        with self.cond:
            return "\n".join(self.lines)


class Proc:
    """A child process with its stdout+stderr collected; stopped with SIGINT, then killed."""

    def __init__(self, cmd: Sequence[str], env: dict[str, str], stdin: bool = False) -> None:
        self.cmd = list(cmd)
        self.proc = subprocess.Popen(
            self.cmd, env=env, cwd=ROOT, text=True, bufsize=1,
            stdin=subprocess.PIPE if stdin else subprocess.DEVNULL,
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True,
        )  # fmt: skip
        self.out = Lines(self.proc.stdout)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
        if self.alive():
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)  # its own session: only its children
                self.proc.wait(5)
        self.out.thread.join(5)
        return int(self.proc.returncode)

    def output(self, tail: int = 4000) -> str:
        return self.out.text()[-tail:]


@contextmanager
def roscore(tmp: Path) -> Iterator[dict[str, str]]:
    """Debian's roscore on a free port; yields the environment for nodes that use it."""
    port = free_port()
    env = {
        **os.environ,
        "ROS_MASTER_URI": f"http://127.0.0.1:{port}",
        "ROS_IP": "127.0.0.1",
        "ROS_HOME": str(tmp / "ros_home"),
        "ROS_LOG_DIR": str(tmp / "ros_log"),
        "PYTHONUNBUFFERED": "1",
    }
    env.pop("ROS_HOSTNAME", None)
    core = Proc(["roscore", "-p", str(port)], env)
    try:
        up = core.out.wait(lambda: "started core service [/rosout]" in core.out.text(), 30.0)
        if not up:
            pytest.fail(f"roscore did not start on port {port}:\n{core.output()}")
        yield env
    finally:
        core.stop()


def node(args: Sequence[str], env: dict[str, str]) -> Proc:
    """``markerservo ros1 ARGS`` (the installed command) in its own process."""
    return Proc([*MARKERSERVO, *args], env)


class Probe(Proc):
    """``probe.py``: the messages it received as dicts, and commands to publish."""

    def __init__(self, env: dict[str, str], subs: Sequence[str], camera: bool = False) -> None:
        cmd = [sys.executable, str(PROBE)] + [a for s in subs for a in ("--sub", s)]
        super().__init__(cmd + (["--camera"] if camera else []), env, stdin=True)
        if not self.out.wait(lambda: any('"ready"' in ln for ln in self.out.lines), 30.0):
            pytest.fail(f"probe did not start:\n{self.output()}")

    def records(self) -> list[dict[str, Any]]:
        out = []
        with self.out.cond:
            lines = list(self.out.lines)
        for ln in lines:
            if ln.startswith("{"):
                with suppress(ValueError):
                    out.append(json.loads(ln))
        return out

    def messages(self, topic: str) -> list[dict[str, Any]]:
        return [r for r in self.records() if r.get("topic") == topic]

    def last(self, topic: str) -> dict[str, Any] | None:
        m = self.messages(topic)
        return m[-1]["msg"] if m else None

    def wait(self, pred: Callable[[], bool], timeout: float) -> bool:
        return self.out.wait(pred, timeout)

    def command(self, op: str, timeout: float = 10.0, **kw: Any) -> None:
        """Send one command and wait until the probe has carried it out."""
        assert self.proc.stdin is not None
        count = lambda: sum(1 for r in self.records() if r.get("done") == op)  # noqa: E731
        n = count()
        self.proc.stdin.write(json.dumps({"op": op, **kw}) + "\n")
        self.proc.stdin.flush()
        if not self.wait(lambda: count() > n, timeout):
            pytest.fail(f"probe did not answer {op}:\n{self.output()}")

    def close(self) -> int:
        if self.proc.stdin is not None and not self.proc.stdin.closed:
            self.proc.stdin.close()
        with suppress(subprocess.TimeoutExpired):
            self.proc.wait(10)
        return self.stop()
