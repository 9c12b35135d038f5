"""Numba kernels of the water stream: arrays and scalars in, preallocated arrays out.

Particle arrays are float32 (positions, velocities, accelerations, densities) stored component-major,
shape (3, n), so that the neighbour loops read contiguous rows and vectorise; see the component's
docstring for why float32. Every physical constant arrives as an argument. Sums over neighbours are
gathers (each particle accumulates its own sum in a fixed order), so results do not depend on the
thread count. The two neighbour loops come as a serial and a ``_parallel`` kernel around one inlined
per-cell body (threads pay only for large particle counts); the light O(n) kernels are serial.

Kernels of the paper (Mukai et al., section 4.1), with r_e the radius of influence and r = |r_ij|:
    W_d(r)   = 315 / (64 π r_e^9) (r_e² − r²)³            eq 8  (density, poly6)
    ∇W_p(r)  = −45 / (π r_e^6) (r_e − r)² r_ij / r        eq 9  (pressure, spiky gradient)
    ∇²W_v(r) =  45 / (π r_e^6) (r_e − r)                  eq 10 (viscosity, Laplacian)
The callers pass ``c_density`` = 315/(64π r_e^9) and ``c_grad`` = 45/(π r_e^6).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from kegon.framework.numerics import flat_cell, sample_vector

# Reassociation (to vectorise the neighbour sums) without approximate functions (no 'afn', 'arcp'):
# sqrt and division stay correctly rounded.
_FAST = {"nnan", "ninf", "nsz", "reassoc", "contract"}

# -- cell list ---------------------------------------------------------------------------------------


@njit(cache=True)
def bounds(pos):
    """Component-wise min and max of (3, n) positions."""
    lo = np.empty(3, np.float64)
    hi = np.empty(3, np.float64)
    for a in range(3):
        lo[a] = np.inf
        hi[a] = -np.inf
    for a in range(3):
        for i in range(pos.shape[1]):
            v = pos[a, i]
            if v < lo[a]:
                lo[a] = v
            if v > hi[a]:
                hi[a] = v
    return lo, hi


@njit(cache=True)
def cell_keys(pos, keep, lo, inv_cell, dims, keys):
    """Linear cell index (x fastest) of each particle; removed particles (keep False) get n_cells."""
    nx, ny, nz = dims[0], dims[1], dims[2]
    n_cells = nx * ny * nz
    for i in range(pos.shape[1]):
        if not keep[i]:
            keys[i] = n_cells
            continue
        ix = min(max(int((pos[0, i] - lo[0]) * inv_cell), 0), nx - 1)
        iy = min(max(int((pos[1, i] - lo[1]) * inv_cell), 0), ny - 1)
        iz = min(max(int((pos[2, i] - lo[2]) * inv_cell), 0), nz - 1)
        keys[i] = ix + nx * (iy + ny * iz)


@njit(cache=True)
def counting_sort(keys, n_cells, order, cell_start):
    """Stable counting sort by cell: ``order`` lists particles by cell, ``cell_start`` (n_cells+2) the
    first sorted slot of each cell (the extra bucket n_cells collects removed particles)."""
    cell_start[:] = 0
    for i in range(keys.shape[0]):
        cell_start[keys[i] + 1] += 1
    for c in range(n_cells + 1):
        cell_start[c + 1] += cell_start[c]
    fill = cell_start[:-1].copy()
    for i in range(keys.shape[0]):
        k = keys[i]
        order[fill[k]] = i
        fill[k] += 1


# -- boundary from the terrain's signed distance -----------------------------------------------------


@njit(cache=True)
def sample_grid(pos, grid, lo, inv_h, out, grad):
    """Trilinear interpolation of a cell-centred grid (the signed distance) at (3, n) positions,
    clamped at the outer centres, with the normalised gradient of the interpolant (the normal)."""
    nx, ny, nz = grid.shape
    for i in range(pos.shape[1]):
        fx = min(max((pos[0, i] - lo[0]) * inv_h[0] - 0.5, 0.0), nx - 1.0)
        fy = min(max((pos[1, i] - lo[1]) * inv_h[1] - 0.5, 0.0), ny - 1.0)
        fz = min(max((pos[2, i] - lo[2]) * inv_h[2] - 0.5, 0.0), nz - 1.0)
        ix = min(int(fx), nx - 2)
        iy = min(int(fy), ny - 2)
        iz = min(int(fz), nz - 2)
        tx = fx - ix
        ty = fy - iy
        tz = fz - iz
        g000 = grid[ix, iy, iz]
        g100 = grid[ix + 1, iy, iz]
        g010 = grid[ix, iy + 1, iz]
        g110 = grid[ix + 1, iy + 1, iz]
        g001 = grid[ix, iy, iz + 1]
        g101 = grid[ix + 1, iy, iz + 1]
        g011 = grid[ix, iy + 1, iz + 1]
        g111 = grid[ix + 1, iy + 1, iz + 1]
        c00 = g000 + (g100 - g000) * tx
        c10 = g010 + (g110 - g010) * tx
        c01 = g001 + (g101 - g001) * tx
        c11 = g011 + (g111 - g011) * tx
        c0 = c00 + (c10 - c00) * ty
        c1 = c01 + (c11 - c01) * ty
        out[i] = c0 + (c1 - c0) * tz
        gz = (c1 - c0) * inv_h[2]
        gy = ((c10 - c00) * (1 - tz) + (c11 - c01) * tz) * inv_h[1]
        dx0 = (g100 - g000) * (1 - ty) + (g110 - g010) * ty
        dx1 = (g101 - g001) * (1 - ty) + (g111 - g011) * ty
        gx = (dx0 * (1 - tz) + dx1 * tz) * inv_h[0]
        norm = math.sqrt(gx * gx + gy * gy + gz * gz)
        if norm > 0.0:
            grad[0, i] = gx / norm
            grad[1, i] = gy / norm
            grad[2, i] = gz / norm
        else:
            grad[0, i] = 0.0
            grad[1, i] = 0.0
            grad[2, i] = 0.0


@njit(cache=True)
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


@njit(cache=True, inline="always")
def _poly6_slab(z, a):
    """∫_0^z (a − ζ²)⁴ dζ."""
    z2 = z * z
    return z * (a ** 4 - 4.0 * a ** 3 * z2 / 3.0 + 6.0 * a * a * z2 * z2 / 5.0
                - 4.0 * a * z2 ** 3 / 7.0 + z2 ** 4 / 9.0)


@njit(cache=True)
def wall_density_fraction(d, re):
    """Ψ(d): share of ∫W_d dV lying beyond a plane at distance d (0 ≤ d ≤ r_e), for the poly6 kernel:
    Ψ(d) = 315/(256 r_e^9) ∫_d^{r_e} (r_e² − z²)⁴ dz; Ψ(0) = 1/2, Ψ(r_e) = 0."""
    if d >= re:
        return 0.0
    if d < 0.0:
        d = 0.0
    a = re * re
    return 315.0 / (256.0 * re ** 9) * (_poly6_slab(re, a) - _poly6_slab(d, a))


@njit(cache=True)
def wall_pressure_integral(d, re):
    """Φ(d) = ∫ over the wall plane of the spiky kernel W_p = 15/(π r_e^6)(r_e − r)³ at distance d:
    the wall's pressure push is (p_i/ρ_i) Φ(d) n (eq 12 with the wall as a continuum of ρ0 at p_i)."""
    if d >= re:
        return 0.0
    if d < 0.0:
        d = 0.0
    q = re - d
    return 30.0 / re ** 6 * (re * q ** 4 / 4.0 - q ** 5 / 5.0)


# -- density and classification ---------------------------------------------------------------------


@njit(cache=True, inline="always")
def _cell_of(key, nx, ny):
    ix = key % nx
    r = key // nx
    return ix, r % ny, r // ny


@njit(cache=True)
def classify(rho, rho_main, alpha_sur, alpha_iso, cls):
    """eqs 1–3: 0 main (ρ ≥ α_sur ρ_main), 1 free surface (α_iso ρ_main ≤ ρ < α_sur ρ_main),
    2 isolated (ρ < α_iso ρ_main)."""
    sur = alpha_sur * rho_main
    iso = alpha_iso * rho_main
    for i in range(rho.shape[0]):
        r = rho[i]
        cls[i] = 0 if r >= sur else (1 if r >= iso else 2)


# -- accelerations ------------------------------------------------------------------------------------


@njit(cache=True)
def pressure_terms(rho, gas_k, rho0, inv_rho, p_over_rho):
    """eq 14: p = k (ρ − ρ0) for ρ ≥ ρ0, else 0; returns 1/ρ and p/ρ per particle."""
    for i in range(rho.shape[0]):
        r = rho[i]
        inv_rho[i] = 1.0 / r
        p_over_rho[i] = gas_k * max(r - rho0, 0.0) / r


@njit(cache=True)
def gravity_only(gravity, acc):
    """eq 15 without the air: a = g (the ballistic parcels; :func:`air_drag` adds eq 16)."""
    for i in range(acc.shape[1]):
        acc[0, i] = gravity[0]
        acc[1, i] = gravity[1]
        acc[2, i] = gravity[2]


@njit(cache=True)
def air_drag(pos, vel, air, lo, inv_h, drag_k, acc, a_drag, rate):
    """eq 16 against the air: a_d = −k_d |u − u_a| (u − u_a), added to ``acc`` and kept in ``a_drag``.

    u_a is the trilinear sample of the cell-centred air velocity ``air`` (nx, ny, nz, 3) [m s-1] on the
    grid of corner ``lo``, held at the outer centres (a (1, 1, 1, 3) zero field is still air).
    ``rate`` receives 2 k_d |u − u_a| [s-1], the largest eigenvalue of −∂a_d/∂u_a: how strongly the
    parcel's drag answers a change of the air velocity (the air side uses it to stay stable).
    """
    for i in range(vel.shape[1]):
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


@njit(cache=True)
def deposit_reaction(pos, a_drag, rate, weight, lo, inv_h, momentum, rate_sum):
    """The air's share of a half kick: momentum[c] −= weight · a_drag (the reaction of eq 16 [kg m s-1])
    and rate_sum[c] += weight · rate [kg], for each parcel's cell c of the grid (parcels outside it are
    skipped). ``weight`` is the parcel mass times the kick's time [kg s]. Serial in parcel order, so
    the sums are the same bits for any thread count. ``momentum`` (nx, ny, nz, 3), ``rate_sum`` (nx, ny, nz)."""
    nx, ny, nz = rate_sum.shape
    mflat = momentum.reshape(-1, 3)
    rflat = rate_sum.reshape(-1)
    for i in range(pos.shape[1]):
        c = flat_cell(pos[0, i], pos[1, i], pos[2, i], lo, inv_h, nx, ny, nz)
        if c < 0:
            continue
        mflat[c, 0] -= weight * a_drag[0, i]
        mflat[c, 1] -= weight * a_drag[1, i]
        mflat[c, 2] -= weight * a_drag[2, i]
        rflat[c] += weight * rate[i]


# -- time integration (velocity Verlet: kick, drift, forces, kick) ------------------------------------


@njit(cache=True)
def kick(vel, acc, dt):
    """u += a dt (a half kick when called with dt/2)."""
    for a in range(3):
        for i in range(vel.shape[1]):
            vel[a, i] += acc[a, i] * dt


@njit(cache=True)
def drift(pos, vel, dt):
    """x += u dt."""
    for a in range(3):
        for i in range(pos.shape[1]):
            pos[a, i] += vel[a, i] * dt


@njit(cache=True)
def max_norms(vel, acc):
    """(max |u|, max |a|) over particles."""
    v2 = 0.0
    a2 = 0.0
    for i in range(vel.shape[1]):
        s = vel[0, i] * vel[0, i] + vel[1, i] * vel[1, i] + vel[2, i] * vel[2, i]
        t = acc[0, i] * acc[0, i] + acc[1, i] * acc[1, i] + acc[2, i] * acc[2, i]
        if s > v2:
            v2 = s
        if t > a2:
            a2 = t
    return math.sqrt(v2), math.sqrt(a2)


# -- neighbour loops, blocked by cell ----------------------------------------------------------------
# Particles are sorted by cell (cells of r_e, x fastest), so the 27 cells around a cell are 9
# contiguous x-runs. For each occupied cell the candidates (those within r_e of the cell's box) are
# copied once into a small contiguous buffer (it stays in L1), and every particle of the cell loops
# over that buffer: a long, branch-free float32 loop that vectorises. Each particle's sum runs over
# the buffer in a fixed order. Cells have size r_e and corner ``lo``.


@njit(inline="always")
def _block_size(c, cell_start, nx, ny, nz):
    """Number of particles in the 27 cells around cell c."""
    ix, iy, iz = _cell_of(c, nx, ny)
    x0 = max(ix - 1, 0)
    x1 = min(ix + 1, nx - 1)
    m = 0
    for cz in range(max(iz - 1, 0), min(iz + 2, nz)):
        for cy in range(max(iy - 1, 0), min(iy + 2, ny)):
            base = nx * (cy + ny * cz)
            m += cell_start[base + x1 + 1] - cell_start[base + x0]
    return m


@njit(inline="always")
def _block_candidates(c, cell_start, nx, ny, nz, pos, lo, re, idx):
    """Indices of the particles of the 27 cells around cell c that lie closer than r_e (+1e-5 r_e) to
    the box of cell c: every neighbour of every particle of c, and ~1/4 fewer candidates than the 27
    cells. Written to idx[:m]; returns m."""
    ix, iy, iz = _cell_of(c, nx, ny)
    bx0 = lo[0] + ix * re
    by0 = lo[1] + iy * re
    bz0 = lo[2] + iz * re
    reach = re * (1.0 + 1e-5)
    reach2 = reach * reach
    x0 = max(ix - 1, 0)
    x1 = min(ix + 1, nx - 1)
    m = 0
    for cz in range(max(iz - 1, 0), min(iz + 2, nz)):
        for cy in range(max(iy - 1, 0), min(iy + 2, ny)):
            base = nx * (cy + ny * cz)
            for j in range(cell_start[base + x0], cell_start[base + x1 + 1]):
                gx = max(bx0 - pos[0, j], pos[0, j] - (bx0 + re), 0.0)
                gy = max(by0 - pos[1, j], pos[1, j] - (by0 + re), 0.0)
                gz = max(bz0 - pos[2, j], pos[2, j] - (bz0 + re), 0.0)
                if gx * gx + gy * gy + gz * gz < reach2:
                    idx[m] = j
                    m += 1
    return m


@njit(inline="always", fastmath=_FAST)
def _density_cell(c, pos, cell_start, nx, ny, nz, lo, mass, re, c_density, rho0, wall_d, rho, n_neighbours):
    idx = np.empty(_block_size(c, cell_start, nx, ny, nz), np.int64)
    m = _block_candidates(c, cell_start, nx, ny, nz, pos, lo, re, idx)
    buf = np.empty((3, m), np.float32)
    for k in range(m):
        j = idx[k]
        buf[0, k] = pos[0, j]
        buf[1, k] = pos[1, j]
        buf[2, k] = pos[2, j]
    bx, by, bz = buf[0], buf[1], buf[2]
    re2 = np.float32(re * re)
    zero = np.float32(0.0)
    for i in range(cell_start[c], cell_start[c + 1]):
        xi, yi, zi = pos[0, i], pos[1, i], pos[2, i]
        s = zero
        count = 0
        for k in range(m):
            dx = xi - bx[k]
            dy = yi - by[k]
            dz = zi - bz[k]
            w = max(re2 - (dx * dx + dy * dy + dz * dz), zero)
            s += w * w * w
            count += 1 if w > zero else 0
        rho[i] = mass * c_density * s + rho0 * wall_density_fraction(wall_d[i], re)
        n_neighbours[i] = count - 1


_DENSITY_DOC = """eq 11: ρ_i = Σ_j m W_d(x_i − x_j) (self included), plus the wall's share ρ0 Ψ(d_i);
    n_neighbours counts j ≠ i within r_e. ``cells`` lists the occupied cells, ``lo`` is the corner of
    the cell grid (cells of size r_e)."""


@njit(cache=True, fastmath=_FAST)
def density(pos, cells, cell_start, dims, lo, mass, re, c_density, rho0, wall_d, rho, n_neighbours):
    for k in range(cells.shape[0]):
        _density_cell(cells[k], pos, cell_start, dims[0], dims[1], dims[2], lo, mass, re, c_density, rho0,
                      wall_d, rho, n_neighbours)


@njit(cache=True, parallel=True, fastmath=_FAST)
def density_parallel(pos, cells, cell_start, dims, lo, mass, re, c_density, rho0, wall_d, rho, n_neighbours):
    for k in prange(cells.shape[0]):
        _density_cell(cells[k], pos, cell_start, dims[0], dims[1], dims[2], lo, mass, re, c_density, rho0,
                      wall_d, rho, n_neighbours)


density.__doc__ = density_parallel.__doc__ = _DENSITY_DOC


@njit(inline="always", fastmath=_FAST)
def _sph_cell(c, pos, vel, inv_rho, p_over_rho, cell_start, nx, ny, nz, lo, mass, re, c_grad, nu, gravity,
              wall_d, wall_n, acc):
    idx = np.empty(_block_size(c, cell_start, nx, ny, nz), np.int64)
    m = _block_candidates(c, cell_start, nx, ny, nz, pos, lo, re, idx)
    buf = np.empty((8, m), np.float32)
    for k in range(m):
        j = idx[k]
        for a in range(3):
            buf[a, k] = pos[a, j]
            buf[3 + a, k] = vel[a, j]
        buf[6, k] = inv_rho[j]
        buf[7, k] = p_over_rho[j]
    bx, by, bz, bu, bv, bw, binv, bpr = buf[0], buf[1], buf[2], buf[3], buf[4], buf[5], buf[6], buf[7]
    ref = np.float32(re)
    zero = np.float32(0.0)
    half = np.float32(0.5)
    one = np.float32(1.0)
    tiny = np.float32(1e-12) * ref * ref
    scale_v = nu * mass * c_grad
    for i in range(cell_start[c], cell_start[c + 1]):
        xi, yi, zi = pos[0, i], pos[1, i], pos[2, i]
        ux, uy, uz = vel[0, i], vel[1, i], vel[2, i]
        p_i = p_over_rho[i] / inv_rho[i]
        gpx = zero
        gpy = zero
        gpz = zero
        lvx = zero
        lvy = zero
        lvz = zero
        for k in range(m):
            dx = xi - bx[k]
            dy = yi - by[k]
            dz = zi - bz[k]
            r2 = dx * dx + dy * dy + dz * dz + tiny
            r = math.sqrt(r2)
            q = max(ref - r, zero)
            # eq 12 with eq 9 (∇W_p = −c q² r_ij / r): the averaged pressure (p_i + p_j)/(2 ρ_j)
            f = -(p_i * binv[k] + bpr[k]) * half * q * q / r
            gpx += f * dx
            gpy += f * dy
            gpz += f * dz
            # eq 13 with eq 10 (∇²W_v = c q): (u_j − u_i)/ρ_j
            g = q * binv[k]
            lvx += g * (bu[k] - ux)
            lvy += g * (bv[k] - uy)
            lvz += g * (bw[k] - uz)
        scale_p = -mass * c_grad * inv_rho[i]
        wall = p_over_rho[i] * wall_pressure_integral(wall_d[i], re)
        acc[0, i] = scale_p * gpx + scale_v * lvx + gravity[0] + wall * wall_n[0, i]
        acc[1, i] = scale_p * gpy + scale_v * lvy + gravity[1] + wall * wall_n[1, i]
        acc[2, i] = scale_p * gpz + scale_v * lvz + gravity[2] + wall * wall_n[2, i]


_SPH_DOC = """a_i = −∇p_i/ρ_i + ν∇²u_i + f_i, with (p and 1/ρ from :func:`pressure_terms`)
    eq 12: ∇p_i = Σ_j m (p_i + p_j)/(2 ρ_j) ∇W_p(x_i − x_j)  (the averaged pressure);
    eq 13: ν∇²u_i = ν Σ_j m (u_j − u_i)/ρ_j ∇²W_v(x_i − x_j);
    eq 15: f = g (the air resistance of eq 16 is added by :func:`air_drag`);
    the wall (signed distance d, normal n) pushes with (p_i/ρ_i) Φ(d) n.
    Branch-free: q = max(r_e − r, 0) vanishes outside the support, and the self term vanishes
    because r_ii = 0."""


@njit(cache=True, fastmath=_FAST)
def sph_acceleration(pos, vel, inv_rho, p_over_rho, cells, cell_start, dims, lo, mass, re, c_grad, nu, gravity,
                     wall_d, wall_n, acc):
    for k in range(cells.shape[0]):
        _sph_cell(cells[k], pos, vel, inv_rho, p_over_rho, cell_start, dims[0], dims[1], dims[2], lo, mass, re,
                  c_grad, nu, gravity, wall_d, wall_n, acc)


@njit(cache=True, parallel=True, fastmath=_FAST)
def sph_acceleration_parallel(pos, vel, inv_rho, p_over_rho, cells, cell_start, dims, lo, mass, re, c_grad, nu,
                              gravity, wall_d, wall_n, acc):
    for k in prange(cells.shape[0]):
        _sph_cell(cells[k], pos, vel, inv_rho, p_over_rho, cell_start, dims[0], dims[1], dims[2], lo, mass, re,
                  c_grad, nu, gravity, wall_d, wall_n, acc)


sph_acceleration.__doc__ = sph_acceleration_parallel.__doc__ = _SPH_DOC


# -- setup helpers (float64, run once) ----------------------------------------------------------------


def lattice_kernel_sum(ratio: float) -> float:
    """Σ over a simple cubic lattice of spacing 1 of (r_e² − r²)³ with r_e = ratio: the density of a
    lattice of spacing s is m · c_density · s^6 · this sum."""
    n = int(np.ceil(ratio))
    k = np.arange(-n, n + 1, dtype=np.float64)
    r2 = k[:, None, None] ** 2 + k[None, :, None] ** 2 + k[None, None, :] ** 2
    w = np.clip(ratio * ratio - r2, 0.0, None)
    return float(np.sum(w ** 3))
