"""Lazy access to rospy (ROS 1 Noetic) from Debian's packages, without the rest of Debian.

Debian 12 ships rospy 1.15.15 and the message packages for its Python 3.11, the venv's
interpreter, in ``/usr/lib/python3/dist-packages``. That directory also holds Debian's
NumPy and OpenCV, which must not shadow the venv's, and ROS 1's ``sensor_msgs`` /
``std_msgs`` / ... have the same names as the ROS 2 wheels' in the venv. So the venv never
sees all of it: ``./run`` (``markerservo ros1 setup``) makes ``<venv>/ros1-noetic/``, a
directory of symlinks to just the ROS 1 packages below, and ``activate()`` puts it first on
``sys.path`` in a ROS 1 process only. ROS 1 and ROS 2 messages therefore never share a
process (a process that already imported ROS 2's ``sensor_msgs`` is refused, loudly).

Where rospy is already importable (a sourced ``/opt/ros/noetic/setup.bash``), it is used.
"""

from __future__ import annotations

import importlib
import os
import sys
from pathlib import Path
from types import ModuleType

from markerservo.errors import MarkerServoError

DEBIAN_PACKAGES = (
    "ros-core python3-rospy python3-sensor-msgs python3-geometry-msgs python3-std-msgs "
    "python3-nav-msgs python3-cv-bridge python3-rosbag"
)
APT_COMMAND = f"sudo apt-get install -y --no-install-recommends {DEBIAN_PACKAGES}"
INSTALL_HINT = f"install Debian's ROS 1 packages: {APT_COMMAND} (then ./run sets up the venv)"

DIST_PACKAGES = Path(os.environ.get("MARKERSERVO_ROS1_DIST", "/usr/lib/python3/dist-packages"))
# What rospy and the nodes import, and nothing else (no numpy, cv2, yaml: the venv's stay).
# netifaces is optional for rosgraph (network interfaces); it is a C module built for 3.11.
MODULES = (
    "rospy", "rosgraph", "roslib", "rospkg", "catkin", "genpy", "genmsg", "roscpp", "rosgraph_msgs",
    "std_msgs", "sensor_msgs", "geometry_msgs", "nav_msgs", "actionlib_msgs",
)  # fmt: skip
OPTIONAL = ("netifaces.cpython-311-x86_64-linux-gnu.so",)
# Message packages of the same name exist as ROS 2 wheels in the venv.
SHARED_NAMES = ("std_msgs", "sensor_msgs", "geometry_msgs", "nav_msgs", "rosgraph_msgs", "actionlib_msgs")


def link_dir() -> Path:
    """Where ``markerservo ros1 setup`` puts the symlinks (inside the environment)."""
    return Path(os.environ.get("MARKERSERVO_ROS1_LINKS", Path(sys.prefix) / "ros1-noetic"))


def debian_missing() -> list[str]:
    """The ROS 1 Python packages absent from Debian's dist-packages (empty: all there)."""
    return [m for m in MODULES if not (DIST_PACKAGES / m / "__init__.py").is_file()]


def missing_error(detail: str = "") -> MarkerServoError:
    extra = f" ({detail})" if detail else ""
    return MarkerServoError(f"ROS 1 (rospy) is not available{extra}; {INSTALL_HINT}")


def setup(dest: Path | None = None) -> Path:
    """Create or refresh the symlink directory; MarkerServoError when Debian's are missing."""
    if missing := debian_missing():
        raise missing_error(f"{', '.join(missing)} not in {DIST_PACKAGES}")
    out = link_dir() if dest is None else dest
    out.mkdir(parents=True, exist_ok=True)
    for name in (*MODULES, *OPTIONAL):
        src, link = DIST_PACKAGES / name, out / name
        if not src.exists():
            continue
        if link.is_symlink() and Path(os.readlink(link)) == src:
            continue
        if link.is_symlink() or link.exists():
            link.unlink()
        link.symlink_to(src)
    return out


def _ready(path: Path) -> bool:
    return all((path / m).is_dir() for m in MODULES)


def activate() -> None:
    """Make rospy and the ROS 1 messages importable in this process, or raise the hint."""
    for name in SHARED_NAMES:
        mod = sys.modules.get(name)
        if mod is not None and "site-packages" in str(getattr(mod, "__file__", "")):
            raise MarkerServoError(
                f"this process already imported ROS 2's {name} (from the venv's wheels); ROS 1 "
                "and ROS 2 messages cannot share a process: run the ROS 1 node in its own"
            )
    links = link_dir()
    if str(links) in sys.path or _rospy_on_path():
        return
    if not _ready(links):
        try:
            setup(links)
        except OSError as exc:  # a read-only environment: say how to make it
            raise missing_error(f"cannot create {links}: {exc}") from exc
    sys.path.insert(0, str(links))
    importlib.invalidate_caches()


def _rospy_on_path() -> bool:
    """rospy already importable, not through our links (e.g. /opt/ros/noetic is sourced)."""
    ours = {link_dir(), DIST_PACKAGES}
    return any(
        p and "site-packages" not in p and Path(p) not in ours
        and (Path(p) / "rospy" / "__init__.py").is_file()
        for p in sys.path
    )  # fmt: skip


def require_rospy() -> ModuleType:
    """Activate and import rospy, or raise MarkerServoError naming the apt command."""
    activate()
    try:
        return importlib.import_module("rospy")
    except ImportError as exc:
        raise missing_error(str(exc)) from exc
