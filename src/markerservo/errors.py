"""The exception types a user can cause.

Every one is a ``MarkerServoError``: the CLI (and ``except MarkerServoError``) handles
them all alike, one line saying what was wrong. The subclasses say which kind of thing
failed, so code can decide on the type (and a ``PlanningError``'s ``failure``) instead
of on the words of the message.
"""

from __future__ import annotations

import enum
from pathlib import Path


class MarkerServoError(Exception):
    """Something the user can fix: a bad file, an unknown name, a malformed input.

    The message says what was wrong and what to do; the CLI prints it in one line.
    """


class CameraFileError(MarkerServoError):
    """A calibration file, or the calibration it holds, is unusable (unreadable, unknown
    format, malformed K or distortion). ``path`` is the file the message names (None when
    the message names none yet)."""

    def __init__(self, message: str, path: Path | None = None) -> None:
        super().__init__(message)
        self.path = path

    def __reduce__(self) -> tuple[type, tuple[str, Path | None]]:
        return type(self), (str(self), self.path)


class SceneError(MarkerServoError):
    """A simulator scene (YAML file or a scene built in code) is wrong. ``source`` is the
    scene the message starts with (None when it does not name one)."""

    def __init__(self, message: str, source: str | None = None) -> None:
        super().__init__(message)
        self.source = source

    def __reduce__(self) -> tuple[type, tuple[str, str | None]]:
        return type(self), (str(self), self.source)


class ParameterError(MarkerServoError):
    """A behaviour parameter is unknown or has a value of the wrong kind.

    When the message is about one parameter's value, ``name`` is that parameter, ``need``
    what it must be ("must be a number > 0 (m/s)") and ``example`` a value it takes
    ("0.22", "" when there is none): the CLI words its line with them as ``-p NAME=...``.
    """

    def __init__(
        self, message: str, name: str | None = None, need: str = "", example: str = ""
    ) -> None:
        super().__init__(message)
        self.name = name
        self.need = need
        self.example = example

    def __reduce__(self) -> tuple[type, tuple[str, str | None, str, str]]:
        return type(self), (str(self), self.name, self.need, self.example)


class DetectionError(MarkerServoError):
    """Marker detection cannot run: an unknown dictionary, id or back end, a bad image."""


class GeometryError(MarkerServoError):
    """Degenerate geometry: corners with no pose, a transform with no rotation, a camera
    not above the floor, a pixel that does not see the floor."""


class PlanFailure(enum.Enum):
    """Why no path was planned (``PlanResult.failure``, ``PlanningError.failure``; the
    value is what ``waypoints.json`` stores)."""

    ROBOT_NOT_SEEN = "robot_not_seen"  # the robot's marker is not in the frame
    TARGET_NOT_SEEN = "target_not_seen"  # the target's marker is not in the frame
    NO_FLOOR = "no_floor"  # no ground plane: no extrinsics, no floor marker, floor not seen
    START_OFF_MAP = "start_off_map"  # the robot is outside the grid
    GOAL_OFF_MAP = "goal_off_map"  # the target is outside the grid or the area seen
    GOAL_BLOCKED = "goal_blocked"  # the target is inside an obstacle or its inflated zone
    NO_PATH = "no_path"  # obstacles separate the robot from the target


class PlanningError(MarkerServoError):
    """No plan: ``failure`` says why (the message says it in words)."""

    def __init__(self, message: str, failure: PlanFailure) -> None:
        super().__init__(message)
        self.failure = failure

    def __reduce__(self) -> tuple[type, tuple[str, PlanFailure]]:
        return type(self), (str(self), self.failure)


class OutputError(MarkerServoError):
    """An output could not be written: no space left on the device, no permission, a
    read-only disk. The message names the file, what was kept and what to do."""


class Interrupted(KeyboardInterrupt):
    """A run stopped by a signal other than Ctrl-C (the CLI turns SIGTERM and SIGHUP into
    this): it ends like Ctrl-C, with a complete run directory."""

    def __init__(self, signal_name: str) -> None:
        super().__init__(signal_name)
        self.signal_name = signal_name
