"""The drag of a droplet in air (eq 18) with a coefficient that depends on the Reynolds number.

eq 18 reads F_r = ½ π (D/2)² ρ_a C_r |u_a − u_p| (u_a − u_p). Divided by the droplet mass ρ_p π D³ / 6 it
is a relaxation towards the air, du_p/dt = λ (u_a − u_p) + g', with the rate

    λ = φ(Re) / τ_s,    τ_s = ρ_p D² / (18 μ)  (Stokes' response time),    φ = C_r Re / 24,
    Re = ρ_a |u_a − u_p| D / μ.

``morrison``: C_r(Re) of Morrison (2013, *An Introduction to Fluid Mechanics*, Cambridge University
Press, eq. 8.83), a fit of the standard drag curve of a sphere from Re → 0 (Stokes, C_r = 24/Re) to
Re = 10^6. With air at 20 °C, 1013 hPa it gives terminal speeds within 3 % of the measurements of Gunn
and Kinzer (1949) from 0.1 mm to 2 mm (0.278 m/s at 0.1 mm, 3.95 m/s at 1 mm), and Stokes' law at 10 µm
(tests/test_spray.py). Drops above about 2 mm flatten and fall slower than a sphere (5 mm: 9.1 m/s
measured); that is not modelled. ``constant``: C_r fixed (the paper's eq 18; 0.47 is a sphere at
Re ~ 10^4, which makes a 10 µm droplet fall 150 times too fast).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from kegon.framework.numerics import JIT, float_bits

MORRISON = 0
CONSTANT = 1
LAWS = {"morrison": MORRISON, "constant": CONSTANT}


def morrison_factor(re):
    """φ = C_r Re / 24 of Morrison's correlation (numpy, exact); the kernels read :data:`TABLE`."""
    re = np.asarray(re, np.float64)
    a = re / 5.0
    x = re / 2.63e5
    tail = 2.6 * a / (1.0 + a**1.52) + 0.411 * x**0.06 / (1.0 + x**8.0) + 0.25 * (re / 1.0e6) / (1.0 + re / 1.0e6)
    return 1.0 + re * tail / 24.0


# φ tabulated at the float64 numbers Re_k whose bits are k << 44 (their sign, exponent and top 8 mantissa
# bits: 256 points an octave), from the one at or below RE_MIN to the first above RE_MAX (7,652 values,
# 60 KiB). Between two of them φ is linear in Re, whose low 44 bits are the fraction: the index and the
# weight come from Re's bits (``float_bits``), without a logarithm (a call: the rate kernel's loop did not
# vectorise with it; 22 Dec 2026). Within 4e-7 of the formula up to Re = 1e4, 2e-5 beyond (tests);
# below RE_MIN, φ = 1 to 6e-6 (Stokes); above RE_MAX (no droplet gets there) held.
RE_MIN, RE_MAX, TABLE_BITS = 1e-3, 1e6, 8
_SHIFT = 52 - TABLE_BITS
_FIRST = int(np.float64(RE_MIN).view(np.uint64)) >> _SHIFT
_SIZE = (int(np.float64(RE_MAX).view(np.uint64)) >> _SHIFT) + 2 - _FIRST
_FRACTION = 1.0 / (1 << _SHIFT)  # the weight of one unit of the low bits
TABLE = morrison_factor((np.arange(_FIRST, _FIRST + _SIZE, dtype=np.uint64) << np.uint64(_SHIFT)).view(np.float64))


@njit(inline="always", **JIT)
def drag_factor(re, law, cd):
    """φ = C_r Re / 24: the drag over Stokes' drag at the same relative speed (1 as Re -> 0). Past the
    choice of law (the same for a whole loop), branches that select, so that a loop of it compiles to
    one straight path; a NaN Re reads the table's end (no index out of range)."""
    if law == CONSTANT:
        return cd * re / 24.0
    r = re if re < RE_MAX else RE_MAX
    r = r if r > RE_MIN else RE_MIN
    bits = float_bits(r)
    k = (bits >> np.uint64(_SHIFT)) - np.uint64(_FIRST)  # unsigned: indexed without numba's wraparound test
    t = (bits & np.uint64((1 << _SHIFT) - 1)) * _FRACTION
    phi = TABLE[k] + t * (TABLE[k + np.uint64(1)] - TABLE[k])
    return 1.0 if re <= RE_MIN else phi


@njit(**JIT)
def drag_factors(re, m, law, cd):
    """re[:m] <- φ(re[:m]) in place: the table reads of a block of droplets in a loop of their own (a load
    at a computed index does not vectorise; the rate kernel's other loops then do)."""
    for q in range(m):
        re[q] = drag_factor(re[q], law, cd)


@njit(inline="always", **JIT)
def relaxation_rate(speed, diameter, rho_air, mu, rho_p, law, cd):
    """λ [s-1] of a droplet of ``diameter`` [m] moving at ``speed`` [m s-1] through the air."""
    re = rho_air * speed * diameter / mu
    return drag_factor(re, law, cd) * 18.0 * mu / (rho_p * diameter * diameter)


@njit(**JIT)
def rates(speeds, diameters, rho_air, mu, rho_p, law, cd, out):
    """``relaxation_rate`` for arrays (tests, the terminal-speed solver)."""
    for i in range(speeds.shape[0]):
        out[i] = relaxation_rate(speeds[i], diameters[i], rho_air, mu, rho_p, law, cd)


def terminal_speed(diameter, rho_air, mu, rho_p, gravity, law="morrison", cd=0.47) -> np.ndarray:
    """Terminal speed [m s-1] in still air: λ(v) v = g (ρ_p − ρ_a) / ρ_p, solved by bisection."""
    d = np.atleast_1d(np.asarray(diameter, np.float64))
    g_eff = gravity * (rho_p - rho_air) / rho_p
    lo = np.zeros_like(d)
    hi = np.full_like(d, 100.0)
    lam = np.empty_like(d)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        rates(mid, d, rho_air, mu, rho_p, LAWS[law], cd, lam)
        heavy = lam * mid < g_eff
        lo = np.where(heavy, mid, lo)
        hi = np.where(heavy, hi, mid)
    out = 0.5 * (lo + hi)
    return out if np.ndim(diameter) else float(out[0])
