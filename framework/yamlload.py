"""YAML for scenario files: only the standard tags, a bounded size, every problem a ScenarioError.

- Tags: the YAML core schema only (``!!null``, ``!!bool``, ``!!int``, ``!!float``, ``!!str``, ``!!seq``,
  ``!!map`` and the merge key ``<<``). Dates stay strings. ``!foo``, ``!!python/...``, ``!!binary``,
  ``!!set`` and the like are refused, as is a value its tag cannot read (``!!int zz``, ``!!bool 0``).
- Mapping keys are plain scalars (no ``? [1, 2]``), each once per mapping.
- Merge keys are expanded within the same budget.
- Size: at most ``MAX_NODES`` nodes after aliases are expanded (an alias bomb stops there), nesting at
  most ``MAX_DEPTH`` levels, documents of at most ``MAX_BYTES``.

:func:`load_yaml` also returns the 1-based line of every key path, for messages.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import yaml

from .core import ScenarioError

MAX_NODES = 100_000
MAX_DEPTH = 64
MAX_BYTES = 10 << 20

_T = "tag:yaml.org,2002:"
SCALAR_TAGS = {_T + t for t in ("null", "bool", "int", "float", "str")}
SHOWN_TAGS = "!!null, !!bool, !!int, !!float, !!str, !!seq, !!map"


if TYPE_CHECKING:  # a base class chosen at run time is invisible to mypy; both have SafeLoader's interface
    _SafeLoader = yaml.SafeLoader
else:
    _SafeLoader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class _Loader(_SafeLoader):  # libyaml where PyYAML has it: 30x faster
    """SafeLoader without the implicit timestamp (a date stays a string, as JSON has no dates)."""


_Loader.yaml_implicit_resolvers = {
    first: [(tag, rx) for tag, rx in resolvers if tag != _T + "timestamp"]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}


def _where(source: str, node) -> str:
    return f"{source}:{node.start_mark.line + 1}" if node is not None and node.start_mark else source


def _path_text(path: tuple) -> str:
    return ".".join(str(p) for p in path) if path else "(top level)"


def _tag(tag: str) -> str:
    return "!!" + tag[len(_T) :] if tag.startswith(_T) else tag


def _compose(text: str, source: str):
    if len(text) > MAX_BYTES:
        raise ScenarioError(f"{source}: {len(text)} characters; a scenario holds at most {MAX_BYTES}")
    try:
        return yaml.compose(text, Loader=_Loader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{source}:{mark.line + 1}" if mark else source
        raise ScenarioError(f"{where}: not valid YAML: {getattr(exc, 'problem', None) or exc}") from None
    except RecursionError:
        raise ScenarioError(f"{source}: nested too deeply (at most {MAX_DEPTH} levels)") from None


class _Builder:
    """Constructs plain data from composed nodes, counting every node an alias expands to."""

    def __init__(self, source: str):
        self.source = source
        self.loader = _Loader("")
        self.nodes = 0
        self.lines: dict[tuple, int] = {}
        self.values: dict[int, Any] = {}  # scalars by node: an alias to a scalar is read once

    def fail(self, node, path: tuple, what: str) -> ScenarioError:
        return ScenarioError(f"{_where(self.source, node)}: {_path_text(path)}: {what}")

    def scalar(self, node, path: tuple) -> Any:
        if node.tag not in SCALAR_TAGS:
            raise self.fail(
                node,
                path,
                f"the tag {_tag(node.tag)} is not allowed; a scenario uses only the standard tags {SHOWN_TAGS}",
            )
        try:
            return self.loader.construct_object(node, deep=True)
        except (yaml.YAMLError, ValueError, KeyError, TypeError, OverflowError):
            raise self.fail(node, path, f"{node.value!r} is not a valid {_tag(node.tag)}") from None

    def build(self, node, path: tuple = (), depth: int = 0) -> Any:
        self.nodes += 1
        if self.nodes > MAX_NODES:
            raise self.fail(
                node,
                path,
                f"the document expands to more than {MAX_NODES} nodes (aliases included); a scenario is far smaller",
            )
        if depth > MAX_DEPTH:
            raise self.fail(node, path, f"nested deeper than {MAX_DEPTH} levels")
        self.lines.setdefault(path, node.start_mark.line + 1)
        if isinstance(node, yaml.ScalarNode):
            if id(node) not in self.values:
                self.values[id(node)] = self.scalar(node, path)
            return self.values[id(node)]
        if isinstance(node, yaml.SequenceNode):
            if node.tag != _T + "seq":
                raise self.fail(node, path, f"the tag {_tag(node.tag)} is not allowed on a list")
            return [self.build(v, (*path, i), depth + 1) for i, v in enumerate(node.value)]
        if node.tag != _T + "map":
            raise self.fail(node, path, f"the tag {_tag(node.tag)} is not allowed on a mapping")
        return self.mapping(node, path, depth)

    def mapping(self, node, path: tuple, depth: int) -> dict:
        merged: dict = {}
        own: dict = {}
        seen: dict = {}
        for knode, vnode in node.value:
            if knode.tag == _T + "merge":  # <<: *base, or <<: [*a, *b] (earlier ones win)
                sources = vnode.value if isinstance(vnode, yaml.SequenceNode) else [vnode]
                for src in sources:
                    if not isinstance(src, yaml.MappingNode):
                        raise self.fail(src, path, "a merge key (<<) takes a mapping or a list of mappings")
                    for k, v in self.build(src, path, depth + 1).items():
                        merged.setdefault(k, v)
                continue
            if not isinstance(knode, yaml.ScalarNode):
                raise self.fail(knode, path, "a mapping key must be a plain value (a name), not a list or mapping")
            key = self.scalar(knode, path)
            if key in seen:
                raise self.fail(knode, path, f"the key {key!r} appears twice (also on line {seen[key]})")
            seen[key] = knode.start_mark.line + 1
            key_path = (*path, key)  # named: mypy 2's native parser takes x[(*a, b)] for 3.11 syntax
            own[key] = self.build(vnode, key_path, depth + 1)
            self.lines[key_path] = knode.start_mark.line + 1
        return {**merged, **own} if merged else own


def load_yaml(text: str, source: str = "<string>") -> tuple[Any, dict[tuple, int]]:
    """Parse YAML; return the data and a map from key paths to 1-based line numbers."""
    node = _compose(text, source)
    if node is None:
        return {}, {}
    builder = _Builder(source)
    try:
        data = builder.build(node)
    except RecursionError:
        raise ScenarioError(f"{source}: nested too deeply (at most {MAX_DEPTH} levels)") from None
    return data, builder.lines


def load_value(text: str, source: str) -> Any:
    """One value (of a ``--set``): the same rules as a file."""
    data, _ = load_yaml(text, source)
    return data
