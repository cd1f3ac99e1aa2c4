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
from dataclasses import dataclass
from typing import Any, ClassVar, Generic, Literal, NamedTuple, TypeVar

import numpy as np
from numpy.typing import NDArray

from markerservo.camera import CameraModel
from markerservo.errors import MarkerServoError, ParameterError
from markerservo.messages import Command, MarkerObservation, Observation

P = TypeVar("P")
NAN = math.nan

CameraMount = Literal["onboard", "fixed"]
GoalKind = Literal["stand_off", "park", "handover", "stop_in_view", "none"]
# seed 000's stop band, the default tolerance a goal is judged and plotted against
SEED_DISTANCE_TOLERANCE_M = 0.05
SEED_HEADING_TOLERANCE_RAD = math.radians(10.0)


@dataclass(frozen=True)
class Contract:
    """What a behaviour needs from the shell that runs it, declared once on its class.

    ``camera``: "onboard" (a camera on the robot; marker poses arrive in base_link) or
    "fixed" (a camera in the world, e.g. overhead: the shell calls ``set_camera`` with its
    calibration and extrinsics once, and marker poses in base_link mean nothing).
    ``needs_image``: the shell puts the frame into ``Observation.image``.
    ``goal_states``: states in which the behaviour holds its goal (a run that stays in one
    for its settle time ends there).
    """

    camera: CameraMount = "onboard"
    needs_image: bool = False
    goal_states: frozenset[str] = frozenset({"STOPPED", "DONE"})


@dataclass(frozen=True)
class Goal:
    """What the behaviour is trying to achieve, in world terms, for a judge that knows the
    truth (the simulator): stand off ``distance`` in front of marker ``marker_id`` (chase),
    park on marker ``marker_id`` (overhead-nav), hand a box over (pick-and-follow), stand
    still while a marker (``marker_id``, None: any) is in view and turn while none is
    (search-and-stop), or nothing to judge. The tolerances are the goal's band (also drawn
    on errors.png)."""

    kind: GoalKind = "none"
    marker_id: int | None = None
    distance: float = 0.0
    distance_tolerance: float = SEED_DISTANCE_TOLERANCE_M
    heading_tolerance: float = SEED_HEADING_TOLERANCE_RAD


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
        raise ParameterError(f"parameter {name}: cannot use {value!r}") from exc
    return value


MAX_STALE_TIME_S = 1.0  # repeating a command longer than this without a frame is driving blind


def stop_and_look(time_in_state: float, rate: float, turn_s: float, look_s: float) -> float:
    """The yaw rate of a search that turns ``turn_s`` at ``rate`` then holds still
    ``look_s`` (0: turn all the time). Why: a camera turning at 0.5 rad/s smears a marker
    over ~5 px in a 20 ms exposure and it is never decoded; the frames taken while the
    robot holds still are sharp. Each turn must stay below the field of view (0.25 rad at
    the defaults, a quarter of the TurtleBot3's 62 deg) so that no bearing is skipped."""
    if look_s <= 0:
        return rate
    return rate if time_in_state % (turn_s + look_s) < turn_s else 0.0


def check_search(owner: str, rate: float, turn_s: float, look_s: float) -> None:
    """A search turns (non-zero finite rate) in steps smaller than a camera's view."""
    if not (math.isfinite(rate) and rate != 0):
        raise ParameterError(f"{owner}: search_w must be a non-zero finite rate (rad/s)")
    if not (math.isfinite(turn_s) and turn_s > 0 and math.isfinite(look_s) and look_s >= 0):
        raise ParameterError(f"{owner}: search_turn_s must be > 0 s and search_look_s >= 0 s")
    if abs(rate) * turn_s > math.radians(45.0):
        raise ParameterError(
            f"{owner}: one search step turns {math.degrees(abs(rate) * turn_s):.0f} deg "
            "(search_w * search_turn_s); keep it under 45 deg so no bearing is skipped"
        )


def check_common(owner: str, max_stale_time: float, *ids: int | None) -> None:
    """Checks every behaviour's parameters share: the stale-frame time and marker ids."""
    if not (math.isfinite(max_stale_time) and 0 <= max_stale_time <= MAX_STALE_TIME_S):
        raise ParameterError(
            f"{owner}: max_stale_time must be between 0 and {MAX_STALE_TIME_S:g} s (how long "
            f"the last command is repeated without a new frame), got {max_stale_time!r}"
        )
    for i in ids:
        if i is not None and not (isinstance(i, int) and i >= 0):
            raise ParameterError(f"{owner}: marker ids must be integers >= 0, got {i!r}")


def build_params(cls: type[P], params: P | None, overrides: dict[str, Any], owner: str) -> P:
    """``params`` (or the defaults) with ``overrides`` applied; unknown names are an error."""
    base = params if params is not None else cls()
    if not overrides:
        return base
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(overrides) - set(fields))
    if unknown:
        raise ParameterError(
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
    """Base class of the behaviours: what the simulator runner, the benchmarks and the ROS
    servo node (all through ``markerservo.loop.ServoLoop``) rely on, and nothing else.

    A subclass sets ``name``, ``params_type`` (a frozen dataclass of its parameters: the
    single source of their defaults), ``initial_state`` and, when it differs from the
    default, ``contract``; it implements ``_step`` and may override the hooks below
    (``set_camera``, ``goal``, ``target_seen``, ``draw_overlay``, ``artifacts``,
    ``planned_path``, ``run_metrics``), whose defaults do nothing.

    ``state`` is the current state name in upper case; ``done`` / ``success`` / ``reason``
    tell how it ended (``reason`` also says why it FAILED); ``transitions`` lists every state
    change and ``pop_events()`` returns those not yet collected. docs/behaviors.md has a
    complete user-written example.
    """

    name: ClassVar[str] = "behavior"
    params_type: ClassVar[type[Any]]
    initial_state: ClassVar[str] = "IDLE"
    contract: ClassVar[Contract] = Contract()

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

    # -- hooks (defaults: nothing to do) ------------------------------------------------------
    def set_camera(self, camera: CameraModel, T_world_cam: NDArray[Any] | None) -> None:
        """A fixed-camera behaviour's camera: calibration and pose in the world (None:
        unknown). Called once by the shell before the first step."""
        if self.contract.camera == "fixed":
            raise MarkerServoError(f"behaviour {self.name!r} must implement set_camera")

    def goal(self) -> Goal:
        """What success means in world terms (the simulator's judge uses it)."""
        return Goal()

    def target_seen(self, obs: Observation) -> bool:
        """Whether this step's observation shows what the behaviour is after (the
        detection-rate metrics, the ROS servo's lost-target watchdog): the marker named by
        its telemetry's ``target_id``, or any usable marker when it names none."""
        tid = self._telemetry.get("target_id", NAN)
        if math.isfinite(tid):
            return any(m.id == int(tid) and usable(m) for m in obs.markers)
        return any(usable(m) for m in obs.markers)

    def draw_overlay(self, image: NDArray[Any]) -> NDArray[Any]:
        """The camera frame with the behaviour's own drawing (the run video); unchanged."""
        return image

    def artifacts(self) -> dict[str, NDArray[np.uint8]]:
        """Extra images for the run directory, by file name (e.g. overhead-nav's map.png)."""
        return {}

    def planned_path(self) -> NDArray[np.float64] | None:
        """The first planned path as Nx2 world x, y (drawn on trajectory.png), if any."""
        return None

    def run_metrics(self) -> dict[str, Any]:
        """Extra numbers for metrics.json."""
        return {}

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
