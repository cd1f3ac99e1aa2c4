"""Behaviours: small explicit state machines from an Observation to a Command.

``BEHAVIORS`` maps the names users type to factories; ``make_behavior(name, **params)``
builds one with parameter overrides (unknown names or parameters raise MarkerServoError).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from markerservo.behaviors.base import Behavior, Contract, Goal, Transition, select_target
from markerservo.behaviors.chase import ChaseBehavior, ChaseBehaviorParams
from markerservo.behaviors.overhead_nav import OverheadNav, OverheadNavParams
from markerservo.behaviors.pick_and_follow import PickAndFollow, PickAndFollowParams
from markerservo.behaviors.search_and_stop import SearchAndStop, SearchAndStopParams
from markerservo.errors import MarkerServoError

BehaviorFactory = Callable[..., Behavior[Any]]

BEHAVIORS: dict[str, BehaviorFactory] = {
    "search-and-stop": SearchAndStop,
    "chase": ChaseBehavior,
    "pick-and-follow": PickAndFollow,
    "overhead-nav": OverheadNav,
}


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
