"""ROS 1 node parameters: private ``~name`` parameters read into the ROS 2 shell's dataclasses.

The names are the ROS 2 parameter names (``ServoConfig``, ``DetectorConfig``, the sim's),
set the ROS 1 way: ``_name:=value`` on the command line (rospy puts it on the parameter
server as ``~name``, YAML-typed), ``rosparam set /markerservo_servo/name value``, or a
``--params-file`` YAML (the node's private namespace as ``rosparam load`` takes it: a plain
mapping, ``behavior_params:`` nested). Every other ``name:=value`` is a remapping that
rospy applies (``cmd_vel:=/mobile_base/cmd_vel``, ``__ns:=/robot1``, ``__name:=servo2``).
Values are type-checked with ``markerservo.ros.params.from_mapping`` (pure, no rclpy).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

import yaml

from markerservo.errors import MarkerServoError
from markerservo.ros.params import from_mapping
from markerservo.yamlsafe import AliasError, load_no_aliases

C = TypeVar("C")


def check_args(argv: Sequence[str]) -> list[str]:
    """The ROS 1 arguments (``name:=value``); anything else is a one-line error, since
    rospy would silently ignore it and the node would run with defaults."""
    out = []
    for a in argv:
        if ":=" not in a or a.startswith(":=") or a.startswith("-"):
            raise MarkerServoError(
                f"unexpected argument {a!r}; ROS 1 arguments are NAME:=VALUE: a private "
                "parameter _marker_size:=0.1, a remapping cmd_vel:=/robot/cmd_vel, or "
                "__ns:=/robot1 (see --help)"
            )
        out.append(a)
    return out


def load_params_file(path: str | Path) -> dict[str, Any]:
    """A YAML mapping of the node's private parameters (``rosparam load`` layout)."""
    p = Path(path)
    try:
        doc = load_no_aliases(p.read_text(encoding="utf-8-sig"), "params files")
    except FileNotFoundError as exc:
        raise MarkerServoError(f"params file {p} does not exist") from exc
    except AliasError as exc:
        raise MarkerServoError(f"params file {p}: {exc}") from None
    except (yaml.YAMLError, ValueError) as exc:
        why = " ".join(str(exc).split())
        raise MarkerServoError(f"params file {p} is not valid YAML: {why}") from None
    if doc is None:
        return {}
    if not isinstance(doc, dict):
        raise MarkerServoError(f"params file {p} must be a mapping of parameter names to values")
    return {str(k): v for k, v in doc.items()}


def split(
    values: Mapping[str, Any], classes: Sequence[type[Any]], nested: Sequence[str] = ()
) -> tuple[list[Any], dict[str, dict[str, Any]], list[str]]:
    """(one instance per dataclass, the nested dicts by prefix, unknown names).

    ``values`` is the node's private namespace (``rospy.get_param('~')``); each field of each
    class takes its value from there, type-checked; ``nested`` names (``behavior_params``)
    come back as dicts for the caller to check."""
    known: set[str] = set()
    out = []
    for cls in classes:
        names = {f.name for f in dataclasses.fields(cls)}
        known |= names
        out.append(from_mapping(cls, {k: v for k, v in values.items() if k in names}))
    groups: dict[str, dict[str, Any]] = {}
    for prefix in nested:
        sub = values.get(prefix, {})
        if not isinstance(sub, dict):
            raise MarkerServoError(f"~{prefix} must be a mapping, got {sub!r}")
        groups[prefix] = dict(sub)
    unknown = sorted(set(values) - known - set(nested))
    return out, groups, unknown


def effective(cfg: Any) -> dict[str, Any]:
    """A config dataclass as parameter-server values (tuples as lists), for ``rosparam get``."""
    return {
        f.name: list(v) if isinstance(v := getattr(cfg, f.name), tuple) else v
        for f in dataclasses.fields(cfg)
    }
