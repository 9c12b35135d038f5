"""Numba kernels of the water stream: arrays and scalars in, preallocated arrays out.

Particle arrays are float32 structure-of-arrays with room for more particles: positions, velocities and
accelerations are (3, capacity), one contiguous row per component, and a kernel handles the first ``n``
particles (the live ones). Every physical constant arrives as an argument. The neighbour sums run
over each cell's block of :mod:`.neighbours` (each particle accumulates its own sum in a fixed order),
so their results do not depend on the thread count. Kernels whose loops may run on threads are
:func:`kegon.framework.numerics.threaded` kernels over the rows [r0, r1) of their outer index (particles,
or occupied cells for the pair passes), called with the size of their work first.

The pair kernels compile with ``FAST`` (reassociation, so that the sums vectorise) and numpy's error
model: with Python's, a division checks its divisor and the force loop stays scalar.
Their divisions are by r ≥ sqrt(1e-12) r_e and by densities that include the particle's own share.

Kernels of the paper (Mukai et al., section 4.1), with r_e the radius of influence and r = |r_ij|:
    W_d(r)   = 315 / (64 π r_e^9) (r_e² − r²)³            eq 8  (density, poly6)
    ∇W_p(r)  = −45 / (π r_e^6) (r_e − r)² r_ij / r        eq 9  (pressure, spiky gradient)
    ∇²W_v(r) =  45 / (π r_e^6) (r_e − r)                  eq 10 (viscosity, Laplacian)
The callers pass ``c_density`` = 315/(64π r_e^9) and ``c_grad`` = 45/(π r_e^6).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from kegon.framework.numerics import (
    FAST,
    JIT,
    flat_cell,
    point_weights,
    sample_scalar_gradient,
    sample_vector,
    threaded,
)

from .neighbours import LANES, MAX_LAYERS, copy_particles, copy_positions, layer_range, line_end, line_runs, pair_cuts

PAIR_FLAGS = {"fastmath": set(FAST), "error_model": "numpy"}  # numba takes a set, not numerics' frozenset

# -- boundary from the terrain's signed distance -----------------------------------------------------


def far_cells(sdf, reach):
    """int8 flags of the interpolation cells of the cell-centred grid ``sdf`` (between centres i and
    i + 1: n − 1 per axis, 1 on an axis of one centre): 1 where all eight corners are ≥ ``reach``. The
    trilinear distance is a convex combination of them, so it is ≥ reach throughout such a cell (and
    beyond the outer centres, where it is held). numpy: it runs once, at setup."""
    low = np.asarray(sdf)
    for axis in range(3):
        n = low.shape[axis]
        if n > 1:  # the lower of each pair of neighbours along the axis (views: one new array a pass)
            below = tuple(slice(0, n - 1) if a == axis else slice(None) for a in range(3))
            above = tuple(slice(1, n) if a == axis else slice(None) for a in range(3))
            low = np.minimum(low[below], low[above])
    return (low >= reach).astype(np.int8)


@threaded(rows=lambda pos, n, *_: n)
def wall_distance(r0, r1, pos, n, sdf, far, reach, lo, inv_h, wall_d, wall_n):
    """Signed distance of the first n particles, trilinear in the cell-centred grid ``sdf`` (corner ``lo``,
    inverse spacing ``inv_h``), and the normalised gradient of that interpolant (the wall normal; 0 where
    the gradient vanishes). In the cells that :func:`far_cells` flags (``far``) the distance is at least
    ``reach``, where the wall has no effect: there ``reach`` and a zero normal are stored without the
    sample (most of a fall's parcels: 3.1 -> 1.8 ms a step at paper scale)."""
    for i in range(np.uint64(r0), np.uint64(r1)):  # unsigned: no wraparound test (numerics)
        x, y, z = pos[0, i], pos[1, i], pos[2, i]
        i0, _, _, j0, _, _, k0, _, _ = point_weights(sdf, x, y, z, lo, inv_h, True)
        if far[np.uint64(i0), np.uint64(j0), np.uint64(k0)] != 0:
            wall_d[i] = reach
            wall_n[0, i] = 0.0
            wall_n[1, i] = 0.0
            wall_n[2, i] = 0.0
            continue
        d, gx, gy, gz = sample_scalar_gradient(sdf, x, y, z, lo, inv_h)
        wall_d[i] = d
        norm = math.sqrt(gx * gx + gy * gy + gz * gz)
        if norm > 0.0:
            wall_n[0, i] = gx / norm
            wall_n[1, i] = gy / norm
            wall_n[2, i] = gz / norm
        else:
            wall_n[0, i] = 0.0
            wall_n[1, i] = 0.0
            wall_n[2, i] = 0.0


@njit(**JIT)
def near_wall(wall_d, n, reach, cap, band):
    """Indices of the first n particles with wall_d < reach, ascending, into ``band``; returns their
    count. Then wall_d is capped at ``cap`` (r_e: beyond it the wall terms vanish)."""
    k = 0
    for i in range(n):
        if wall_d[i] < reach:
            band[k] = i
            k += 1
        wall_d[i] = min(wall_d[i], cap)
    return k


@njit(**JIT)
def gather_points(pos, idx, k, points):
    """points[m] = position of particle idx[m] for m < k, as float64 (k, 3) rows (for the terrain)."""
    for m in range(k):
        for a in range(3):
            points[m, a] = pos[a, idx[m]]


@njit(**JIT)
def push_out(pos, vel, idx, dist, normal, d_min, restitution, wall_d, wall_n):
    """Move particles idx[k] closer than d_min to the solid (exact distance dist[k], normal[k]) out along
    the normal to distance d_min; remove (restitution 0) or reflect their velocity into the wall.
    Records the exact wall distance (after the move) and normal. Returns how many were moved."""
    moved = 0
    for k in range(idx.shape[0]):
        i = idx[k]
        d = dist[k]
        nx, ny, nz = normal[k, 0], normal[k, 1], normal[k, 2]
        if d < d_min:
            s = d_min - d
            pos[0, i] += s * nx
            pos[1, i] += s * ny
            pos[2, i] += s * nz
            vn = vel[0, i] * nx + vel[1, i] * ny + vel[2, i] * nz
            if vn < 0.0:
                f = (1.0 + restitution) * vn
                vel[0, i] -= f * nx
                vel[1, i] -= f * ny
                vel[2, i] -= f * nz
            d = d_min
            moved += 1
        wall_d[i] = d
        wall_n[0, i] = nx
        wall_n[1, i] = ny
        wall_n[2, i] = nz
    return moved


@njit(**JIT)
def _poly6_slab(z, a):
    """∫_0^z (a − ζ²)⁴ dζ."""
    z2 = z * z
    return z * (a**4 - 4.0 * a**3 * z2 / 3.0 + 6.0 * a * a * z2 * z2 / 5.0 - 4.0 * a * z2**3 / 7.0 + z2**4 / 9.0)


@njit(**JIT)
def wall_density_fraction(d, re):
    """Ψ(d): share of ∫W_d dV lying beyond a plane at distance d (0 ≤ d ≤ r_e), for the poly6 kernel:
    Ψ(d) = 315/(256 r_e^9) ∫_d^{r_e} (r_e² − z²)⁴ dz; Ψ(0) = 1/2, Ψ(r_e) = 0."""
    if d >= re:
        return 0.0
    if d < 0.0:
        d = 0.0
    a = re * re
    return 315.0 / (256.0 * re**9) * (_poly6_slab(re, a) - _poly6_slab(d, a))


@njit(**JIT)
def wall_pressure_integral(d, re):
    """Φ(d) = ∫ over the wall plane of the spiky kernel W_p = 15/(π r_e^6)(r_e − r)³ at distance d:
    the wall's pressure push is (p_i/ρ_i) Φ(d) n (eq 12 with the wall as a continuum of ρ0 at p_i)."""
    if d >= re:
        return 0.0
    if d < 0.0:
        d = 0.0
    q = re - d
    return 30.0 / re**6 * (re * q**4 / 4.0 - q**5 / 5.0)


# -- removal (A2) ------------------------------------------------------------------------------------

KEEP, BASIN, DOMAIN, SOLID = 0, 1, 2, 3  # fate of a particle at the end of a step


@njit(**JIT)
def mark_removals(pos, n, removal_level, lo, hi, fate):
    """fate of the first n particles: SOLID stays (set by the caller), else BASIN below the removal
    level, else DOMAIN outside lo..hi (a non-finite position is outside), else KEEP.
    Returns (basin, domain) counts."""
    basin = 0
    domain = 0
    for i in range(n):
        if fate[i] == SOLID:
            continue
        x, y, z = pos[0, i], pos[1, i], pos[2, i]
        if z < removal_level:
            fate[i] = BASIN
            basin += 1
        elif not (lo[0] <= x <= hi[0] and lo[1] <= y <= hi[1] and lo[2] <= z <= hi[2]):
            fate[i] = DOMAIN
            domain += 1
        else:
            fate[i] = KEEP
    return basin, domain


@threaded(rows=lambda order, n, *_: n)
def reorder(r0, r1, order, n, pos, vel, ids, wall_d, wall_n, pos_to, vel_to, ids_to, wall_d_to, wall_n_to):
    """Particle k of the sorted order is particle order[k]: the per-particle data that outlive the step
    (and this step's wall terms), gathered into the second buffers for k < n."""
    for k in range(np.uint64(r0), np.uint64(r1)):  # unsigned indices: no wraparound test (numerics)
        i = np.uint64(order[k])
        for a in range(3):
            pos_to[a, k] = pos[a, i]
            vel_to[a, k] = vel[a, i]
            wall_n_to[a, k] = wall_n[a, i]
        ids_to[k] = ids[i]
        wall_d_to[k] = wall_d[i]


# -- density (eq 11) and classification (eqs 1–3) -----------------------------------------------------


@threaded(
    rows=lambda pos, lists, *_: lists[1],
    split=lambda threads, pos, lists, *_: pair_cuts(threads, lists),
    **PAIR_FLAGS,
)
def density(r0, r1, pos, lists, mass, re, c_density, rho0, wall_d, rho, n_neighbours):
    """eq 11: ρ_i = Σ_j m W_d(x_i − x_j) (self included), plus the wall's share ρ0 Ψ(d_i); n_neighbours
    counts j ≠ i within r_e. ``lists``: :meth:`.neighbours.CellSearch.lists`; the rows are its occupied
    cells, each particle's sum runs over its cell's block."""
    cells, _, cell_start, dims, _, widest = lists
    re2 = np.float32(re * re)
    zero = np.float32(0.0)
    buf = np.empty((3, MAX_LAYERS * (widest + LANES)), np.float32)  # the chunk's copy of a line's layers
    runs, layer_start = np.empty((9 * MAX_LAYERS, 2), np.int64), np.empty(MAX_LAYERS + 1, np.int64)
    bx, by, bz = buf[0], buf[1], buf[2]
    q = r0
    while q < r1:
        end = line_end(cells, q, r1, dims[0])
        i_lo, layers = line_runs(cells[q], cells[end - 1], cell_start, dims, runs)
        copy_positions(pos, runs, layers, buf, layer_start)
        for line_q in range(q, end):
            c = cells[line_q]
            a, b = layer_range(c, i_lo, dims[0], layer_start)  # unsigned, whole vectors (padded)
            for i in range(np.uint64(cell_start[c]), np.uint64(cell_start[c + 1])):
                xi, yi, zi = pos[0, i], pos[1, i], pos[2, i]
                s = zero
                count = 0
                for k in range(a, b):
                    dx = xi - bx[k]
                    dy = yi - by[k]
                    dz = zi - bz[k]
                    w = max(re2 - (dx * dx + dy * dy + dz * dz), zero)
                    s += w * w * w
                    count += 1 if w > zero else 0
                rho[i] = mass * c_density * s + rho0 * wall_density_fraction(wall_d[i], re)
                n_neighbours[i] = count - 1
        q = end


@njit(**JIT)
def classify(rho, n, rho_main, alpha_sur, alpha_iso, cls):
    """eqs 1–3: 0 main (ρ ≥ α_sur ρ_main), 1 free surface (α_iso ρ_main ≤ ρ < α_sur ρ_main),
    2 isolated (ρ < α_iso ρ_main)."""
    sur = alpha_sur * rho_main
    iso = alpha_iso * rho_main
    for i in range(n):
        r = rho[i]
        cls[i] = 0 if r >= sur else (1 if r >= iso else 2)


# -- accelerations (eqs 12–16) ------------------------------------------------------------------------


@njit(**JIT)
def pressure_terms(rho, n, gas_k, rho0, inv_rho, pressure):
    """eq 14: p = k (ρ − ρ0) for ρ ≥ ρ0, else 0; returns 1/ρ and p per particle."""
    for i in range(n):
        r = rho[i]
        inv_rho[i] = 1.0 / r
        pressure[i] = gas_k * max(r - rho0, 0.0)


@threaded(
    rows=lambda pos, vel, inv_rho, pressure, lists, *_: lists[1],
    split=lambda threads, pos, vel, inv_rho, pressure, lists, *_: pair_cuts(threads, lists),
    **PAIR_FLAGS,
)
def sph_acceleration(r0, r1, pos, vel, inv_rho, pressure, lists, mass, re, c_grad, nu, gravity, wall_d, wall_n, acc):
    """a_i = −∇p_i/ρ_i + ν∇²u_i + f_i, with (p and 1/ρ from :func:`pressure_terms`)
    eq 12: ∇p_i = Σ_j m (p_i + p_j)/(2 ρ_j) ∇W_p(x_i − x_j)  (the averaged pressure);
    eq 13: ν∇²u_i = ν Σ_j m (u_j − u_i)/ρ_j ∇²W_v(x_i − x_j);
    eq 15: f = g (the air resistance of eq 16 is added by :func:`air_drag`);
    the wall (signed distance d, normal n) pushes with (p_i/ρ_i) Φ(d) n.
    Branch-free: q = max(r_e − r, 0) vanishes outside the support, and the self term vanishes
    because r_ii = 0. The rows are the occupied cells of ``lists``, each particle's sums run over its
    cell's block (as in :func:`density`)."""
    cells, _, cell_start, dims, _, widest = lists
    ref = np.float32(re)
    zero, half, one = np.float32(0.0), np.float32(0.5), np.float32(1.0)
    tiny = np.float32(1e-12) * ref * ref
    scale_v = nu * mass * c_grad
    buf = np.empty((8, MAX_LAYERS * (widest + LANES)), np.float32)  # the chunk's copy of a line's layers
    runs, layer_start = np.empty((9 * MAX_LAYERS, 2), np.int64), np.empty(MAX_LAYERS + 1, np.int64)
    bx, by, bz, bu, bv, bw, binv, bp = buf[0], buf[1], buf[2], buf[3], buf[4], buf[5], buf[6], buf[7]
    q = r0
    while q < r1:
        end = line_end(cells, q, r1, dims[0])
        i_lo, layers = line_runs(cells[q], cells[end - 1], cell_start, dims, runs)
        copy_particles(pos, vel, inv_rho, pressure, runs, layers, buf, layer_start)
        for line_q in range(q, end):
            c = cells[line_q]
            a, b = layer_range(c, i_lo, dims[0], layer_start)  # unsigned, whole vectors (padded)
            for i in range(np.uint64(cell_start[c]), np.uint64(cell_start[c + 1])):
                xi, yi, zi = pos[0, i], pos[1, i], pos[2, i]
                ux, uy, uz = vel[0, i], vel[1, i], vel[2, i]
                p_i = pressure[i]  # p itself: from p/ρ · ρ, LLVM's reassociation put a divide in the loop below
                gpx = gpy = gpz = lvx = lvy = lvz = zero  # ∇p and ∇²u sums
                for k in range(a, b):
                    dx = xi - bx[k]
                    dy = yi - by[k]
                    dz = zi - bz[k]
                    r2 = dx * dx + dy * dy + dz * dz + tiny
                    inv_r = one / math.sqrt(r2)  # one reciprocal square root (r = r² / r): no division
                    r = r2 * inv_r
                    q_ = max(ref - r, zero)
                    # eq 12 with eq 9 (∇W_p = −c q² r_ij / r): the averaged pressure (p_i + p_j)/(2 ρ_j)
                    f = -(p_i + bp[k]) * binv[k] * half * q_ * q_ * inv_r
                    gpx += f * dx
                    gpy += f * dy
                    gpz += f * dz
                    # eq 13 with eq 10 (∇²W_v = c q): (u_j − u_i)/ρ_j
                    g = q_ * binv[k]
                    lvx += g * (bu[k] - ux)
                    lvy += g * (bv[k] - uy)
                    lvz += g * (bw[k] - uz)
                scale_p = -mass * c_grad * inv_rho[i]
                wall = p_i * inv_rho[i] * wall_pressure_integral(wall_d[i], re)
                acc[0, i] = scale_p * gpx + scale_v * lvx + gravity[0] + wall * wall_n[0, i]
                acc[1, i] = scale_p * gpy + scale_v * lvy + gravity[1] + wall * wall_n[1, i]
                acc[2, i] = scale_p * gpz + scale_v * lvz + gravity[2] + wall * wall_n[2, i]
        q = end


@njit(**JIT)
def gravity_only(gravity, n, acc):
    """eq 15 without the air: a = g (the ballistic parcels; :func:`air_drag` adds eq 16)."""
    for i in range(n):
        acc[0, i] = gravity[0]
        acc[1, i] = gravity[1]
        acc[2, i] = gravity[2]


@threaded(rows=lambda pos, vel, n, *_: n)
def air_drag(r0, r1, pos, vel, n, air, lo, inv_h, drag_k, acc, a_drag, rate):
    """eq 16 against the air: a_d = −k_d |u − u_a| (u − u_a), added to ``acc`` and kept in ``a_drag``.

    u_a is the trilinear sample of the cell-centred air velocity ``air`` (nx, ny, nz, 3) [m s-1] on the
    grid of corner ``lo``, held at the outer centres (a (1, 1, 1, 3) zero field is still air).
    ``rate`` receives 2 k_d |u − u_a| [s-1], the largest eigenvalue of −∂a_d/∂u_a: how strongly the
    parcel's drag answers a change of the air velocity (the air side uses it to stay stable).
    """
    for i in range(np.uint64(r0), np.uint64(r1)):  # unsigned: no wraparound test (numerics)
        ua, va, wa = sample_vector(air, pos[0, i], pos[1, i], pos[2, i], lo, inv_h, True)
        wx = vel[0, i] - ua
        wy = vel[1, i] - va
        wz = vel[2, i] - wa
        k = drag_k * math.sqrt(wx * wx + wy * wy + wz * wz)
        a_drag[0, i] = -k * wx
        a_drag[1, i] = -k * wy
        a_drag[2, i] = -k * wz
        acc[0, i] += a_drag[0, i]
        acc[1, i] += a_drag[1, i]
        acc[2, i] += a_drag[2, i]
        rate[i] = 2.0 * k


@njit(**JIT)
def deposit_reaction(pos, n, a_drag, rate, weight, lo, inv_h, momentum, rate_sum, touched, listed, count):
    """The air's share of a half kick: momentum[c] −= weight · a_drag (the reaction of eq 16 [kg m s-1])
    and rate_sum[c] += weight · rate [kg], for each parcel's cell c of the grid (parcels outside it are
    skipped). ``weight`` is the parcel mass times the kick's time [kg s]. Serial in parcel order, so
    the sums are the same bits for any thread count. ``momentum`` (nx, ny, nz, 3), ``rate_sum`` (nx, ny, nz), float64.
    The parcels are sorted by cells of r_e, smaller than a cloud cell: a run of parcels in one cell
    keeps its sums in registers and stores them when the cell changes (the same additions in the same
    order). The cells deposited on are flagged in ``touched`` (cells,) int8 and listed in
    ``listed[:count]``; returns the new count (see :mod:`.reaction`)."""
    nx, ny, nz = rate_sum.shape
    mflat = momentum.reshape(-1, 3)
    rflat = rate_sum.reshape(-1)
    cur = -1
    mx = my = mz = r = 0.0
    for i in range(n):
        cell = flat_cell(pos[0, i], pos[1, i], pos[2, i], lo, inv_h, nx, ny, nz)
        if cell < 0:
            continue
        if cell != cur:
            if cur >= 0:
                c = np.uint64(cur)  # in the grid: unsigned, no wraparound test (numerics)
                mflat[c, 0], mflat[c, 1], mflat[c, 2], rflat[c] = mx, my, mz, r
            cur = cell
            c = np.uint64(cur)
            if touched[c] == 0:
                touched[c] = 1
                listed[count] = cur
                count += 1
            mx, my, mz, r = mflat[c, 0], mflat[c, 1], mflat[c, 2], rflat[c]
        # float64 products, with the JIT off too (numpy would multiply a float32 by a Python float in float32)
        mx -= weight * np.float64(a_drag[0, i])
        my -= weight * np.float64(a_drag[1, i])
        mz -= weight * np.float64(a_drag[2, i])
        r += weight * np.float64(rate[i])
    if cur >= 0:
        c = np.uint64(cur)
        mflat[c, 0], mflat[c, 1], mflat[c, 2], rflat[c] = mx, my, mz, r
    return count


@njit(**JIT)
def clear_cells(listed, count, touched, momentum, rate_sum):
    """Zero the listed cells of ``momentum`` (cells, 3), ``rate_sum`` (cells,) and ``touched``; returns 0."""
    for k in range(count):
        c = np.uint64(listed[k])
        for a in range(3):
            momentum[c, a] = 0.0
        rate_sum[c] = 0.0
        touched[c] = 0
    return 0


@njit(**JIT)
def cell_means(listed, count, total, per, out):
    """out[c] = float32(total[c] · per) in the listed cells of ``total`` (cells, m) float64; ``out``
    (cells, m) float32 is zero elsewhere, as ``total`` is."""
    for k in range(count):
        c = np.uint64(listed[k])
        for a in range(total.shape[1]):
            out[c, a] = np.float32(total[c, a] * per)


@njit(**JIT)
def gather_class(pos, vel, ids, cls, n, which, out_ids, out_pos, out_vel):
    """The parcels of class ``which`` among the first n, in their order: ids, and positions and
    velocities as (m, 3) rows (from the (3, n) columns); returns m. One pass instead of numpy's masked
    copies and transposes (7.7 ms at paper scale, 120k isolated parcels of 259k, for the stream's outputs)."""
    m = 0
    for i in range(n):
        if cls[i] == which:
            out_ids[m] = ids[i]
            for a in range(3):
                out_pos[m, a] = pos[a, i]
                out_vel[m, a] = vel[a, i]
            m += 1
    return m


# -- time integration (velocity Verlet: kick, drift, forces, kick) ------------------------------------


@njit(**JIT)
def kick(vel, acc, n, dt):
    """u += a dt (a half kick when called with dt/2)."""
    for a in range(3):
        for i in range(n):
            vel[a, i] += acc[a, i] * dt


@njit(**JIT)
def drift(pos, vel, n, dt):
    """x += u dt."""
    for a in range(3):
        for i in range(n):
            pos[a, i] += vel[a, i] * dt


@njit(**JIT)
def max_norms(vel, acc, n):
    """(max |u|, max |a|) over the first n particles."""
    v2 = 0.0
    a2 = 0.0
    for i in range(n):
        s = vel[0, i] * vel[0, i] + vel[1, i] * vel[1, i] + vel[2, i] * vel[2, i]
        t = acc[0, i] * acc[0, i] + acc[1, i] * acc[1, i] + acc[2, i] * acc[2, i]
        if s > v2:
            v2 = s
        if t > a2:
            a2 = t
    return math.sqrt(v2), math.sqrt(a2)


# -- setup helpers (float64, run once) ----------------------------------------------------------------


def lattice_kernel_sum(ratio: float) -> float:
    """Σ over a simple cubic lattice of spacing 1 of (r_e² − r²)³ with r_e = ratio: the density of a
    lattice of spacing s is m · c_density · s^6 · this sum."""
    n = int(np.ceil(ratio))
    k = np.arange(-n, n + 1, dtype=np.float64)
    r2 = k[:, None, None] ** 2 + k[None, :, None] ** 2 + k[None, None, :] ** 2
    w = np.clip(ratio * ratio - r2, 0.0, None)
    return float(np.sum(w**3))


THREADED = (wall_distance, reorder, density, sph_acceleration, air_drag)  # with neighbours.THREADED: what threads
