"""The ``markerservo`` command's entry point (also ``python -m markerservo``).

It takes Ctrl-C, SIGTERM and SIGHUP (``markerservo.signals``) before OpenCV, NumPy and
the CLI are imported, so a signal in the first second neither prints a traceback from
inside an import nor kills the process before a run directory is complete.
"""

from __future__ import annotations

import sys


def main() -> int:
    from markerservo import signals  # light: the package imports its parts on first use

    signals.take()
    try:
        from markerservo.cli import main as cli_main

        code = cli_main()
    except KeyboardInterrupt:  # only once the signals are released, e.g. at the very end
        print("interrupted", file=sys.stderr)
        return 130
    # the command is done and said so: a Ctrl-C now would only kill the interpreter's
    # shutdown (exit status -2) and hide the command's own exit code
    signals.take()
    return code


if __name__ == "__main__":
    sys.exit(main())
