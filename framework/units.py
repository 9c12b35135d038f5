"""Units as CF/UDUNITS-2 strings, parsed and converted by cf-units (the UDUNITS-2 library CF tools use).

A port declares its units the CF way: ``"m s-1"``, ``"kg m-3"``, ``"hPa"``, ``"degC"``, ``"1"`` for
dimensionless (``""`` and ``"-"`` are read as ``"1"``). Two units convert when UDUNITS-2 says they are
convertible; the conversion is linear, ``value_dst = value_src * scale + offset`` (an offset only between
temperatures on different zeros, e.g. ``K`` -> ``degC``). Units of a reference time (``"seconds since
..."``) are known but never converted on an edge.
"""

from __future__ import annotations

import functools

import numpy as np
from cf_units import Unit


class UnitError(ValueError):
    pass


def _text(units: str) -> str:
    text = units.strip()
    return "1" if text in ("", "-") else text


@functools.cache
def parse(units: str) -> Unit:
    """The cf_units.Unit of a unit string; raises UnitError when UDUNITS-2 cannot read it."""
    try:
        unit = Unit(_text(units))
    except ValueError as exc:
        raise UnitError(f"unknown unit {units!r}: {exc}") from None
    if unit.is_unknown() or unit.is_no_unit():
        raise UnitError(f"unknown unit {units!r}")
    return unit


def is_known(units: str) -> bool:
    try:
        parse(units)
    except UnitError:
        return False
    return True


@functools.cache
def conversion(src: str, dst: str) -> tuple[float, float] | None:
    """(scale, offset) with ``value_dst = value_src * scale + offset``, or None if not convertible."""
    if _text(src) == _text(dst):
        return 1.0, 0.0
    try:
        a, b = parse(src), parse(dst)
    except UnitError:
        return None
    if a.is_time_reference() or b.is_time_reference() or not a.is_convertible(b):
        return None
    zero, one = a.convert(np.array([0.0, 1.0]), b)
    return float(one - zero), float(zero)
