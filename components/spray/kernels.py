"""Numba kernels of the splashing spray: array-in/array-out, no physics constants inside.

Conventions: droplet state in float64 arrays, the first ``n`` entries live; grids are cell centred
(``lo`` corner [m], ``inv_h`` = 1 / cell size [m-1]); a droplet's *cell* is the flat C-order index of the
grid cell holding it (:func:`kegon.framework.numerics.flat_cell`), -1 outside the grid.

One step of the droplets and the air (eqs 17–19, see ``drag``), per cell c of the cloud grid:

    w = u_p − u_a(x_p),   λ_p from |w| (the drag law),   β_p = M_p λ_p dt / (1 + λ_p dt),
    δ_c = Σ_p β_p (w_p + dt g') / (m_air,c + Σ_p β_p)       (the air's velocity change in the cell),
    u_p ← u_a(x_p) + δ_c + (w_p − δ_c + dt g') / (1 + λ_p dt).

This is backward Euler for the droplets *and* the air of the cell together (point-implicit): the
droplets relax towards the air as it will be after the step, and the air takes exactly the momentum the
droplets lose, M_p (u_p,new − u_p − dt g'), summed: air plus droplets gain Σ M_p g' dt and nothing else,
to round-off, for any dt and any ratio of water to air in the cell (tests). u_a(x_p) is the trilinear
air velocity of the cloud plus the δ of the droplet's cell accumulated earlier in the window.

The rate: λ = λ(|w_n|), except while the droplet accelerates relative to the air (the predictor
w* = (w_n + dt g') / (1 + λ(|w_n|) dt) is faster than w_n): then λ = λ_0 + θ (λ_1 − λ_0) / 2 with
λ_0 = λ(|w_n|), λ_1 = λ(|w*|) and θ = x² / (1 + x²), x = λ_1 dt. For steps short against the response
time θ ~ x² and λ = λ_0 + O(dt³): the update stays second order along a fixed direction (it matches the
Taylor series of w' = g' − λ(|w|) w to dt²). For long steps θ -> 1, the trapezoidal mean: released from
rest, a droplet would otherwise overshoot its terminal speed (by the Stokes over the true rate, 7x at
1 mm; without bound for a constant C_r, whose rate at rest is 0); with the mean, for quadratic drag,
each long step maps the speed s to 2 s v² / (s² + v²) ≤ v: it rises to the terminal speed v without
passing it. Decelerating droplets keep λ_0, which is the exact solution of quadratic drag without
gravity for any dt.
The terminal speed is a fixed point in every case (λ v = g'), and each step is a contraction (factor
1 / (1 + λ dt) < 1): stable for any dt.
The displacement integrates exactly the velocity history w(t) = (w_n + t g') / (1 + λ t) joining the
two velocities: Δx = ũ dt + w L + g' (dt − L) / λ with L = ln(1 + λ dt) / λ (ũ the air as relaxed to).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from kegon.framework.numerics import (
    FAST,
    JIT,
    PREFETCH_AHEAD,
    STREAMING_FROM,
    SUM,
    flat_cell,
    prefetch_row,
    prefetch_sample,
    sample_scalar,
    sample_vector,
    threaded,
)

from .drag import drag_factors

# removal causes, stored per droplet by the motion kernel (0 = keep)
KEEP = 0
DOMAIN = 1
TERRAIN = 2
POOL = 3
LIFETIME = 4
N_CAUSES = 5


@njit(**JIT)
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


@njit(**JIT)
def cell_index(pos, n, lo, inv_h, nx, ny, nz, cell):
    """cell[p] for the first ``n`` positions (see the module docstring)."""
    for p in range(n):
        cell[p] = flat_cell(pos[p, 0], pos[p, 1], pos[p, 2], lo, inv_h, nx, ny, nz)


@njit(**JIT)
def sample_velocity(field, points, lo, inv_h):
    """Trilinear samples (n, 3) of a cell-centred vector field (constant beyond the outer centres)."""
    out = np.empty((points.shape[0], 3))
    for i in range(points.shape[0]):
        a, b, c = sample_vector(field, points[i, 0], points[i, 1], points[i, 2], lo, inv_h, True)
        out[i, 0] = a
        out[i, 1] = b
        out[i, 2] = c
    return out


# -- one step of droplets and air -------------------------------------------------------------------
# rates and move are flat loops: a per-droplet inline helper taking arrays adds a reference count per
# array and droplet (move ran 3x slower with one) and its own inlining pass to the compilation.


@threaded(rows=lambda pos, cell, n, *_: n, error_model="numpy")
def air_at_droplets(r0, r1, pos, cell, n, air, dair, lo, inv_h, ua):
    """u_a(x_p) + δ of its cell (ua) for the first ``n`` droplets: air (nx, ny, nz, 3) [m s-1] at the
    cloud's cell centres, trilinear; dair (cells, 3) the window's δ so far. A loop of its own: with the
    drag law in the same loop, one droplet's long chain of dependent operations (sample, speed, rate)
    left the core idle; apart, the two loops took 20 % less (bit-identical)."""
    end = np.uint64(r1)
    for i in range(np.uint64(r0), end):  # unsigned indices: no wraparound test (numerics)
        j = i + np.uint64(PREFETCH_AHEAD)
        if j < end and cell[j] != cell[j - np.uint64(1)]:  # droplets shed together share their lines
            prefetch_sample(air, pos[j, 0], pos[j, 1], pos[j, 2], lo, inv_h)
            prefetch_row(dair, cell[j])
        c = np.uint64(cell[i])
        a0, a1, a2 = sample_vector(air, pos[i, 0], pos[i, 1], pos[i, 2], lo, inv_h, True)
        ua[i, 0] = a0 + dair[c, 0]
        ua[i, 1] = a1 + dair[c, 1]
        ua[i, 2] = a2 + dair[c, 2]


RATE_BLOCK = 256  # droplets per block of :func:`rates` (its six buffers, 12 KiB, stay in L1)


@threaded(rows=lambda vel, diam, cell, n, *_: n, error_model="numpy")
def rates(r0, r1, vel, diam, cell, n, ua, rho_air, mu, rho_p, law, cd, g_eff, dt, lam):
    """λ_p of the first ``n`` droplets against their air ua (:func:`air_at_droplets`).

    rho_air (cells,) [kg m-3]; mu [Pa s]; rho_p [kg m-3]; law, cd: the drag law (``drag``).
    In blocks of RATE_BLOCK droplets: the drag law's table is read in loops of their own
    (:func:`.drag.drag_factors`), and the arithmetic runs over the block in loops that vectorise (both
    rates computed, one kept): 1.6 times faster than one loop per droplet (22 Dec 2026)."""
    rho, stokes = np.empty(RATE_BLOCK), np.empty(RATE_BLOCK)
    s0, re0, s1, re1 = np.empty(RATE_BLOCK), np.empty(RATE_BLOCK), np.empty(RATE_BLOCK), np.empty(RATE_BLOCK)
    gx, gy, gz = dt * g_eff[0], dt * g_eff[1], dt * g_eff[2]
    for start in range(r0, r1, RATE_BLOCK):
        m = min(RATE_BLOCK, r1 - start)
        v, u, d, c, out = vel[start:], ua[start:], diam[start:], cell[start:], lam[start:]
        for q in range(m):
            rho[q] = rho_air[np.uint64(c[q])]
        for q in range(m):  # the relative speed now, its Re, and Stokes' rate
            w0, w1, w2 = v[q, 0] - u[q, 0], v[q, 1] - u[q, 1], v[q, 2] - u[q, 2]
            s0[q] = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
            re0[q] = rho[q] * s0[q] * d[q] / mu
            stokes[q] = 18.0 * mu / (rho_p * d[q] * d[q])
        drag_factors(re0, m, law, cd)
        for q in range(m):  # λ_0, and the predictor's speed and its Re
            l0 = re0[q] * stokes[q]
            re0[q] = l0
            inv = 1.0 / (1.0 + l0 * dt)
            p0 = (v[q, 0] - u[q, 0] + gx) * inv
            p1 = (v[q, 1] - u[q, 1] + gy) * inv
            p2 = (v[q, 2] - u[q, 2] + gz) * inv
            s1[q] = math.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
            re1[q] = rho[q] * s1[q] * d[q] / mu
        drag_factors(re1, m, law, cd)
        for q in range(m):  # accelerating relative to the air: towards the mean rate of the step's two ends
            l0 = re0[q]
            l1 = re1[q] * stokes[q]
            x = l1 * dt
            x *= x
            mean = l0 + 0.5 * (l1 - l0) * x / (1.0 + x)
            out[q] = mean if s1[q] > s0[q] else l0


@njit(**JIT)
def exchange(
    vel,
    mass,
    cell,
    n,
    ua,
    lam,
    g_eff,
    dt,
    m_air,
    implicit,
    sums,
    delta_cell,
    dair,
    seen,
    touched,
    window_cells,
    window_list,
    n_window,
):
    """The air's side of the step (module docstring): a serial pass over the droplets, then one over the
    cells they are in. Per cell: δ_c = Σ β_p (w_p + dt g') / (m_air,c + Σ β_p), added to ``dair`` (cells,
    3) and kept in ``delta_cell`` (cells, 3) in the cells holding droplets (those :func:`move` reads).
    With ``implicit`` False the droplets relax to the air as it was (``delta_cell`` 0) and the air takes
    Σ β_p (w_p + dt g') / m_air,c: explicit in the air, it overshoots once the water's β outweighs the air.
    ``window_cells`` (cells,) int8 flags the window's cells, ``window_list[:n_window]`` lists them in the
    order first touched; returns the new count. ``sums`` (cells, 4: Σ β and Σ β (w + dt g') in one row, one
    cache line per droplet) and ``seen`` (cells,) int8 are zero on entry and return; ``touched`` is work
    space. (In parallel by ranges of cells: faster on the bench's uniform droplets, slower in the scene.)
    """
    m = 0
    for i in range(n):
        if i + PREFETCH_AHEAD < n:
            prefetch_row(sums, cell[i + PREFETCH_AHEAD])
        c = np.uint64(cell[i])  # inside the grid: unsigned, no wraparound test (numerics)
        if seen[c] == 0:
            seen[c] = 1
            touched[m] = c
            m += 1
        x = lam[i] * dt
        b = mass[i] * x / (1.0 + x)
        sums[c, 0] += b
        for a in range(3):
            sums[c, 1 + a] += b * (vel[i, a] - ua[i, a] + dt * g_eff[a])
    for k in range(m):
        c = np.uint64(touched[k])
        inv = 1.0 / (m_air[c] + sums[c, 0]) if implicit else 1.0 / m_air[c]
        for a in range(3):
            d = sums[c, 1 + a] * inv
            dair[c, a] += d
            delta_cell[c, a] = d if implicit else 0.0
            sums[c, 1 + a] = 0.0
        sums[c, 0] = 0.0
        seen[c] = 0
        if window_cells[c] == 0:
            window_cells[c] = 1
            window_list[n_window] = c
            n_window += 1
    return n_window


@threaded(rows=lambda pos, vel, age, n, *_: n, error_model="numpy")
def move(r0, r1, pos, vel, age, n, ua, lam, delta_cell, cell, g_eff, dt):
    """Move the first ``n`` droplets over ``dt`` towards the relaxed air ua + delta_cell[cell] (cell: the
    one each starts in) and age them; :func:`removal_causes` then finds their new cells. Two loops, not
    one: a droplet's motion and its tests are two chains of dependent operations, and apart the
    core overlaps more droplets (20 % less time at paper scale, bit-identical). Droplets are independent
    here, so one chunk and several give the same bits."""
    end = np.uint64(r1)
    for i in range(np.uint64(r0), end):  # unsigned indices: no wraparound test (numerics)
        if i + np.uint64(PREFETCH_AHEAD) < end:
            prefetch_row(delta_cell, cell[i + np.uint64(PREFETCH_AHEAD)])
        l = lam[i]
        x = l * dt
        if x < 1e-4:  # series of ln(1+x) avoids the cancellation
            big_l = dt * (1.0 - x * (0.5 - x / 3.0))
            big_m = dt * dt * (0.5 - x * (1.0 / 3.0 - 0.25 * x))
        else:
            big_l = math.log1p(x) / l
            big_m = (dt - big_l) / l
        inv = 1.0 / (1.0 + x)
        here = np.uint64(cell[i])  # the cell it starts in (inside the grid)
        for a in range(3):
            air = ua[i, a] + delta_cell[here, a]  # the air of the cell after the step
            w = vel[i, a] - air
            pos[i, a] += air * dt + w * big_l + g_eff[a] * big_m
            vel[i, a] = air + (w + dt * g_eff[a]) * inv
        age[i] += dt


@threaded(rows=lambda pos, age, kind, n, *_: n, error_model="numpy")
def removal_causes(
    r0, r1, pos, age, kind, n, sdf, sdf_cells, use_sdf, lo, inv_h, shape, lifetimes, pool_level, cell, cause
):
    """The cell of each of the first ``n`` droplets (cell[i]) and why it is removed (cause[i]), tested in
    this order: DOMAIN, TERRAIN, POOL, LIFETIME (KEEP if none).

    sdf (nx, ny, nz) [m] the terrain's signed distance at cell centres, sampled (when ``use_sdf``) only
    in the cells flagged by :func:`terrain_cells`; lifetimes (kinds,) [s]; pool_level [m] (-inf: off)."""
    for i in range(np.uint64(r0), np.uint64(r1)):  # unsigned indices: no wraparound test (numerics)
        px, py, pz = pos[i, 0], pos[i, 1], pos[i, 2]
        c = flat_cell(px, py, pz, lo, inv_h, shape[0], shape[1], shape[2])
        cell[i] = c
        reason = KEEP
        if c < 0:
            reason = DOMAIN
        elif use_sdf and sdf_cells[c] != 0 and sample_scalar(sdf, px, py, pz, lo, inv_h, False) < 0.0:
            reason = TERRAIN
        elif pz < pool_level:
            reason = POOL
        elif age[i] >= lifetimes[kind[i]]:
            reason = LIFETIME
        cause[i] = reason


# -- bookkeeping --------------------------------------------------------------------------------------


@njit(**JIT)
def compact(pos, vel, age, diam, mass, kind, cell, n, cause, removed, removed_mass):
    """Drop flagged droplets keeping the order of the others (creation order = age order).

    Adds the count and the mass [kg] of each cause to ``removed`` and ``removed_mass`` (N_CAUSES,);
    returns the new live count.
    """
    j = 0
    for i in range(n):
        c = cause[i]
        if c != KEEP:
            removed[c] += 1
            removed_mass[c] += mass[i]
            continue
        if j != i:
            for a in range(3):
                pos[j, a] = pos[i, a]
                vel[j, a] = vel[i, a]
            age[j] = age[i]
            diam[j] = diam[i]
            mass[j] = mass[i]
            kind[j] = kind[i]
            cell[j] = cell[i]
        j += 1
    return j


@njit(**JIT)
def deposit(
    vel,
    diam,
    mass,
    cell,
    n,
    rho_p,
    inv_unit,
    acc,
    seen,
    touched,
    count_out,
    velocity_out,
    water_out,
):
    """Nearest-cell deposit of the first ``n`` droplets onto the cloud grid, serial in droplet order
    (the same bits for any thread count): one pass over the droplets, one over the voxels they are in.

    count_out (nx, ny, nz) receives eq 20's n: the droplets' cross-section Σ 1.5 M / (ρ_p D) [m2] times
    ``inv_unit`` (1 / the cross-section that counts as one particle); velocity_out (nx, ny, nz, 3) the
    mass-weighted mean droplet velocity [m s-1]; water_out (nx, ny, nz) the droplets' water mass [kg] per
    voxel. All three must be zero on entry; ``acc`` (cells, 5), a cell's cross-section, water and
    momentum in one row (a droplet then touches one cache line of it), and ``seen`` (cells,) int8 are
    zero on entry and on return; ``touched`` (cells,) is work space. Returns the number of droplets
    deposited (cell >= 0).
    """
    inside = 0
    m = 0
    for p in range(n):
        if p + PREFETCH_AHEAD < n:
            prefetch_row(acc, cell[p + PREFETCH_AHEAD])
        if cell[p] < 0:
            continue
        c = np.uint64(cell[p])  # in the grid: unsigned, no wraparound test (numerics)
        if seen[c] == 0:
            seen[c] = 1
            touched[m] = c
            m += 1
        w = mass[p]
        acc[c, 0] += 1.5 * w / (rho_p * diam[p]) * inv_unit
        acc[c, 1] += w
        for a in range(3):
            acc[c, 2 + a] += w * vel[p, a]
        inside += 1
    count_flat = count_out.reshape(-1)
    velocity_flat = velocity_out.reshape(-1, 3)
    water_flat = water_out.reshape(-1)
    for k in range(m):
        c = np.uint64(touched[k])
        count_flat[c] = acc[c, 0]
        water_flat[c] = acc[c, 1]
        if acc[c, 1] > 0.0:
            for a in range(3):
                velocity_flat[c, a] = acc[c, 2 + a] / acc[c, 1]
        seen[c] = 0
        for a in range(5):
            acc[c, a] = 0.0
    return inside


@threaded(rows=lambda window_list, n_window, *_: n_window, parallel_from=STREAMING_FROM)
def window_force(r0, r1, window_list, n_window, dair, m_air, per, out):
    """The window's mean force per volume on the air, out (cells, 3) = dair m_air · per in the cells the
    window touched (``window_list[:n_window]``); the other rows of ``out`` are left as they are (0: the
    caller's zeros, whose pages a small window does not touch)."""
    for q in range(np.uint64(r0), np.uint64(r1)):  # unsigned: no wraparound test (numerics)
        c = np.uint64(window_list[q])
        f = m_air[c] * per
        for a in range(3):
            out[c, a] = dair[c, a] * f


@threaded(rows=lambda window_list, n_window, *_: n_window, parallel_from=STREAMING_FROM)
def clear_window(r0, r1, window_list, n_window, dair, window_cells):
    """A new window: dair and the flags back to 0 on the cells the last one touched (``window_list``)."""
    for q in range(np.uint64(r0), np.uint64(r1)):
        c = np.uint64(window_list[q])
        window_cells[c] = 0
        for a in range(3):
            dair[c, a] = 0.0


@threaded(
    rows=lambda dair, m_air, window_cells: window_cells.size,
    reduce=SUM,
    fastmath=set(FAST),
    parallel_from=STREAMING_FROM,
)
def window_impulse(r0, r1, dair, m_air, window_cells):
    """The momentum the air of the window's cells has taken, Σ_c m_air,c δ_c [kg m s-1]: a tuple of 3
    (numpy's product and axis sum of the (cells, 3) arrays took 14 ms at 80³; this, a pass over flags)."""
    px = py = pz = 0.0
    for c in range(np.uint64(r0), np.uint64(r1)):  # unsigned: no wraparound test (numerics)
        if window_cells[c] != 0:
            m = m_air[c]
            px += m * dair[c, 0]
            py += m * dair[c, 1]
            pz += m * dair[c, 2]
    return px, py, pz
