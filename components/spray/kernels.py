"""Numba kernels of the splashing spray: array-in/array-out, no physics constants inside.

Conventions: droplet state in float64 arrays, the first ``n`` entries live; grids are cell centred
(``lo`` corner [m], ``inv_h`` = 1 / cell size [m-1], shape from the array); a droplet's *cell* is the
flat C-order index (i * ny + j) * nz + k of the grid cell holding it, -1 outside the grid.

The motion kernel integrates eqs 17-19 divided by the droplet mass,

    du/dt = k / D · |u_a - u| (u_a - u) + g',     k = 3 ρ_a C_r / (4 ρ_p),  g' = (ρ_p - ρ_a) / ρ_p · g,

with u_a held over the step, by a semi-implicit linearisation of the drag about a speed s:

    w = u - u_a,   λ = k s / D,   w_{n+1} = (w_n + dt g') / (1 + λ dt).

- s = |w_n| (default): the fixed point is exactly the terminal velocity k |w| w / D = g'; with g' = 0
  the update is the exact quadratic-drag relaxation w(t) = w_0 / (1 + k |w_0| t / D) for any dt; along
  a fixed direction it is second order (it matches the Taylor series to dt²), first order when the
  relative velocity turns. Near the terminal speed the error shrinks by (1 - a) / (1 + a) per step,
  a = dt sqrt(k |g'| / D): monotone for a <= 1.
- when the step is longer than the droplet's response time (a > 1), s = max(|w_n|, |w_be|) with w_be
  the backward-Euler solution of the quadratic equation (closed form): an accelerating droplet then
  takes exactly the backward-Euler step (no overshoot of the terminal speed, which the default would
  overshoot by a factor up to a), a decelerating one keeps the exact-relaxation step. Same fixed point.
So the update is stable for every dt > 0 and D > 0 (tested down to D = 1 µm at 2 ms and 50 ms).
The displacement integrates exactly the velocity history w(t) = (w_n + t g') / (1 + λ t) that joins
w_n to w_{n+1} (exact for the drag-only relaxation and for free fall):
Δx = u_a dt + w_n L + g' (dt - L) / λ,  L = ln(1 + λ dt) / λ.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

# removal causes, stored per droplet by the motion kernel (0 = keep)
KEEP = 0
DOMAIN = 1
TERRAIN = 2
POOL = 3
LIFETIME = 4
N_CAUSES = 5


@njit(cache=True, inline="always")
def _axis_weights(s: float, n: int, clamp: bool):
    """Lower index and weight of the upper neighbour along one axis for cell-centred sampling.

    ``s`` is the position in cell units measured from the first cell centre. ``clamp`` holds the value
    constant beyond the outer centres; otherwise the outer cells' slope is extended (linear).
    """
    if n == 1:
        return 0, 0, 0.0
    i0 = int(math.floor(s))
    if i0 < 0:
        i0 = 0
    elif i0 > n - 2:
        i0 = n - 2
    t = s - i0
    if clamp:
        if t < 0.0:
            t = 0.0
        elif t > 1.0:
            t = 1.0
    return i0, i0 + 1, t


@njit(cache=True, inline="always")
def _trilinear_vector(field, x, y, z, lo, inv_h, clamp):
    """Trilinear sample of a cell-centred (nx, ny, nz, 3) field at one point: a tuple of 3."""
    nx, ny, nz = field.shape[0], field.shape[1], field.shape[2]
    i0, i1, tx = _axis_weights((x - lo[0]) * inv_h[0] - 0.5, nx, clamp)
    j0, j1, ty = _axis_weights((y - lo[1]) * inv_h[1] - 0.5, ny, clamp)
    k0, k1, tz = _axis_weights((z - lo[2]) * inv_h[2] - 0.5, nz, clamp)
    w000 = (1.0 - tx) * (1.0 - ty) * (1.0 - tz)
    w100 = tx * (1.0 - ty) * (1.0 - tz)
    w010 = (1.0 - tx) * ty * (1.0 - tz)
    w110 = tx * ty * (1.0 - tz)
    w001 = (1.0 - tx) * (1.0 - ty) * tz
    w101 = tx * (1.0 - ty) * tz
    w011 = (1.0 - tx) * ty * tz
    w111 = tx * ty * tz
    a = (w000 * field[i0, j0, k0, 0] + w100 * field[i1, j0, k0, 0] + w010 * field[i0, j1, k0, 0]
         + w110 * field[i1, j1, k0, 0] + w001 * field[i0, j0, k1, 0] + w101 * field[i1, j0, k1, 0]
         + w011 * field[i0, j1, k1, 0] + w111 * field[i1, j1, k1, 0])
    b = (w000 * field[i0, j0, k0, 1] + w100 * field[i1, j0, k0, 1] + w010 * field[i0, j1, k0, 1]
         + w110 * field[i1, j1, k0, 1] + w001 * field[i0, j0, k1, 1] + w101 * field[i1, j0, k1, 1]
         + w011 * field[i0, j1, k1, 1] + w111 * field[i1, j1, k1, 1])
    c = (w000 * field[i0, j0, k0, 2] + w100 * field[i1, j0, k0, 2] + w010 * field[i0, j1, k0, 2]
         + w110 * field[i1, j1, k0, 2] + w001 * field[i0, j0, k1, 2] + w101 * field[i1, j0, k1, 2]
         + w011 * field[i0, j1, k1, 2] + w111 * field[i1, j1, k1, 2])
    return a, b, c


@njit(cache=True, inline="always")
def _trilinear_scalar(field, x, y, z, lo, inv_h, clamp):
    """Trilinear sample of a cell-centred (nx, ny, nz) field at one point."""
    nx, ny, nz = field.shape[0], field.shape[1], field.shape[2]
    i0, i1, tx = _axis_weights((x - lo[0]) * inv_h[0] - 0.5, nx, clamp)
    j0, j1, ty = _axis_weights((y - lo[1]) * inv_h[1] - 0.5, ny, clamp)
    k0, k1, tz = _axis_weights((z - lo[2]) * inv_h[2] - 0.5, nz, clamp)
    c00 = field[i0, j0, k0] * (1.0 - tx) + field[i1, j0, k0] * tx
    c10 = field[i0, j1, k0] * (1.0 - tx) + field[i1, j1, k0] * tx
    c01 = field[i0, j0, k1] * (1.0 - tx) + field[i1, j0, k1] * tx
    c11 = field[i0, j1, k1] * (1.0 - tx) + field[i1, j1, k1] * tx
    c0 = c00 * (1.0 - ty) + c10 * ty
    c1 = c01 * (1.0 - ty) + c11 * ty
    return c0 * (1.0 - tz) + c1 * tz


@njit(cache=True)
def terrain_cells(sdf):
    """int8 flags (nx*ny*nz,), flat C order: 1 where the trilinear signed distance can be negative
    somewhere in the cell, 0 where it is positive throughout.

    Inside a cell the interpolant is a convex combination of the centres in its 3x3x3 neighbourhood,
    so an interior cell is flagged when one of those is negative; cells of the outer layer are always
    flagged (there the interpolant is extended linearly beyond the outer centres).
    """
    nx, ny, nz = sdf.shape
    flags = np.zeros(nx * ny * nz, np.int8)
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                flag = i == 0 or j == 0 or k == 0 or i == nx - 1 or j == ny - 1 or k == nz - 1
                if not flag:
                    for a in range(i - 1, i + 2):
                        for b in range(j - 1, j + 2):
                            for c in range(k - 1, k + 2):
                                if sdf[a, b, c] < 0.0:
                                    flag = True
                flags[(i * ny + j) * nz + k] = 1 if flag else 0
    return flags


@njit(cache=True, inline="always")
def _cell_of(x, y, z, lo, inv_h, nx, ny, nz):
    """Flat index of the cell holding (x, y, z), -1 outside the grid [lo, hi)."""
    fi = math.floor((x - lo[0]) * inv_h[0])
    fj = math.floor((y - lo[1]) * inv_h[1])
    fk = math.floor((z - lo[2]) * inv_h[2])
    if not (0.0 <= fi < nx and 0.0 <= fj < ny and 0.0 <= fk < nz):  # also false for NaN
        return -1
    return (int(fi) * ny + int(fj)) * nz + int(fk)


@njit(cache=True)
def cell_index(pos, n, lo, inv_h, nx, ny, nz, cell):
    """cell[p] for the first ``n`` positions (see the module docstring)."""
    for p in range(n):
        cell[p] = _cell_of(pos[p, 0], pos[p, 1], pos[p, 2], lo, inv_h, nx, ny, nz)


@njit(cache=True)
def sample_vector(field, points, lo, inv_h):
    """Trilinear samples (n, 3) of a cell-centred vector field (constant beyond the outer centres)."""
    out = np.empty((points.shape[0], 3))
    for i in range(points.shape[0]):
        a, b, c = _trilinear_vector(field, points[i, 0], points[i, 1], points[i, 2], lo, inv_h, True)
        out[i, 0] = a
        out[i, 1] = b
        out[i, 2] = c
    return out


@njit(cache=True)
def sample_scalar(field, points, lo, inv_h):
    """Trilinear samples (n,) of a cell-centred scalar field (linear beyond the outer centres)."""
    out = np.empty(points.shape[0])
    for i in range(points.shape[0]):
        out[i] = _trilinear_scalar(field, points[i, 0], points[i, 1], points[i, 2], lo, inv_h, False)
    return out


@njit(cache=True, inline="always", error_model="numpy")
def _advance_one(i, pos, vel, age, diam, air, sdf, sdf_cells, use_sdf, lo, inv_h,
                 drag_k, g_eff, g_mag, dt, lifetime, pool_level, cell, cause):
    """One droplet of :func:`advance_droplets`."""
    # eq 18: the air velocity u_a at the droplet, held over the step
    ua0, ua1, ua2 = _trilinear_vector(air, pos[i, 0], pos[i, 1], pos[i, 2], lo, inv_h, True)
    w0 = vel[i, 0] - ua0
    w1 = vel[i, 1] - ua1
    w2 = vel[i, 2] - ua2
    speed = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    rate = drag_k / diam[i]                 # k / D_p [m-1]
    lam = rate * speed                      # linearised drag rate k |w_n| / D_p [s-1]
    if dt * dt * rate * g_mag > 1.0:        # a > 1: the step is longer than the response time
        b0 = w0 + dt * g_eff[0]
        b1 = w1 + dt * g_eff[1]
        b2 = w2 + dt * g_eff[2]
        b = math.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
        s_be = 2.0 * b / (1.0 + math.sqrt(1.0 + 4.0 * dt * rate * b))  # |w| of backward Euler
        if rate * s_be > lam:
            lam = rate * s_be
    x = lam * dt
    if x < 1e-4:                            # series of ln(1+x) avoids the cancellation
        big_l = dt * (1.0 - x * (0.5 - x / 3.0))
        big_m = dt * dt * (0.5 - x * (1.0 / 3.0 - 0.25 * x))
    else:
        big_l = math.log1p(x) / lam
        big_m = (dt - big_l) / lam
    inv = 1.0 / (1.0 + x)
    # displacement: integral of w(t) = (w_n + t g') / (1 + λ t) over the step, plus u_a dt
    pos[i, 0] += ua0 * dt + w0 * big_l + g_eff[0] * big_m
    pos[i, 1] += ua1 * dt + w1 * big_l + g_eff[1] * big_m
    pos[i, 2] += ua2 * dt + w2 * big_l + g_eff[2] * big_m
    # eqs 17-19: w_{n+1} = (w_n + dt g') / (1 + λ dt)
    vel[i, 0] = ua0 + (w0 + dt * g_eff[0]) * inv
    vel[i, 1] = ua1 + (w1 + dt * g_eff[1]) * inv
    vel[i, 2] = ua2 + (w2 + dt * g_eff[2]) * inv
    age[i] += dt

    # removal tests at the new position, in this order: domain, terrain, pool, lifetime
    px, py, pz = pos[i, 0], pos[i, 1], pos[i, 2]
    c = _cell_of(px, py, pz, lo, inv_h, air.shape[0], air.shape[1], air.shape[2])
    cell[i] = c
    reason = KEEP
    if c < 0:
        reason = DOMAIN
    elif use_sdf and sdf_cells[c] != 0 and _trilinear_scalar(sdf, px, py, pz, lo, inv_h, False) < 0.0:
        reason = TERRAIN
    elif pz < pool_level:
        reason = POOL
    elif age[i] >= lifetime:
        reason = LIFETIME
    cause[i] = reason


@njit(cache=True, parallel=True, error_model="numpy")
def _advance_parallel(pos, vel, age, diam, n, air, sdf, sdf_cells, use_sdf, lo, inv_h,
                      drag_k, g_eff, dt, lifetime, pool_level, cell, cause):
    g_mag = math.sqrt(g_eff[0] ** 2 + g_eff[1] ** 2 + g_eff[2] ** 2)
    for i in prange(n):
        _advance_one(i, pos, vel, age, diam, air, sdf, sdf_cells, use_sdf, lo, inv_h,
                     drag_k, g_eff, g_mag, dt, lifetime, pool_level, cell, cause)


@njit(cache=True, error_model="numpy")
def _advance_serial(pos, vel, age, diam, n, air, sdf, sdf_cells, use_sdf, lo, inv_h,
                    drag_k, g_eff, dt, lifetime, pool_level, cell, cause):
    g_mag = math.sqrt(g_eff[0] ** 2 + g_eff[1] ** 2 + g_eff[2] ** 2)
    for i in range(n):
        _advance_one(i, pos, vel, age, diam, air, sdf, sdf_cells, use_sdf, lo, inv_h,
                     drag_k, g_eff, g_mag, dt, lifetime, pool_level, cell, cause)


PARALLEL_MIN = 4096  # below this many droplets a thread launch costs more than it saves


def advance_droplets(pos, vel, age, diam, n, air, sdf, sdf_cells, use_sdf, lo, inv_h,
                     drag_k, g_eff, dt, lifetime, pool_level, cell, cause):
    """Move the first ``n`` droplets over ``dt`` (eqs 17-19, see the module docstring) and flag removals.

    pos, vel (>= n, 3) [m], [m s-1]; age, diam (>= n,) [s], [m]; air (nx, ny, nz, 3) [m s-1] the air
    velocity at cell centres, whose grid is also the domain; sdf (nx, ny, nz) [m] the terrain's signed
    distance at cell centres, sampled (when ``use_sdf``) only in the cells flagged by
    :func:`terrain_cells`, which gives the same answer as sampling everywhere; drag_k = 3 ρ_a C_r /
    (4 ρ_p) [1]; g_eff (3,) buoyancy-corrected gravity [m s-2]; lifetime [s]; pool_level [m] (droplets
    below it are removed; -inf disables). Writes cell[i] (the new cell) and cause[i] in KEEP, DOMAIN,
    TERRAIN, POOL, LIFETIME. Droplets are independent, so serial and parallel loops give the same bits.
    """
    run = _advance_parallel if n >= PARALLEL_MIN else _advance_serial
    run(pos, vel, age, diam, n, air, sdf, sdf_cells, use_sdf, lo, inv_h, drag_k, g_eff, dt, lifetime,
        pool_level, cell, cause)


@njit(cache=True)
def compact(pos, vel, age, diam, cell, n, cause, removed):
    """Drop flagged droplets keeping the order of the others (creation order = age order).

    Adds the count of each cause to ``removed`` (N_CAUSES,) and returns the new live count.
    """
    j = 0
    for i in range(n):
        c = cause[i]
        if c != KEEP:
            removed[c] += 1
            continue
        if j != i:
            pos[j, 0] = pos[i, 0]
            pos[j, 1] = pos[i, 1]
            pos[j, 2] = pos[i, 2]
            vel[j, 0] = vel[i, 0]
            vel[j, 1] = vel[i, 1]
            vel[j, 2] = vel[i, 2]
            age[j] = age[i]
            diam[j] = diam[i]
            cell[j] = cell[i]
        j += 1
    return j


@njit(cache=True)
def deposit(vel, cell, n, count_acc, momentum_acc, count_out, velocity_out):
    """Nearest-cell deposit of the first ``n`` droplets onto the cloud grid, serial in droplet order
    (so the result is bit-identical for any thread count).

    cell (>= n,) int64 from :func:`cell_index` or the motion kernel. count_out (nx, ny, nz) float32 and
    velocity_out (nx, ny, nz, 3) float32 must be zero on entry; they receive n(x) and the mean droplet
    velocity of each occupied voxel [m s-1]. The accumulators count_acc (nx*ny*nz,) int32 and
    momentum_acc (nx*ny*nz, 3) float64 must be zero on entry and are zero again on return. Only the
    occupied voxels are visited: O(n), not O(grid). Returns the number of droplets deposited (cell >= 0).
    """
    inside = 0
    for p in range(n):
        c = cell[p]
        if c < 0:
            continue
        count_acc[c] += 1
        momentum_acc[c, 0] += vel[p, 0]
        momentum_acc[c, 1] += vel[p, 1]
        momentum_acc[c, 2] += vel[p, 2]
        inside += 1
    # each occupied voxel once (at its first droplet): publish the mean, reset the accumulator
    count_flat = count_out.reshape(-1)
    velocity_flat = velocity_out.reshape(-1, 3)
    for p in range(n):
        c = cell[p]
        if c < 0 or count_acc[c] == 0:
            continue
        m = count_acc[c]
        inv = 1.0 / m
        count_flat[c] = m
        velocity_flat[c, 0] = momentum_acc[c, 0] * inv
        velocity_flat[c, 1] = momentum_acc[c, 1] * inv
        velocity_flat[c, 2] = momentum_acc[c, 2] * inv
        count_acc[c] = 0
        momentum_acc[c, 0] = 0.0
        momentum_acc[c, 1] = 0.0
        momentum_acc[c, 2] = 0.0
    return inside
