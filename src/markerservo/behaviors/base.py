"""What every behaviour is: a small explicit state machine, observation in, command out.

A behaviour never sleeps, never reads a clock (time is ``Observation.t``) and never applies
robot limits: the runner passes its command through ``markerservo.control.limits.Limiter``.
Each state change is recorded as a ``Transition`` for the run's events.jsonl.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from abc import ABC, abstractmethod
from typing import Any, ClassVar, Generic, NamedTuple, TypeVar

import numpy as np

from markerservo.errors import MarkerServoError
from markerservo.messages import Command, MarkerObservation, Observation

P = TypeVar("P")
NAN = math.nan


class Transition(NamedTuple):
    """A state change at time ``t`` (s) and why it happened; unpacks as (t, from, to, why)."""

    t: float
    from_state: str
    to_state: str
    why: str

    def to_dict(self) -> dict[str, Any]:
        return {"t": self.t, "from": self.from_state, "to": self.to_state, "why": self.why}


def usable(marker: MarkerObservation) -> bool:
    """A marker whose robot-frame pose is finite (a NaN pose is treated as not seen)."""
    T = np.asarray(marker.T_base_marker)
    return T.shape == (4, 4) and bool(np.all(np.isfinite(T)))


def select_target(
    obs: Observation,
    target_id: int | None = None,
    allowed_ids: typing.Collection[int] | None = None,
) -> MarkerObservation | None:
    """The marker to servo on: the one with ``target_id``, or else the nearest (optionally
    among ``allowed_ids``). Markers with a non-finite pose are ignored."""
    cands = [m for m in obs.markers if usable(m)]
    if target_id is not None:
        cands = [m for m in cands if m.id == target_id]
    elif allowed_ids is not None:
        cands = [m for m in cands if m.id in allowed_ids]
    return min(cands, key=lambda m: m.distance) if cands else None


def _coerce(name: str, value: Any, default: Any, hint: Any) -> Any:
    """Turn CLI-ish values ('0.3', 1, 'true', 'none') into the type of the field."""
    try:
        if isinstance(value, str) and value.strip().lower() in ("none", "null", ""):
            args = typing.get_args(hint)
            if type(None) in args or default is None:
                return None
        tuple_hint = any(typing.get_origin(a) is tuple for a in (hint, *typing.get_args(hint)))
        if (isinstance(default, tuple) or tuple_hint) and not isinstance(value, tuple):
            if isinstance(value, str):
                value = [v for v in value.replace(";", ",").split(",") if v.strip()]
            elem = type(default[0]) if isinstance(default, tuple) and default else float
            return tuple(elem(v) for v in value)
        if isinstance(default, bool) or hint is bool:
            if isinstance(value, str):
                low = value.strip().lower()
                if low not in ("true", "false", "1", "0", "yes", "no"):
                    raise ValueError(value)
                return low in ("true", "1", "yes")
            return bool(value)
        if isinstance(default, float) or hint is float:
            out = float(value)
            if math.isnan(out):
                raise ValueError(value)
            return out
        is_int = isinstance(default, int) or hint is int or int in typing.get_args(hint)
        if is_int and not isinstance(value, bool):
            if isinstance(value, float) and not value.is_integer():
                raise ValueError(value)
            return int(value)
    except (TypeError, ValueError) as exc:
        raise MarkerServoError(f"parameter {name}: cannot use {value!r}") from exc
    return value


def build_params(cls: type[P], params: P | None, overrides: dict[str, Any], owner: str) -> P:
    """``params`` (or the defaults) with ``overrides`` applied; unknown names are an error."""
    base = params if params is not None else cls()
    if not overrides:
        return base
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(overrides) - set(fields))
    if unknown:
        raise MarkerServoError(
            f"behaviour {owner!r} has no parameter(s) {', '.join(unknown)}; "
            f"valid: {', '.join(sorted(fields))}"
        )
    hints = typing.get_type_hints(cls)
    values = {
        k: _coerce(k, v, getattr(base, k), hints.get(k, types.NoneType))
        for k, v in overrides.items()
    }
    return dataclasses.replace(base, **values)  # type: ignore[type-var]


class Behavior(ABC, Generic[P]):
    """Base class of the behaviours (contract used by the sim runner and the ROS node).

    ``state`` is the current state name in upper case; ``done`` / ``success`` / ``reason``
    tell how it ended (``reason`` also says why it FAILED); ``transitions`` lists every state
    change and ``pop_events()`` returns those not yet collected.
    """

    name: ClassVar[str] = "behavior"
    params_type: ClassVar[type[Any]]
    initial_state: ClassVar[str] = "IDLE"

    def __init__(self, params: P | None = None, **overrides: Any) -> None:
        self.params: P = build_params(self.params_type, params, overrides, self.name)
        self.reset()

    def reset(self) -> None:
        self.state = self.initial_state
        self.done = False
        self.success = False
        self.reason = ""
        self.transitions: list[Transition] = []
        self._popped = 0
        self._t: float = NAN  # time of the last step
        self._t_entered: float = NAN  # time the current state was entered
        self._last_image_t: float = NAN
        self._last_cmd = Command.stop()
        self._telemetry: dict[str, float] = {
            "distance_error_m": NAN,
            "heading_error_rad": NAN,
            "target_id": NAN,
        }

    # -- contract ---------------------------------------------------------------------------
    def step(self, obs: Observation) -> Command:
        if not math.isfinite(obs.t):
            raise MarkerServoError(f"observation time must be finite, got {obs.t}")
        if math.isnan(self._t_entered):
            self._t_entered = obs.t
        self._t = obs.t
        if obs.image_seen:
            self._last_image_t = obs.t
        cmd = Command.stop() if self.done else self._step(obs)
        if not cmd.is_finite():  # a law bug must never reach a robot
            cmd = Command.stop(cmd.gripper)
        self._last_cmd = cmd
        return cmd

    def telemetry(self) -> dict[str, float]:
        return dict(self._telemetry)

    def pop_events(self) -> list[Transition]:
        new = self.transitions[self._popped :]
        self._popped = len(self.transitions)
        return new

    @abstractmethod
    def _step(self, obs: Observation) -> Command: ...

    # -- helpers for subclasses -------------------------------------------------------------
    @property
    def time_in_state(self) -> float:
        return self._t - self._t_entered

    def _go(self, to: str, why: str) -> None:
        if to == self.state:
            return
        self.transitions.append(Transition(self._t, self.state, to, why))
        self.state = to
        self._t_entered = self._t

    def _finish(self, success: bool, to: str, why: str) -> None:
        self._go(to, why)
        self.done = True
        self.success = success
        self.reason = why

    def _no_image(self, max_stale_time: float) -> Command:
        """No new frame this step: keep the state and repeat the last velocity while it is
        fresh (the camera is slower than the control loop); stop once it is stale."""
        if self._t - self._last_image_t <= max_stale_time:
            return dataclasses.replace(self._last_cmd, gripper=None)
        return Command.stop()

    def _set_telemetry(
        self, distance_error: float, heading_error: float, target_id: float, **extra: float
    ) -> None:
        self._telemetry = {
            "distance_error_m": float(distance_error),
            "heading_error_rad": float(heading_error),
            "target_id": float(target_id),
            **{k: float(v) for k, v in extra.items()},
        }
