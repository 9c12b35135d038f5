"""Where the water enters: the parcel's constants, the lip sheet, the steady-state prefill, and the checks
of the scene that can be made before a run (``check``: a lip sheet inside the domain and above the
removal level)."""

from __future__ import annotations

import math

import numpy as np

from .kernels import lattice_kernel_sum
from .params import StreamParameters


def kernel_constants(p: StreamParameters) -> tuple[float, float, float, float]:
    """(r_e [m], c_density [m-9], c_grad [m-6], parcel mass [kg]) of eqs 8–10; the mass makes a simple
    cubic lattice of ``spacing`` have density ρ0 under eq 11."""
    re = p.smoothing_ratio * p.spacing
    c_density = 315.0 / (64.0 * math.pi * re**9)
    c_grad = 45.0 / (math.pi * re**6)
    mass = p.rest_density / (c_density * p.spacing**6 * lattice_kernel_sum(p.smoothing_ratio))
    return re, c_density, c_grad, mass


def lip_layer(p: StreamParameters, lip) -> tuple[np.ndarray, float]:
    """The lip: a sheet of width W and thickness T = Q/(U W) on a lattice of ny × nz parcels per layer,
    one radius of influence beyond the lip edge (the new parcels feel no wall density there) and the
    wall distance above it; a layer every period = ny·nz·m/(ρ0 Q) [s], so that the mass flux is exactly
    ρ0 Q. Returns (layer positions (ny·nz, 3) [m], period [s]; inf without flow)."""
    s = p.spacing
    re, _, _, mass = kernel_constants(p)
    ny = max(1, round(p.lip_width / s))
    thickness = p.flow_rate / (p.entry_velocity * p.lip_width)
    nz = max(1, round(thickness / s))
    sy = p.lip_width / ny
    sz = thickness / nz if nz > 1 else s
    lip = np.asarray(lip, np.float64)
    y = lip[1] + (np.arange(ny) - 0.5 * (ny - 1)) * sy
    z = lip[2] + p.wall_distance * s + np.arange(nz) * sz
    yy, zz = np.meshgrid(y, z, indexing="ij")
    layer = np.stack([np.full(yy.size, lip[0] + re), yy.ravel(), zz.ravel()], axis=1)
    parcel_volume = mass / p.rest_density
    period = layer.shape[0] * parcel_volume / p.flow_rate if p.flow_rate > 0 else math.inf
    return layer, period


def removal_level(p: StreamParameters, solid) -> float:
    """z below which parcels join the basin [m]: the parameter, or the terrain's pool level."""
    return float(solid.pool_level if p.removal_level is None else p.removal_level)


def scene_problems(p: StreamParameters, solid) -> list[str]:
    """What is wrong with this lip sheet in this terrain, each problem a sentence naming the parameter,
    its value and the remedy (empty without flow: nothing is emitted)."""
    if p.flow_rate <= 0:
        return []
    layer, _ = lip_layer(p, solid.lip)
    lo, hi = layer.min(axis=0), layer.max(axis=0)
    d_lo, d_hi = np.asarray(solid.lo, float), np.asarray(solid.hi, float)
    problems = []
    if np.any(lo < d_lo) or np.any(hi > d_hi):
        problems.append(
            f"the lip sheet (lip_width = {p.lip_width:g} m, flow_rate = {p.flow_rate:g} m3/s, entry_velocity = "
            f"{p.entry_velocity:g} m/s) spans {lo.round(3).tolist()} .. {hi.round(3).tolist()} m, outside the "
            f"terrain's domain {d_lo.tolist()} .. {d_hi.tolist()} m; lower lip_width or flow_rate, or enlarge "
            "the terrain's domain"
        )
    level = removal_level(p, solid)
    if lo[2] <= level:
        source = (
            f"removal_level = {p.removal_level:g} m"
            if p.removal_level is not None
            else "removal_level unset: the terrain's pool level"
        )
        problems.append(
            f"the lip sheet starts at z = {lo[2]:.3g} m, not above the removal level {level:.3g} m "
            f"({source}); set removal_level below the lip"
        )
    return problems


def prefill_layers(p: StreamParameters, layer, period: float, level: float, g: float, room: int):
    """The stream as if the lip had emitted for one fall time: layer k, of age k·period, on the parabola
    x = x0 + U τ, z = z0 − g τ²/2 (no drag), youngest first, as many whole layers as ``room`` parcels
    hold. Returns (positions (n, 3) [m], velocities (n, 3) [m s-1]), or None."""
    if not math.isfinite(period):
        return None
    drop = float(layer[:, 2].min()) - level
    fall_time = math.sqrt(2.0 * max(drop, 0.0) / g)
    n_layer = layer.shape[0]
    ages = np.arange(1, int(fall_time / period) + 1) * period
    ages = ages[: room // n_layer]
    if ages.size == 0:
        return None
    tau = np.repeat(ages, n_layer)
    pos = np.tile(layer, (ages.size, 1))
    pos[:, 0] += p.entry_velocity * tau
    pos[:, 2] -= 0.5 * g * tau**2
    vel = np.zeros_like(pos)
    vel[:, 0] = p.entry_velocity
    vel[:, 2] = -g * tau
    return pos, vel
