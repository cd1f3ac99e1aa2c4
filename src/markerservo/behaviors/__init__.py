"""Behaviours: small explicit state machines from an Observation to a Command.

``BEHAVIORS`` maps the names users type to factories; ``make_behavior(name, **params)``
builds one with parameter overrides (unknown names or parameters raise MarkerServoError).

A behaviour's module is imported when it is first asked for: a chase run does not pay for
overhead-nav's planner (SciPy's image tools), nor ``markerservo --help`` for any of them.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from importlib import import_module
from typing import TYPE_CHECKING, Any

from markerservo.behaviors.base import Behavior, Contract, Goal, Transition, select_target
from markerservo.errors import MarkerServoError

if TYPE_CHECKING:
    from markerservo.behaviors.chase import ChaseBehavior, ChaseBehaviorParams
    from markerservo.behaviors.overhead_nav import OverheadNav, OverheadNavParams
    from markerservo.behaviors.pick_and_follow import PickAndFollow, PickAndFollowParams
    from markerservo.behaviors.search_and_stop import SearchAndStop, SearchAndStopParams

BehaviorFactory = Callable[..., Behavior[Any]]

# registry name -> (module, class); the class's ``params_type`` is its parameters
_WHERE: dict[str, tuple[str, str]] = {
    "search-and-stop": ("search_and_stop", "SearchAndStop"),
    "chase": ("chase", "ChaseBehavior"),
    "pick-and-follow": ("pick_and_follow", "PickAndFollow"),
    "overhead-nav": ("overhead_nav", "OverheadNav"),
}
# the classes this package re-exports -> their module
_EXPORTS = {
    "SearchAndStop": "search_and_stop", "SearchAndStopParams": "search_and_stop",
    "ChaseBehavior": "chase", "ChaseBehaviorParams": "chase",
    "PickAndFollow": "pick_and_follow", "PickAndFollowParams": "pick_and_follow",
    "OverheadNav": "overhead_nav", "OverheadNavParams": "overhead_nav",
}  # fmt: skip


def _load(module: str, name: str) -> Any:
    return getattr(import_module(f"markerservo.behaviors.{module}"), name)


class _Registry(Mapping[str, BehaviorFactory]):
    """The behaviours by name, each imported on first access."""

    def __getitem__(self, key: str) -> BehaviorFactory:
        module, cls = _WHERE[key]
        factory: BehaviorFactory = _load(module, cls)
        return factory

    def __contains__(self, key: object) -> bool:
        return key in _WHERE  # without importing it

    def __iter__(self) -> Iterator[str]:
        return iter(_WHERE)

    def __len__(self) -> int:
        return len(_WHERE)


BEHAVIORS: Mapping[str, BehaviorFactory] = _Registry()


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return _load(_EXPORTS[name], name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def make_behavior(name: str, **params: Any) -> Behavior[Any]:
    """A fresh behaviour by registry name ('chase', 'search_and_stop' and case are accepted)."""
    key = name.strip().lower().replace("_", "-")
    if key not in BEHAVIORS:
        raise MarkerServoError(
            f"unknown behaviour {name!r}; choose one of {', '.join(sorted(BEHAVIORS))}"
        )
    return BEHAVIORS[key](**params)


__all__ = [
    "BEHAVIORS",
    "Behavior",
    "BehaviorFactory",
    "ChaseBehavior",
    "ChaseBehaviorParams",
    "Contract",
    "Goal",
    "OverheadNav",
    "OverheadNavParams",
    "PickAndFollow",
    "PickAndFollowParams",
    "SearchAndStop",
    "SearchAndStopParams",
    "Transition",
    "make_behavior",
    "select_target",
]
