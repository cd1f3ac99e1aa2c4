"""The exit codes of every ``markerservo`` command (README, "Exit codes")."""

from __future__ import annotations

import enum


class ExitCode(enum.IntEnum):
    OK = 0  # done; also a ROS node stopped by Ctrl-C or SIGTERM, which is how a node ends
    ERROR = 1  # bad input or a failure it names in one "error:" line
    USAGE = 2  # a wrong command line (unknown option, missing argument, value out of range)
    NOT_REACHED = 3  # it ran, but the goal was not reached: a sim run without success, no path
    INTERRUPTED = 130  # Ctrl-C, SIGTERM or SIGHUP: whatever was written is complete
