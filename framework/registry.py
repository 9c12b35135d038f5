"""Implementations by (kind, name), found through the entry-point group ``kegon.components``.

A separate package adds an implementation by declaring, in its own pyproject.toml::

    [project.entry-points."kegon.components"]
    "cloud.my-solver" = "my_package.module:MyCloud"

Tests and notebooks may also call :func:`register` directly. The kind ``"*"`` is for implementations
that serve any kind (the FMU wrapper, the replay of a recorded run).
"""

from __future__ import annotations

from importlib.metadata import EntryPoint, entry_points

from .core import Component, ScenarioError
from .text import suggest

GROUP = "kegon.components"
_registered: dict[tuple[str, str], type[Component]] = {}
_entry_points: dict[tuple[str, str], EntryPoint] | None = None


def register(cls: type[Component], kind: str | None = None, impl: str | None = None) -> type[Component]:
    """Register ``cls`` under (kind, impl), defaulting to its class attributes. Usable as a decorator."""
    _registered[(kind or cls.kind, impl or cls.impl)] = cls
    return cls


def _discover() -> dict[tuple[str, str], EntryPoint]:
    global _entry_points
    if _entry_points is None:
        _entry_points = {}
        for ep in entry_points(group=GROUP):
            kind, _, impl = ep.name.partition(".")
            _entry_points[(kind, impl)] = ep
    return _entry_points


def available() -> dict[str, list[str]]:
    """kind -> sorted implementation names."""
    out: dict[str, set[str]] = {}
    for kind, impl in (*_discover(), *_registered):
        out.setdefault(kind, set()).add(impl)
    return {k: sorted(v) for k, v in sorted(out.items())}


def lookup(kind: str, impl: str) -> type[Component]:
    """The class for (kind, impl); generic ("*") implementations serve every kind."""
    for key in ((kind, impl), ("*", impl)):
        if key in _registered:
            return _registered[key]
        ep = _discover().get(key)
        if ep is not None:
            cls = ep.load()
            _registered[key] = cls
            return cls
    known = available()
    names = sorted(set(known.get(kind, [])) | set(known.get("*", [])))
    raise ScenarioError(f"unknown implementation {impl!r} for kind {kind!r}{suggest(impl, names, 'registered')}")
