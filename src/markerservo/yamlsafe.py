"""YAML for files a user hands us: libyaml's speed, ``safe_load``'s types, no aliases.

No scene or params file needs an alias, and expanding them is how a 1 kB "billion laughs"
file turns into gigabytes and minutes. Python's own parser takes seconds per megabyte,
libyaml a tenth of that, so the document is composed by libyaml when it is there.
"""

from __future__ import annotations

from typing import Any

import yaml

_Loader: type[yaml.SafeLoader] = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class AliasError(yaml.YAMLError):
    """The document uses an alias (``*name``); the message says where."""


def load_no_aliases(text: str, what: str) -> Any:
    """``yaml.safe_load(text)``, but an alias raises ``AliasError`` naming its line and
    anchor (``what``: "scene files", for the message). Other bad YAML raises
    ``yaml.YAMLError``, a value Python cannot hold too (an integer of more than 4300 digits,
    a 31st of February)."""
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        if _has_shared_node(node):  # an alias is the same node object met twice
            raise _first_alias(text, what)
        try:
            return loader.construct_document(node)
        except (ValueError, KeyError, AttributeError, TypeError, OverflowError) as exc:
            # what PyYAML's constructors raise for a tagged value they cannot read
            # ("!!bool x", "!!timestamp foo", a 5000-digit integer, a 31st of February)
            why = str(exc).split(";")[0]  # not Python's advice on its own limits
            raise yaml.constructor.ConstructorError(
                None, None, f"cannot read a value ({type(exc).__name__}: {why})", node.start_mark
            ) from None
    finally:
        loader.dispose()


def _has_shared_node(root: yaml.Node) -> bool:
    seen: set[int] = set()
    stack = [root]
    while stack:  # iterative: a deep document must not meet the recursion limit here
        node = stack.pop()
        if id(node) in seen:
            return True
        seen.add(id(node))
        if isinstance(node, yaml.SequenceNode):
            stack.extend(node.value)
        elif isinstance(node, yaml.MappingNode):
            for key, value in node.value:
                stack += [key, value]
    return False


def _first_alias(text: str, what: str) -> AliasError:
    for event in yaml.parse(text, Loader=_Loader):
        if isinstance(event, yaml.AliasEvent):
            line = "" if event.start_mark is None else f"line {event.start_mark.line + 1}: "
            return AliasError(
                f"{line}YAML aliases (*{event.anchor}) are not allowed in {what}; "
                "write the values out"
            )
    return AliasError(f"YAML aliases are not allowed in {what}; write the values out")
