"""``python -m markerservo``: the same entry point as the ``markerservo`` command."""

from __future__ import annotations

import sys

from markerservo.cli import main

if __name__ == "__main__":
    sys.exit(main())
