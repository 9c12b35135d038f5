"""Units as CF/UDUNITS-style strings, and the conversions kegon knows between them.

A unit string is a product of factors separated by spaces, each a symbol with an optional SI prefix and
an optional integer power: ``"m s-1"``, ``"kg m-3"``, ``"m2 s-1"``, ``"hPa"``, ``"1"``.
Two units convert when they have the same dimension; the factor comes from the prefixes and symbols.
Temperatures convert with an offset (``degC`` <-> ``K``) only when they stand alone.
"""

from __future__ import annotations

import functools
import re

# symbol -> (scale to SI, dimension exponents over (m, kg, s, K, mol))
_BASE: dict[str, tuple[float, tuple[int, ...]]] = {
    "m": (1.0, (1, 0, 0, 0, 0)),
    "g": (1e-3, (0, 1, 0, 0, 0)),
    "s": (1.0, (0, 0, 1, 0, 0)),
    "K": (1.0, (0, 0, 0, 1, 0)),
    "mol": (1.0, (0, 0, 0, 0, 1)),
    "Pa": (1.0, (-1, 1, -2, 0, 0)),
    "N": (1.0, (1, 1, -2, 0, 0)),
    "J": (1.0, (2, 1, -2, 0, 0)),
    "W": (1.0, (2, 1, -3, 0, 0)),
    "bar": (1e5, (-1, 1, -2, 0, 0)),
    "min": (60.0, (0, 0, 1, 0, 0)),
    "h": (3600.0, (0, 0, 1, 0, 0)),
    "l": (1e-3, (3, 0, 0, 0, 0)),
    "L": (1e-3, (3, 0, 0, 0, 0)),
    "degree": (3.141592653589793 / 180.0, (0, 0, 0, 0, 0)),
    "rad": (1.0, (0, 0, 0, 0, 0)),
    "1": (1.0, (0, 0, 0, 0, 0)),
    "%": (0.01, (0, 0, 0, 0, 0)),
}
_PREFIX = {"k": 1e3, "h": 1e2, "c": 1e-2, "m": 1e-3, "u": 1e-6, "µ": 1e-6, "n": 1e-9, "M": 1e6, "G": 1e9}
_OFFSET = {"degC": 273.15, "K": 0.0}  # temperature units converted with an offset when alone
_FACTOR = re.compile(r"^([A-Za-zµ%]+|1)(-?\d+)?$")


class UnitError(ValueError):
    pass


@functools.lru_cache(maxsize=None)
def parse(units: str) -> tuple[float, tuple[int, ...]]:
    """Scale to SI and dimension exponents of a unit string; raises UnitError when unknown."""
    text = units.strip()
    if text in ("", "1", "-"):
        return 1.0, (0, 0, 0, 0, 0)
    if text == "degC":
        return 1.0, (0, 0, 0, 1, 0)
    scale, dims = 1.0, [0, 0, 0, 0, 0]
    for token in text.replace("*", " ").replace(".", " ").split():
        match = _FACTOR.match(token)
        if not match:
            raise UnitError(f"cannot read unit factor {token!r} in {units!r}")
        symbol, power = match.group(1), int(match.group(2) or 1)
        if symbol in _BASE:
            s, d = _BASE[symbol]
        elif symbol[0] in _PREFIX and symbol[1:] in _BASE:
            s, d = _BASE[symbol[1:]]
            s *= _PREFIX[symbol[0]]
        else:
            raise UnitError(f"unknown unit {symbol!r} in {units!r}")
        scale *= s**power
        dims = [a + power * b for a, b in zip(dims, d)]
    return scale, tuple(dims)


def is_known(units: str) -> bool:
    try:
        parse(units)
    except UnitError:
        return False
    return True


def conversion(src: str, dst: str) -> tuple[float, float] | None:
    """(scale, offset) with ``value_dst = value_src * scale + offset``, or None if not convertible."""
    if src.strip() == dst.strip():
        return 1.0, 0.0
    if src in _OFFSET and dst in _OFFSET:
        return 1.0, _OFFSET[src] - _OFFSET[dst]
    if "degC" in (src, dst):
        return None
    try:
        s_scale, s_dims = parse(src)
        d_scale, d_dims = parse(dst)
    except UnitError:
        return None
    if s_dims != d_dims:
        return None
    return s_scale / d_scale, 0.0
