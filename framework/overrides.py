"""``--set dotted.path=value`` overrides of a scenario document, before it is validated."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from .core import ScenarioError
from .text import suggest
from .yamlload import load_value


def parse_override(text: str) -> tuple[list[str], Any]:
    if "=" not in text:
        raise ScenarioError(f"--set {text!r}: expected dotted.path=value")
    path, _, raw = text.partition("=")
    try:
        value = load_value(raw, f"--set {text!r}") if raw.strip() else None
    except ScenarioError as exc:
        if "not valid YAML" not in exc.problems[0]:
            raise  # a refused tag, a bomb: never taken as text
        value = raw  # not YAML: the text itself (--set name=my run)
    keys = [k for k in path.strip().split(".") if k]
    if not keys:
        raise ScenarioError(f"--set {text!r}: empty path")
    return keys, value


def set_dotted(data: dict, keys: list[str], value: Any) -> None:
    """Set ``data[k0][k1]... = value``, creating mappings on the way; list items by index."""
    node = data
    for key in keys[:-1]:
        if isinstance(node, list):
            node = node[int(key)]
            continue
        if not isinstance(node.get(key), (dict, list)):
            node[key] = {}
        node = node[key]
    if isinstance(node, list):
        node[int(keys[-1])] = value
    else:
        node[keys[-1]] = value


def _new_component(data: dict, keys: list[str], text: str) -> str | None:
    """A --set that reaches into a component the scenario does not have (a misspelt name), unless it
    gives the new component's implementation (``components.NAME.impl=...`` or a whole mapping)."""
    comps = data.get("components")
    if (
        keys[0] != "components"
        or len(keys) < 3
        or not isinstance(comps, dict)
        or keys[1] in comps
        or keys[2] in ("impl", "kind")
    ):
        return None
    return f"--set {text!r}: there is no component {keys[1]!r} in the scenario{suggest(keys[1], comps, 'components')}"


def apply_overrides(data: dict, overrides: Sequence[str]) -> tuple[set[str], list[str]]:
    overridden: set[str] = set()
    problems: list[str] = []
    for text in overrides:
        try:
            keys, value = parse_override(text)
            unknown = _new_component(data, keys, text)
            if unknown:
                problems.append(unknown)
                continue
            set_dotted(data, keys, value)
            overridden.add(".".join(keys))
        except ScenarioError as exc:
            problems.extend(exc.problems)
        except (KeyError, IndexError, ValueError, TypeError, AttributeError):
            problems.append(f"--set {text!r}: the path does not exist in the scenario")
    return overridden, problems
