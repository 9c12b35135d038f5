"""Formulas of the moist atmosphere (numpy, scalars or arrays), with their sources.

Units as the paper states them: temperature T [degC], pressure p and vapour pressure e [hPa],
density [kg m-3], heights [m].
"""

from __future__ import annotations

import math

import numpy as np
from numba import vectorize

# eq 30 (the paper's ref. [37]): density of dry air at 0 degC and 1013.25 hPa, the Celsius offset,
# the reference pressure and 1 - M_water / M_dry_air (0.378 = 1 - 0.622).
DRY_AIR_DENSITY_STP = 1.293  # kg m-3
CELSIUS_OFFSET = 273.15  # K
REFERENCE_PRESSURE = 1013.25  # hPa
VAPOR_COEFFICIENT = 0.378  # 1

# The specific gas constant that eq 30 implies for dry air: p = rho R T at the reference state,
# 101325 Pa / (1.293 kg m-3 * 273.15 K) = 286.9 J kg-1 K-1 (the usual value is 287.05). Using this one
# keeps the hydrostatic pressure profile exactly consistent with the densities of eq 30.
GAS_CONSTANT_EQ30 = REFERENCE_PRESSURE * 100.0 / (DRY_AIR_DENSITY_STP * CELSIUS_OFFSET)  # J kg-1 K-1

# Magnus formula over liquid water, coefficients of Alduchov and Eskridge (1996, J. Appl. Meteor. 35,
# 601-609): e_s = 6.1094 exp(17.625 T / (T + 243.04)) hPa, T in degC; within 0.4 % from -40 to +50 degC.
MAGNUS_A = 6.1094  # hPa
MAGNUS_B = 17.625  # 1
MAGNUS_C = 243.04  # degC

# numba compiles a vectorize ufunc even with NUMBA_DISABLE_JIT (its target is npyufunc): the plain-Python kernels
# of the JIT-off tests call the compiled ufunc on scalars, as the compiled kernels do.


@vectorize(["float64(float64, float64, float64)"], cache=True)
def moist_air_density(t_c, p_hpa, e_hpa):
    """eq 30: rho = 1.293 * 273.15 / (273.15 + T) * p / 1013.25 * (1 - 0.378 e / p)  [kg m-3].

    A numpy ufunc (arrays, broadcasting) that numba kernels call on scalars: the one implementation."""
    return (
        DRY_AIR_DENSITY_STP
        * CELSIUS_OFFSET
        / (CELSIUS_OFFSET + t_c)
        * p_hpa
        / REFERENCE_PRESSURE
        * (1.0 - VAPOR_COEFFICIENT * e_hpa / p_hpa)
    )


@vectorize(["float64(float64)"], cache=True)
def saturation_vapor_pressure(t_c):
    """Saturation vapour pressure over liquid water [hPa] at T [degC] (Magnus, Alduchov-Eskridge).

    Meant for -40..+50 degC (0.4 %); below -243.04 degC, where the formula has its pole, it is 0 (it
    tends to 0 there from above). A numpy ufunc that numba kernels call on scalars."""
    if t_c + MAGNUS_C <= 0.0:
        return 0.0
    return MAGNUS_A * math.exp(MAGNUS_B * t_c / (t_c + MAGNUS_C))


def ambient_column(
    z, surface_temperature, surface_pressure, surface_vapor_pressure, lapse_rate, surface_height, gravity
):
    """The calm ambient column at heights ``z`` [m]: (T [degC], p [hPa], e [hPa], rho [kg m-3]).

    T falls linearly with height at ``lapse_rate`` [K m-1] from its surface value at ``surface_height``.
    Humidity is well mixed: e / p keeps its surface value (constant mixing ratio). Then eq 30 reads
    rho = p / (R_m T_K) with R_m = R / (1 - 0.378 e/p) constant, and hydrostatic balance dp/dz = -rho g
    integrates exactly:
        p = p_s exp(-g dz / (R_m T_s))                              (lapse_rate = 0, isothermal)
        p = p_s (T / T_s)^(g / (R_m lapse_rate))                    (constant lapse rate)
    written with log1p so that small lapse rates lose no digits.
    """
    z = np.asarray(z, dtype=np.float64)
    dz = z - surface_height
    t_surface_k = CELSIUS_OFFSET + surface_temperature
    t_k = t_surface_k - lapse_rate * dz
    ratio = surface_vapor_pressure / surface_pressure
    r_moist = GAS_CONSTANT_EQ30 / (1.0 - VAPOR_COEFFICIENT * ratio)
    if lapse_rate == 0.0:
        log_p = -gravity * dz / (r_moist * t_surface_k)
    else:
        log_p = gravity / (r_moist * lapse_rate) * np.log1p(-lapse_rate * dz / t_surface_k)
    p = surface_pressure * np.exp(log_p)
    e = ratio * p
    t_c = t_k - CELSIUS_OFFSET
    return t_c, p, e, moist_air_density(t_c, p, e)
