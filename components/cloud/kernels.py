"""Numba kernels of the cloud's forces (steps 1–2), viscosity (step 4), projection (steps 5–6), cloud
density (B4–B5) and setup. Arrays and scalars in, results into preallocated arrays.

Layout (a MAC grid, see ``model``): cell arrays ``(nx, ny, nz)``; face arrays ``u (nx+1, ny, nz)``,
``v (nx, ny+1, nz)``, ``w (nx, ny, nz+1)``. The projection's φ is a *padded* cell array
``(nx+2, ny+2, nz+2)`` (see ``pressure_kernels``). Every loop kernel is a
:func:`~kegon.framework.numerics.threaded` kernel over the rows [r0, r1) of its outer index, called with
its number of items first.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from kegon.framework.numerics import FAST, JIT, MAX, STENCIL_FROM, STREAMING_FROM, SUM, threaded

# ------------------------------------------------------------------------------------------------
# Masks, sources and forces (steps 1 and 2, B4)


@njit(**JIT)
def _cell_before(i, j, k, axis):
    """The cell on the low side of face (i, j, k) along ``axis`` (the high side is cell (i, j, k));
    an index of -1 where the face is on the box's low boundary."""
    il, jl, kl = np.int64(i), np.int64(j), np.int64(k)
    if axis == 0:
        il = il - 1
    elif axis == 1:
        jl = jl - 1
    else:
        kl = kl - 1
    return il, jl, kl


def _blend_rows(q, axis, count, spray, weight, open_face, lo, hi):
    return max(min(hi[0] + 1, q.shape[0]) - lo[0], 0)


@threaded(rows=_blend_rows, parallel_from=STREAMING_FROM)
def blend_spray_velocity(r0, r1, q, axis, count, spray, weight, open_face, lo, hi):
    """Step 1 (u0): faces that border a voxel holding spray take the spray's mean velocity.

    A face between cells L and R: target = mean spray velocity (component ``axis``) of those of L, R with
    count > 0; q <- q + weight (target - q). Only open faces change. ``lo``, ``hi`` (int64 (3,)) bound
    the cells holding spray (hi exclusive): faces outside that box are not visited.
    """
    _, fy, fz = q.shape
    nx, ny, nz = count.shape
    j_end = min(hi[1] + 1, fy)
    k_end = min(hi[2] + 1, fz)
    for i in range(lo[0] + r0, lo[0] + r1):
        for j in range(lo[1], j_end):
            for k in range(lo[2], k_end):
                if open_face[i, j, k] == 0.0:
                    continue
                il, jl, kl = _cell_before(i, j, k, axis)  # the face's cells: (il, jl, kl) and (i, j, k)
                total = 0.0
                nfound = 0
                if il >= 0 and jl >= 0 and kl >= 0 and count[il, jl, kl] > 0.0:
                    total += spray[il, jl, kl, axis]
                    nfound += 1
                if i < nx and j < ny and k < nz and count[i, j, k] > 0.0:
                    total += spray[i, j, k, axis]
                    nfound += 1
                if nfound > 0:
                    q[i, j, k] += weight * (total / nfound - q[i, j, k])


@threaded(rows=lambda q, *_: q.shape[0], parallel_from=STREAMING_FROM)
def add_cell_velocity_change(r0, r1, q, axis, dv, open_face):
    """Step 2 (f dt): a cell-centred velocity change ``dv`` (nx, ny, nz), the component along ``axis``,
    onto the open faces along ``axis``: each cell hands half of its change to each of its two faces (a
    cell beyond the box or in the solid contributes nothing), so Σ over faces = Σ over cells for faces
    away from solids and box. The inner loop runs along z over contiguous rows (it vectorises)."""
    _, fy, fz = q.shape
    nx, ny, nz = dv.shape
    for i in range(r0, r1):
        for j in range(fy):
            row, gate = q[i, j], open_face[i, j]
            if axis == 2:  # faces k = 0..nz between cells k - 1 and k
                for k in range(fz):
                    change = (dv[i, j, k - 1] if k > 0 else 0.0) + (dv[i, j, k] if k < nz else 0.0)
                    row[k] += 0.5 * change if gate[k] != 0.0 else 0.0
                continue
            il, jl = (i - 1, j) if axis == 0 else (i, j - 1)  # the cell before the face
            low = il >= 0 and jl >= 0
            high = i < nx and j < ny
            for k in range(fz):
                change = (dv[il, jl, k] if low else 0.0) + (dv[i, j, k] if high else 0.0)
                row[k] += 0.5 * change if gate[k] != 0.0 else 0.0


@threaded(rows=lambda dv, *_: dv.shape[1], parallel_from=STREAMING_FROM)
def cell_push(r0, r1, dv, spray, curtain, spray_on, curtain_on, rho, rate, dt):
    """Step 2's velocity change per cell, into ``dv`` (3, cells) (a component's cells contiguous), from
    flat (cells, 3) pushes and (cells,) densities: the spray's drag explicitly, the curtain's implicitly
    in its sensitivity K, dv = dt (f_s / ρ + f_c / (ρ + K dt)); a push that is off (``spray_on``,
    ``curtain_on``) is not read. No fastmath: a contracted multiply-add would round otherwise than the
    two products summed."""
    dv, spray, curtain, rho, rate = dv[:, r0:r1], spray[r0:r1], curtain[r0:r1], rho[r0:r1], rate[r0:r1]
    for c in range(rho.size):  # the chunk's views, indexed from 0 (numerics: so that loops vectorise)
        a = dt / rho[c] if spray_on else 0.0
        b = dt / (rho[c] + rate[c] * dt) if curtain_on else 0.0
        for k in range(3):
            fs = spray[c, k] * a if spray_on else 0.0
            fc = curtain[c, k] * b if curtain_on else 0.0
            dv[k, c] = fs + fc


@threaded(rows=lambda w, *_: w.shape[0], parallel_from=STREAMING_FROM)
def add_vertical_force(r0, r1, w, accel, dt, open_face):
    """Step 2: w += a dt on the open z faces, a the cell acceleration averaged onto the face (eq 31).

    Per row the updated faces are selected into ``line`` and the row copied whole: a conditional store
    into w would be compiled as a masked store (numerics' module docstring)."""
    _, ny, nzf = w.shape
    nz = nzf - 1
    line = np.empty(nzf, w.dtype)
    for i in range(r0, r1):
        for j in range(ny):
            row, acc, open_row = w[i, j], accel[i, j], open_face[i, j]
            for k in range(1, nz):
                old = row[k]
                new = old + 0.5 * (acc[k - 1] + acc[k]) * dt
                line[k] = new if open_row[k] != 0.0 else old
            # the end faces take their one cell's acceleration
            line[0] = row[0] + acc[0] * dt if open_row[0] != 0.0 else row[0]
            line[nz] = row[nz] + acc[nz - 1] * dt if open_row[nz] != 0.0 else row[nz]
            for k in range(nzf):
                row[k] = line[k]


@threaded(rows=lambda density, *_: density.shape[0], reduce=SUM, fastmath=set(FAST), parallel_from=STREAMING_FROM)
def raise_to_source(r0, r1, density, count, beta, fluid):
    """B4 / eq 20: D <- max(D, beta n) in fluid voxels; returns the sum of the increase."""
    _, ny, nz = density.shape
    added = 0.0
    for i in range(r0, r1):
        for j in range(ny):
            for k in range(nz):
                if fluid[i, j, k] == 0.0:
                    continue
                target = beta * count[i, j, k]
                if target > density[i, j, k]:
                    added += target - density[i, j, k]
                    density[i, j, k] = target
    return added


@threaded(rows=lambda density, *_: density.size, reduce=SUM, fastmath=set(FAST), parallel_from=STREAMING_FROM)
def decay(r0, r1, density, factor, floor):
    """B4: D <- factor D (removal after a characteristic time), and D <- 0 where it falls below ``floor``
    (the far tail of advection: left alone it reaches subnormal floats, whose arithmetic is about 50x
    slower); returns the sum removed."""
    density = density[r0:r1]
    removed = 0.0
    for n in range(density.size):
        d = density[n]
        kept = d * factor
        if kept < floor:
            kept = 0.0
        removed += d - kept
        density[n] = kept
    return removed


@threaded(rows=lambda q: q.size, reduce=SUM, fastmath=set(FAST), parallel_from=STREAMING_FROM)
def total(r0, r1, q):
    """Sum of a flat array (float64 accumulation)."""
    q = q[r0:r1]
    s = 0.0
    for n in range(q.size):
        s += q[n]
    return s


@threaded(rows=lambda q, factor: q.size, parallel_from=STREAMING_FROM)
def scale(r0, r1, q, factor):
    q = q[r0:r1]
    for n in range(q.size):
        q[n] *= factor


# ------------------------------------------------------------------------------------------------
# Viscosity (step 4): (1 - nu dt lap) q = q0 on one face component, red-black Gauss-Seidel


@threaded(rows=lambda q, *_: q.shape[0], parallel_from=STENCIL_FROM)
def viscous_sweep(r0, r1, q, q0, open_face, ax, ay, az, color):
    """One red-black half sweep of (1 - ν dt ∇²) q = q0. a* = ν dt / h*². Closed faces stay 0
    (no slip at solids); the array ends are zero-gradient (open boundary)."""
    nx, ny, nz = q.shape
    for i in range(r0, r1):
        for j in range(ny):
            k0 = (color + i + j) % 2
            for k in range(k0, nz, 2):
                if open_face[i, j, k] == 0.0:
                    continue
                diag = 1.0
                rhs = q0[i, j, k]
                if i > 0:
                    diag += ax
                    rhs += ax * q[i - 1, j, k]
                if i < nx - 1:
                    diag += ax
                    rhs += ax * q[i + 1, j, k]
                if j > 0:
                    diag += ay
                    rhs += ay * q[i, j - 1, k]
                if j < ny - 1:
                    diag += ay
                    rhs += ay * q[i, j + 1, k]
                if k > 0:
                    diag += az
                    rhs += az * q[i, j, k - 1]
                if k < nz - 1:
                    diag += az
                    rhs += az * q[i, j, k + 1]
                q[i, j, k] = rhs / diag


@threaded(rows=lambda q, *_: q.shape[0], reduce=MAX, parallel_from=STENCIL_FROM)
def viscous_residual(r0, r1, q, q0, open_face, ax, ay, az):
    """max |q0 - (1 - ν dt ∇²) q| over open faces."""
    nx, ny, nz = q.shape
    m = 0.0
    for i in range(r0, r1):
        for j in range(ny):
            for k in range(nz):
                if open_face[i, j, k] == 0.0:
                    continue
                val = q[i, j, k]
                lap = 0.0
                if i > 0:
                    lap += ax * (q[i - 1, j, k] - val)
                if i < nx - 1:
                    lap += ax * (q[i + 1, j, k] - val)
                if j > 0:
                    lap += ay * (q[i, j - 1, k] - val)
                if j < ny - 1:
                    lap += ay * (q[i, j + 1, k] - val)
                if k > 0:
                    lap += az * (q[i, j, k - 1] - val)
                if k < nz - 1:
                    lap += az * (q[i, j, k + 1] - val)
                m = max(m, abs(q0[i, j, k] - (val - lap)))
    return m


# ------------------------------------------------------------------------------------------------
# Projection (steps 5 and 6)


@threaded(rows=lambda u, *_: u.shape[0] - 1, reduce=MAX, parallel_from=STREAMING_FROM)
def negative_divergence(r0, r1, u, v, w, ihx, ihy, ihz, diag, rhs):
    """rhs (padded) = -∇·u on fluid cells (diag > 0), 0 elsewhere: the right side of A φ = -∇·u*.

    Returns max |∇·u| over the fluid cells (the diagnostic before the projection, same pass)."""
    ny, nz = v.shape[1] - 1, w.shape[2] - 1
    m = 0.0
    for i in range(r0, r1):
        for j in range(ny):
            for k in range(nz):
                if diag[i + 1, j + 1, k + 1] > 0.0:
                    d = (
                        (u[i + 1, j, k] - u[i, j, k]) * ihx
                        + (v[i, j + 1, k] - v[i, j, k]) * ihy
                        + (w[i, j, k + 1] - w[i, j, k]) * ihz
                    )
                    rhs[i + 1, j + 1, k + 1] = -d
                    m = max(m, abs(d))
                else:
                    rhs[i + 1, j + 1, k + 1] = 0.0
    return m


@threaded(rows=lambda u, v, w, ihx, ihy, ihz, fluid: fluid.shape[0], reduce=MAX, parallel_from=STREAMING_FROM)
def max_abs_divergence(r0, r1, u, v, w, ihx, ihy, ihz, fluid):
    """max |∇·u| over fluid cells [s-1]."""
    _, ny, nz = fluid.shape
    m = 0.0
    for i in range(r0, r1):
        for j in range(ny):
            for k in range(nz):
                if fluid[i, j, k] != 0.0:
                    d = (
                        (u[i + 1, j, k] - u[i, j, k]) * ihx
                        + (v[i, j + 1, k] - v[i, j, k]) * ihy
                        + (w[i, j, k + 1] - w[i, j, k]) * ihz
                    )
                    m = max(m, abs(d))
    return m


@threaded(rows=lambda u, *_: u.shape[0], reduce=MAX, parallel_from=STREAMING_FROM)
def subtract_gradient(r0, r1, u, v, w, phi, ihx, ihy, ihz, open_u, open_v, open_w):
    """Step 6: u <- u - ∇φ on open faces (φ padded; the ghost layer is the open boundary, φ = 0).

    Returns max |u|, |v|, |w| over all faces afterwards (the speed diagnostic, same pass)."""
    nx, ny, nz = u.shape[0] - 1, v.shape[1] - 1, w.shape[2] - 1
    mu = mv = mw = 0.0
    for i in range(r0, r1):
        for j in range(ny):
            for k in range(nz):
                if open_u[i, j, k] != 0.0:
                    u[i, j, k] -= (phi[i + 1, j + 1, k + 1] - phi[i, j + 1, k + 1]) * ihx
                mu = max(mu, abs(u[i, j, k]))
    for i in range(r0, min(r1, nx)):
        for j in range(ny + 1):
            for k in range(nz):
                if open_v[i, j, k] != 0.0:
                    v[i, j, k] -= (phi[i + 1, j + 1, k + 1] - phi[i + 1, j, k + 1]) * ihy
                mv = max(mv, abs(v[i, j, k]))
    for i in range(r0, min(r1, nx)):
        for j in range(ny):
            for k in range(nz + 1):
                if open_w[i, j, k] != 0.0:
                    w[i, j, k] -= (phi[i + 1, j + 1, k + 1] - phi[i + 1, j + 1, k]) * ihz
                mw = max(mw, abs(w[i, j, k]))
    return mu, mv, mw


@threaded(rows=lambda u, v, w, out: out.shape[0], parallel_from=STREAMING_FROM)
def cell_velocity(r0, r1, u, v, w, out):
    """Cell-centred velocity (nx, ny, nz, 3) as the mean of each cell's two faces per axis."""
    ny, nz = out.shape[1], out.shape[2]
    for i in range(r0, r1):
        for j in range(ny):
            for k in range(nz):
                out[i, j, k, 0] = 0.5 * (u[i, j, k] + u[i + 1, j, k])
                out[i, j, k, 1] = 0.5 * (v[i, j, k] + v[i, j + 1, k])
                out[i, j, k, 2] = 0.5 * (w[i, j, k] + w[i, j, k + 1])


@njit(**JIT)
def mask_and_box(count, fluid, lo, hi):
    """count *= fluid in place (the spray's n only where there is air), and the box of the cells left
    with count > 0 into lo, hi (int64 (3,), hi exclusive); returns how many cells those are."""
    nx, ny, nz = count.shape
    lo[0], lo[1], lo[2] = nx, ny, nz
    hi[0], hi[1], hi[2] = 0, 0, 0
    m = 0
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                value = count[i, j, k] * fluid[i, j, k]
                count[i, j, k] = value
                if value > 0.0:
                    m += 1
                    lo[0], lo[1], lo[2] = min(lo[0], i), min(lo[1], j), min(lo[2], k)
                    hi[0], hi[1], hi[2] = max(hi[0], i + 1), max(hi[1], j + 1), max(hi[2], k + 1)
    return m


# ------------------------------------------------------------------------------------------------
# Setup helpers


@njit(**JIT)
def connected_to_boundary(fluid):
    """bool mask of the fluid cells connected (6-neighbour) to a box face: the open boundary.

    Fluid pockets sealed by solid have no pressure reference (a singular Poisson block); the component
    treats them as solid.
    """
    nx, ny, nz = fluid.shape
    seen = np.zeros((nx, ny, nz), dtype=np.bool_)
    queue = np.empty(nx * ny * nz, dtype=np.int64)
    head = 0
    tail = 0
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                on_face = i == 0 or j == 0 or k == 0 or i == nx - 1 or j == ny - 1 or k == nz - 1
                if on_face and fluid[i, j, k]:
                    seen[i, j, k] = True
                    queue[tail] = (i * ny + j) * nz + k
                    tail += 1
    while head < tail:
        n = queue[head]
        head += 1
        k = n % nz
        j = (n // nz) % ny
        i = n // (ny * nz)
        for d in range(6):
            a, b, c = i, j, k
            if d == 0:
                a -= 1
            elif d == 1:
                a += 1
            elif d == 2:
                b -= 1
            elif d == 3:
                b += 1
            elif d == 4:
                c -= 1
            else:
                c += 1
            if a < 0 or b < 0 or c < 0 or a >= nx or b >= ny or c >= nz:
                continue
            if fluid[a, b, c] and not seen[a, b, c]:
                seen[a, b, c] = True
                queue[tail] = (a * ny + b) * nz + c
                tail += 1
    return seen
