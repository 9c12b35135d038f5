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

import math

import numpy as np
from numba import njit

from kegon.framework.numerics import JIT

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


# φ tabulated at Re = 1e-3 .. 1e6, uniform in ln Re (8192 points, 64 KiB: linear interpolation is within
# 1e-5 of the formula up to Re = 1e4, 2e-5 beyond: tests); below 1e-3, φ = 1 to 6e-6 (Stokes); above 1e6
# (no droplet gets there) held.
RE_MIN, RE_MAX, TABLE_SIZE = 1e-3, 1e6, 8192
_LN_MIN = math.log(RE_MIN)
_PER_LN = (TABLE_SIZE - 1) / (math.log(RE_MAX) - _LN_MIN)
TABLE = morrison_factor(np.exp(np.linspace(_LN_MIN, math.log(RE_MAX), TABLE_SIZE)))


@njit(inline="always", **JIT)
def drag_factor(re, law, cd):
    """φ = C_r Re / 24: the drag over Stokes' drag at the same relative speed (1 as Re -> 0)."""
    if law == CONSTANT:
        return cd * re / 24.0
    if re <= RE_MIN:
        return 1.0
    u = (math.log(re) - _LN_MIN) * _PER_LN  # > 0 here
    k = min(int(u), TABLE_SIZE - 2)
    t = u - k
    k0, k1 = np.uint64(k), np.uint64(k + 1)  # unsigned: indexed without numba's wraparound test
    return TABLE[k0] + t * (TABLE[k1] - TABLE[k0])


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
