"""Numba kernels of the Stable Fluids cloud: arrays and scalars in, results into preallocated arrays.

Layout (a MAC grid, see ``__init__``): cell arrays ``(nx, ny, nz)``; face arrays ``u (nx+1, ny, nz)``,
``v (nx, ny+1, nz)``, ``w (nx, ny, nz+1)``. Positions are local: 0 at the grid corner ``lo``.
The pressure solver works on *padded* cell arrays ``(nx+2, ny+2, nz+2)`` whose ghost layer is the open
(Dirichlet, zero) boundary; solid cells keep the value 0 and have ``diag == 0``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from kegon.framework.numerics import serial_twin

# fastmath flags of the reductions (sums, dot products): reassociation lets the compiler vectorise
# them (measured 2-3x faster); also used by the advection (the interpolations contract into fused
# multiply-adds: measured about 12 % faster). No flag that assumes finite values, so NaN and inf
# still propagate to the solvers' checks. Results stay deterministic for a given thread count.
REDUCE = {"reassoc", "contract", "nsz"}

# ------------------------------------------------------------------------------------------------
# Interpolation helpers (serial, inlined into the kernels)


@njit(cache=True, inline="always")
def _axis(f, n):
    """Clamped index ``i0`` and weight ``t`` of fractional index ``f`` on ``n`` samples."""
    if n == 1:
        return 0, 0.0
    if f <= 0.0:
        return 0, 0.0
    if f >= n - 1:
        return n - 2, 1.0
    i0 = int(f)
    return i0, f - i0


@njit(cache=True, inline="always")
def _trilinear(q, fx, fy, fz):
    """Trilinear value of ``q`` at fractional indices, with min and max of the 8 corner samples."""
    nx, ny, nz = q.shape
    i, tx = _axis(fx, nx)
    j, ty = _axis(fy, ny)
    k, tz = _axis(fz, nz)
    i1 = min(i + 1, nx - 1)
    j1 = min(j + 1, ny - 1)
    k1 = min(k + 1, nz - 1)
    c000 = q[i, j, k]
    c100 = q[i1, j, k]
    c010 = q[i, j1, k]
    c110 = q[i1, j1, k]
    c001 = q[i, j, k1]
    c101 = q[i1, j, k1]
    c011 = q[i, j1, k1]
    c111 = q[i1, j1, k1]
    c00 = c000 + tx * (c100 - c000)
    c10 = c010 + tx * (c110 - c010)
    c01 = c001 + tx * (c101 - c001)
    c11 = c011 + tx * (c111 - c011)
    c0 = c00 + ty * (c10 - c00)
    c1 = c01 + ty * (c11 - c01)
    lo = min(min(min(c000, c100), min(c010, c110)), min(min(c001, c101), min(c011, c111)))
    hi = max(max(max(c000, c100), max(c010, c110)), max(max(c001, c101), max(c011, c111)))
    return c0 + tz * (c1 - c0), lo, hi


@njit(cache=True)
def _velocity(u, v, w, px, py, pz, ihx, ihy, ihz):
    """Velocity of the MAC field at local point p [m s-1] (constant extrapolation outside)."""
    a, _, _ = _trilinear(u, px * ihx, py * ihy - 0.5, pz * ihz - 0.5)
    b, _, _ = _trilinear(v, px * ihx - 0.5, py * ihy, pz * ihz - 0.5)
    c, _, _ = _trilinear(w, px * ihx - 0.5, py * ihy - 0.5, pz * ihz)
    return a, b, c


@njit(cache=True, inline="always")
def _pair(i, d, n):
    """Indices averaged along one axis for a node offset d: 0 exact, +1 (i, i+1), -1 (i-1, i); clamped."""
    if d == 0:
        return i, i
    if d > 0:
        return i, min(i + 1, n - 1)
    return max(i - 1, 0), min(i, n - 1)


@njit(cache=True, inline="always")
def _row_mean(q, i0, i1, j, k, dx):
    return q[i0, j, k] if dx == 0 else 0.5 * (q[i0, j, k] + q[i1, j, k])


@njit(cache=True, inline="always")
def _plane_mean(q, i0, i1, j0, j1, k, dx, dy):
    a = _row_mean(q, i0, i1, j0, k, dx)
    return a if dy == 0 else 0.5 * (a + _row_mean(q, i0, i1, j1, k, dx))


@njit(cache=True, inline="always")
def _node_sample(q, i, j, k, dx, dy, dz):
    """q averaged onto a grid node of another staggering (offsets dx, dy, dz as in :func:`_pair`).

    Separably, axis by axis, reading only the distinct samples (1, 2 or 4 on a MAC grid instead of
    8 with repeats: measured 12-25 % off the advection at 80³)."""
    nx, ny, nz = q.shape
    i0, i1 = _pair(np.int64(i), dx, nx)
    j0, j1 = _pair(np.int64(j), dy, ny)
    k0, k1 = _pair(np.int64(k), dz, nz)
    a = _plane_mean(q, i0, i1, j0, j1, k0, dx, dy)
    return a if dz == 0 else 0.5 * (a + _plane_mean(q, i0, i1, j0, j1, k1, dx, dy))


@njit(cache=True, inline="always")
def _offset(o, s):
    """Averaging direction from a storage offset s to a node offset o (both 0 or 0.5)."""
    if o == s:
        return 0
    return 1 if o > s else -1


# ------------------------------------------------------------------------------------------------
# Advection (step 3) and the MacCormack correction


@njit(cache=True, parallel=True, fastmath=REDUCE)
def advect(q, ox, oy, oz, u, v, w, hx, hy, hz, dt, rk2, outside_zero, mask, out, qmin, qmax,
           bounds):
    """Semi-Lagrangian advection of ``q`` stored at local positions ((i+ox)hx, (j+oy)hy, (k+oz)hz).

    out = mask q(departure point) (``mask``: q's shape, 1.0 / 0.0, the open faces or fluid cells: no
    separate masking pass, and masked samples are not traced, 0 as a multiplication would give);
    when ``bounds``, qmin/qmax get the stencil bounds there (MacCormack's limiter; semi-Lagrangian
    skips them: two stores per sample fewer).
    ``outside_zero``: a departure point outside the box samples 0 (clean air entering), else the
    nearest value (zero-gradient open boundary).
    """
    nx, ny, nz = q.shape
    ihx, ihy, ihz = 1.0 / hx, 1.0 / hy, 1.0 / hz
    # box extent: a face array has one more sample than cells along its own axis (offset 0)
    lx = (nx - 1) * hx if ox == 0.0 else nx * hx
    ly = (ny - 1) * hy if oy == 0.0 else ny * hy
    lz = (nz - 1) * hz if oz == 0.0 else nz * hz
    # how each velocity component is averaged onto this field's nodes (the Euler departure velocity)
    ux, uy, uz = _offset(ox, 0.0), _offset(oy, 0.5), _offset(oz, 0.5)
    vx, vy, vz = _offset(ox, 0.5), _offset(oy, 0.0), _offset(oz, 0.5)
    wx, wy, wz = _offset(ox, 0.5), _offset(oy, 0.5), _offset(oz, 0.0)
    for i in prange(nx):
        for j in range(ny):
            for k in range(nz):
                if mask[i, j, k] == 0.0:  # a closed face or solid cell: 0, nothing to trace
                    out[i, j, k] = 0.0
                    if bounds:
                        qmin[i, j, k] = 0.0
                        qmax[i, j, k] = 0.0
                    continue
                px = (i + ox) * hx
                py = (j + oy) * hy
                pz = (k + oz) * hz
                # departure point: x - u dt (the paper), or the midpoint rule when rk2
                a = _node_sample(u, i, j, k, ux, uy, uz)
                b = _node_sample(v, i, j, k, vx, vy, vz)
                c = _node_sample(w, i, j, k, wx, wy, wz)
                if rk2:
                    a, b, c = _velocity(u, v, w, px - 0.5 * dt * a, py - 0.5 * dt * b, pz - 0.5 * dt * c,
                                        ihx, ihy, ihz)
                dx = px - dt * a
                dy = py - dt * b
                dz = pz - dt * c
                if outside_zero and (dx < 0.0 or dx > lx or dy < 0.0 or dy > ly or dz < 0.0 or dz > lz):
                    out[i, j, k] = 0.0
                    if bounds:
                        qmin[i, j, k] = 0.0
                        qmax[i, j, k] = 0.0
                    continue
                val, lo, hi = _trilinear(q, dx * ihx - ox, dy * ihy - oy, dz * ihz - oz)
                out[i, j, k] = val * mask[i, j, k]
                if bounds:
                    qmin[i, j, k] = lo
                    qmax[i, j, k] = hi


@njit(cache=True, parallel=True)
def maccormack_correct(forward, original, backward, qmin, qmax, out):
    """out = forward + (original - backward)/2, clamped to the forward stencil bounds (the limiter).

    Flat (1-d) views of equally shaped arrays.
    """
    for n in prange(forward.size):
        val = forward[n] + 0.5 * (original[n] - backward[n])
        out[n] = min(max(val, qmin[n]), qmax[n])


# ------------------------------------------------------------------------------------------------
# Masks, sources and forces (steps 1 and 2, B4)


@njit(cache=True, parallel=True)
def multiply(q, mask):
    """q *= mask, elementwise on flat views (zero the closed faces or solid cells)."""
    for n in prange(q.size):
        q[n] *= mask[n]


@njit(cache=True, parallel=True)
def blend_spray_velocity(q, axis, count, spray, weight, open_face, lo, hi):
    """Step 1 (u0): faces that border a voxel holding spray take the spray's mean velocity.

    A face between cells L and R: target = mean spray velocity (component ``axis``) of those of L, R with
    count > 0; q <- q + weight (target - q). Only open faces change. ``lo``, ``hi`` (int64 (3,)) bound
    the cells holding spray (hi exclusive): faces outside that box are not visited.
    """
    fx, fy, fz = q.shape
    nx, ny, nz = count.shape
    i_end = min(hi[0] + 1, fx)
    j_end = min(hi[1] + 1, fy)
    k_end = min(hi[2] + 1, fz)
    for i in prange(lo[0], i_end):
        for j in range(lo[1], j_end):
            for k in range(lo[2], k_end):
                if open_face[i, j, k] == 0.0:
                    continue
                # the two cells sharing the face along `axis`
                il, jl, kl = np.int64(i), np.int64(j), np.int64(k)
                if axis == 0:
                    il = il - 1
                elif axis == 1:
                    jl = jl - 1
                else:
                    kl = kl - 1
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


@njit(cache=True, parallel=True)
def add_cell_velocity_change(q, axis, dv, open_face):
    """Step 2 (f dt): a cell-centred velocity change ``dv`` (nx, ny, nz, 3) onto the open faces along
    ``axis``: each cell hands half of its change to each of its two faces (a cell beyond the box or in
    the solid contributes nothing), so Σ over faces = Σ over cells for faces away from solids and box."""
    fx, fy, fz = q.shape
    nx, ny, nz = dv.shape[0], dv.shape[1], dv.shape[2]
    for i in prange(fx):
        for j in range(fy):
            for k in range(fz):
                if open_face[i, j, k] == 0.0:
                    continue
                il, jl, kl = np.int64(i), np.int64(j), np.int64(k)
                if axis == 0:
                    il = il - 1
                elif axis == 1:
                    jl = jl - 1
                else:
                    kl = kl - 1
                change = 0.0
                if il >= 0 and jl >= 0 and kl >= 0:
                    change += dv[il, jl, kl, axis]
                if i < nx and j < ny and k < nz:
                    change += dv[i, j, k, axis]
                q[i, j, k] += 0.5 * change


@njit(cache=True, parallel=True)
def add_vertical_force(w, accel, dt, open_face):
    """Step 2: w += a dt on the z faces, a the cell acceleration averaged onto the face (eq 31)."""
    nx, ny, nzf = w.shape
    nz = nzf - 1
    for i in prange(nx):
        for j in range(ny):
            for k in range(nzf):
                if open_face[i, j, k] == 0.0:
                    continue
                if k == 0:
                    a = accel[i, j, 0]
                elif k == nz:
                    a = accel[i, j, nz - 1]
                else:
                    a = 0.5 * (accel[i, j, k - 1] + accel[i, j, k])
                w[i, j, k] += a * dt


@njit(cache=True, parallel=True, fastmath=REDUCE)
def raise_to_source(density, count, beta, fluid):
    """B4 / eq 20: D <- max(D, beta n) in fluid voxels; returns the sum of the increase."""
    nx, ny, nz = density.shape
    added = 0.0
    for i in prange(nx):
        for j in range(ny):
            for k in range(nz):
                if fluid[i, j, k] == 0.0:
                    continue
                target = beta * count[i, j, k]
                if target > density[i, j, k]:
                    added += target - density[i, j, k]
                    density[i, j, k] = target
    return added


@njit(cache=True, parallel=True, fastmath=REDUCE)
def decay(density, factor, floor):
    """B4: D <- factor D (removal after a characteristic time), and D <- 0 where it falls below ``floor``
    (the far tail of advection: left alone it reaches subnormal floats, whose arithmetic is about 50x
    slower); returns the sum removed."""
    removed = 0.0
    for n in prange(density.size):
        d = density[n]
        kept = d * factor
        if kept < floor:
            kept = 0.0
        removed += d - kept
        density[n] = kept
    return removed


@njit(cache=True, parallel=True, fastmath=REDUCE)
def total(q):
    """Sum of a flat array (float64 accumulation)."""
    s = 0.0
    for n in prange(q.size):
        s += q[n]
    return s


@njit(cache=True, parallel=True)
def scale(q, factor):
    for n in prange(q.size):
        q[n] *= factor


# ------------------------------------------------------------------------------------------------
# Outflow through the open boundary (budget of the cloud)


@njit(cache=True)
def _face_outflow(density, u, v, w, px, py, pz, un, dt, hx, hy, hz, area, hn):
    """Mass leaving through one boundary face in dt: ∫ D(x_f - u s) u_n ds along the characteristic."""
    if un <= 0.0:
        return 0.0
    ihx, ihy, ihz = 1.0 / hx, 1.0 / hy, 1.0 / hz
    a, b, c = _velocity(u, v, w, px, py, pz, ihx, ihy, ihz)
    steps = int(math.ceil(un * dt / hn)) * 2 + 1
    if steps > 256:
        steps = 256
    acc = 0.0
    for s in range(steps):
        tau = (s + 0.5) * dt / steps
        qx = px - a * tau
        qy = py - b * tau
        qz = pz - c * tau
        val, _, _ = _trilinear(density, qx * ihx - 0.5, qy * ihy - 0.5, qz * ihz - 0.5)
        acc += val
    return acc / steps * un * dt * area


@njit(cache=True, parallel=True)
def boundary_outflow(density, u, v, w, hx, hy, hz, dt):
    """Cloud (sum of D times cell volume) leaving through the six open box faces during dt.

    Each face integrates D along the straight characteristic through it (the density sampled
    upstream), so the estimate holds for time steps far above the CFL limit too.
    """
    nx, ny, nz = density.shape
    lx, ly, lz = nx * hx, ny * hy, nz * hz
    ax, ay, az = hy * hz, hx * hz, hx * hy
    out_x = 0.0
    for j in prange(ny):
        for k in range(nz):
            py = (j + 0.5) * hy
            pz = (k + 0.5) * hz
            lo_face = _face_outflow(density, u, v, w, 0.0, py, pz, -u[0, j, k], dt, hx, hy, hz, ax, hx)
            hi_face = _face_outflow(density, u, v, w, lx, py, pz, u[nx, j, k], dt, hx, hy, hz, ax, hx)
            out_x += lo_face + hi_face
    out_y = 0.0
    for i in prange(nx):
        for k in range(nz):
            px = (i + 0.5) * hx
            pz = (k + 0.5) * hz
            lo_face = _face_outflow(density, u, v, w, px, 0.0, pz, -v[i, 0, k], dt, hx, hy, hz, ay, hy)
            hi_face = _face_outflow(density, u, v, w, px, ly, pz, v[i, ny, k], dt, hx, hy, hz, ay, hy)
            out_y += lo_face + hi_face
    out_z = 0.0
    for i in prange(nx):
        for j in range(ny):
            px = (i + 0.5) * hx
            py = (j + 0.5) * hy
            lo_face = _face_outflow(density, u, v, w, px, py, 0.0, -w[i, j, 0], dt, hx, hy, hz, az, hz)
            hi_face = _face_outflow(density, u, v, w, px, py, lz, w[i, j, nz], dt, hx, hy, hz, az, hz)
            out_z += lo_face + hi_face
    out = out_x + out_y + out_z
    return out


# ------------------------------------------------------------------------------------------------
# Viscosity (step 4): (1 - nu dt lap) q = q0 on one face component, red-black Gauss-Seidel


@njit(cache=True, parallel=True)
def viscous_sweep(q, q0, open_face, ax, ay, az, color):
    """One red-black half sweep of (1 - ν dt ∇²) q = q0. a* = ν dt / h*². Closed faces stay 0
    (no slip at solids); the array ends are zero-gradient (open boundary)."""
    nx, ny, nz = q.shape
    for i in prange(nx):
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


@njit(cache=True, parallel=True)
def viscous_residual(q, q0, open_face, ax, ay, az):
    """max |q0 - (1 - ν dt ∇²) q| over open faces."""
    nx, ny, nz = q.shape
    worst = np.zeros(nx)
    for i in prange(nx):
        m = 0.0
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
        worst[i] = m
    return worst.max()


# ------------------------------------------------------------------------------------------------
# Projection (steps 5 and 6)


@njit(cache=True, parallel=True)
def negative_divergence(u, v, w, ihx, ihy, ihz, diag, rhs):
    """rhs (padded) = -∇·u on fluid cells (diag > 0), 0 elsewhere: the right side of A φ = -∇·u*.

    Returns max |∇·u| over the fluid cells (the diagnostic before the projection, same pass)."""
    nx, ny, nz = u.shape[0] - 1, v.shape[1] - 1, w.shape[2] - 1
    worst = np.zeros(nx)
    for i in prange(nx):
        m = 0.0
        for j in range(ny):
            for k in range(nz):
                if diag[i + 1, j + 1, k + 1] > 0.0:
                    d = ((u[i + 1, j, k] - u[i, j, k]) * ihx + (v[i, j + 1, k] - v[i, j, k]) * ihy
                         + (w[i, j, k + 1] - w[i, j, k]) * ihz)
                    rhs[i + 1, j + 1, k + 1] = -d
                    m = max(m, abs(d))
                else:
                    rhs[i + 1, j + 1, k + 1] = 0.0
        worst[i] = m
    return worst.max()


@njit(cache=True, parallel=True)
def max_abs_divergence(u, v, w, ihx, ihy, ihz, fluid):
    """max |∇·u| over fluid cells [s-1]."""
    nx, ny, nz = fluid.shape
    worst = np.zeros(nx)
    for i in prange(nx):
        m = 0.0
        for j in range(ny):
            for k in range(nz):
                if fluid[i, j, k] != 0.0:
                    d = ((u[i + 1, j, k] - u[i, j, k]) * ihx + (v[i, j + 1, k] - v[i, j, k]) * ihy
                         + (w[i, j, k + 1] - w[i, j, k]) * ihz)
                    m = max(m, abs(d))
        worst[i] = m
    return worst.max()


@njit(cache=True, parallel=True)
def subtract_gradient(u, v, w, phi, ihx, ihy, ihz, open_u, open_v, open_w):
    """Step 6: u <- u - ∇φ on open faces (φ padded; the ghost layer is the open boundary, φ = 0).

    Returns max |u|, |v|, |w| over all faces afterwards (the speed diagnostic, same pass)."""
    nx, ny, nz = u.shape[0] - 1, v.shape[1] - 1, w.shape[2] - 1
    worst = np.zeros((nx + 1, 3))
    for i in prange(nx + 1):
        m = 0.0
        for j in range(ny):
            for k in range(nz):
                if open_u[i, j, k] != 0.0:
                    u[i, j, k] -= (phi[i + 1, j + 1, k + 1] - phi[i, j + 1, k + 1]) * ihx
                m = max(m, abs(u[i, j, k]))
        worst[i, 0] = m
    for i in prange(nx):
        m = 0.0
        for j in range(ny + 1):
            for k in range(nz):
                if open_v[i, j, k] != 0.0:
                    v[i, j, k] -= (phi[i + 1, j + 1, k + 1] - phi[i + 1, j, k + 1]) * ihy
                m = max(m, abs(v[i, j, k]))
        worst[i, 1] = m
    for i in prange(nx):
        m = 0.0
        for j in range(ny):
            for k in range(nz + 1):
                if open_w[i, j, k] != 0.0:
                    w[i, j, k] -= (phi[i + 1, j + 1, k + 1] - phi[i + 1, j + 1, k]) * ihz
                m = max(m, abs(w[i, j, k]))
        worst[i, 2] = m
    return worst[:, 0].max(), worst[:, 1].max(), worst[:, 2].max()


@njit(cache=True, parallel=True)
def cell_velocity(u, v, w, out):
    """Cell-centred velocity (nx, ny, nz, 3) as the mean of each cell's two faces per axis."""
    nx, ny, nz = out.shape[0], out.shape[1], out.shape[2]
    for i in prange(nx):
        for j in range(ny):
            for k in range(nz):
                out[i, j, k, 0] = 0.5 * (u[i, j, k] + u[i + 1, j, k])
                out[i, j, k, 1] = 0.5 * (v[i, j, k] + v[i, j + 1, k])
                out[i, j, k, 2] = 0.5 * (w[i, j, k] + w[i, j, k + 1])


# ------------------------------------------------------------------------------------------------
# Poisson operator A = -∇² on padded arrays (A is SPD: open boundary = Dirichlet, solids = Neumann)


@njit(cache=True, parallel=True)
def poisson_apply(x, diag, cx, cy, cz, out):
    """out = A x on fluid cells, 0 elsewhere. x must be 0 on solid and ghost cells."""
    px, py, pz = x.shape
    for i in prange(1, px - 1):
        for j in range(1, py - 1):
            for k in range(1, pz - 1):
                d = diag[i, j, k]
                if d > 0.0:
                    out[i, j, k] = (d * x[i, j, k]
                                    - cx * (x[i - 1, j, k] + x[i + 1, j, k])
                                    - cy * (x[i, j - 1, k] + x[i, j + 1, k])
                                    - cz * (x[i, j, k - 1] + x[i, j, k + 1]))
                else:
                    out[i, j, k] = 0.0


@njit(cache=True, parallel=True, fastmath=REDUCE)
def poisson_apply_dot(x, diag, cx, cy, cz, out):
    """out = A x as :func:`poisson_apply`; returns x·out (CG's pᵀAp in the same pass)."""
    px, py, pz = x.shape
    acc = 0.0
    for i in prange(1, px - 1):
        for j in range(1, py - 1):
            for k in range(1, pz - 1):
                d = diag[i, j, k]
                val = 0.0
                if d > 0.0:
                    val = (d * x[i, j, k]
                           - cx * (x[i - 1, j, k] + x[i + 1, j, k])
                           - cy * (x[i, j - 1, k] + x[i, j + 1, k])
                           - cz * (x[i, j, k - 1] + x[i, j, k + 1]))
                out[i, j, k] = val
                acc += x[i, j, k] * val
    return acc


@njit(cache=True, parallel=True, fastmath=REDUCE)
def poisson_residual(x, b, diag, cx, cy, cz, r):
    """r = b - A x on fluid cells; returns |r|²."""
    px, py, pz = x.shape
    acc = 0.0
    for i in prange(1, px - 1):
        for j in range(1, py - 1):
            for k in range(1, pz - 1):
                d = diag[i, j, k]
                if d > 0.0:
                    val = b[i, j, k] - (d * x[i, j, k]
                                        - cx * (x[i - 1, j, k] + x[i + 1, j, k])
                                        - cy * (x[i, j - 1, k] + x[i, j + 1, k])
                                        - cz * (x[i, j, k - 1] + x[i, j, k + 1]))
                    r[i, j, k] = val
                    acc += val * val
                else:
                    r[i, j, k] = 0.0
    return acc


@njit(cache=True, parallel=True)
def mg_residual(x, b, diag, cx, cy, cz, r):
    """r = b - A x on fluid cells, 0 elsewhere, without the norm (multigrid levels; any float dtype:
    pass cx, cy, cz in x's dtype)."""
    px, py, pz = x.shape
    for i in prange(1, px - 1):
        for j in range(1, py - 1):
            for k in range(1, pz - 1):
                d = diag[i, j, k]
                val = b[i, j, k] - (d * x[i, j, k]
                                    - cx * (x[i - 1, j, k] + x[i + 1, j, k])
                                    - cy * (x[i, j - 1, k] + x[i, j + 1, k])
                                    - cz * (x[i, j, k - 1] + x[i, j, k + 1]))
                r[i, j, k] = val if d > 0.0 else 0.0


@njit(cache=True, parallel=True)
def jacobi_sweep(x, b, inv_diag, cx, cy, cz, out):
    """out = D^-1 (b + off-diagonal x): one Jacobi sweep (inv_diag = 0 keeps solids at 0)."""
    px, py, pz = x.shape
    for i in prange(1, px - 1):
        for j in range(1, py - 1):
            for k in range(1, pz - 1):
                out[i, j, k] = inv_diag[i, j, k] * (b[i, j, k]
                                                    + cx * (x[i - 1, j, k] + x[i + 1, j, k])
                                                    + cy * (x[i, j - 1, k] + x[i, j + 1, k])
                                                    + cz * (x[i, j, k - 1] + x[i, j, k + 1]))


@njit(cache=True, parallel=True)
def redblack_sweep(x, b, inv_diag, cx, cy, cz, color, omega):
    """Over-relaxed Gauss-Seidel on the cells of one colour ((i+j+k) % 2 == color).

    Each line is computed whole into a buffer (a loop the compiler vectorises; a cell of one colour
    reads only the other colour), then stored on its colour's cells through a select, which
    vectorises too (measured at 82³, one thread: 0.50 ms float64, 0.28 ms float32, against 0.58 and
    0.50 ms for a stride-2 store loop). Any float dtype: pass cx, cy, cz, omega in x's dtype.
    """
    px, py, pz = x.shape
    for i in prange(1, px - 1):
        line = np.empty(pz, x.dtype)
        for j in range(1, py - 1):
            for k in range(1, pz - 1):
                line[k] = inv_diag[i, j, k] * (b[i, j, k]
                                               + cx * (x[i - 1, j, k] + x[i + 1, j, k])
                                               + cy * (x[i, j - 1, k] + x[i, j + 1, k])
                                               + cz * (x[i, j, k - 1] + x[i, j, k + 1]))
            parity = (color + i + j) % 2
            for k in range(1, pz - 1):
                if k % 2 == parity:
                    x[i, j, k] += omega * (line[k] - x[i, j, k])


@njit(cache=True, parallel=True)
def first_half_sweep(source, b, x, inv_diag, color):
    """The start of a V-cycle level from x = 0: b = source (cast to b's dtype), then the first
    Gauss-Seidel half sweep, which from x = 0 is x = b / diag on the cells of ``color`` and 0 on the
    others. One pass instead of a cast, a fill and a sweep. Interior cells only (ghosts stay 0)."""
    px, py, pz = x.shape
    for i in prange(1, px - 1):
        for j in range(1, py - 1):
            parity = (color + i + j) % 2
            for k in range(1, pz - 1):
                val = b.dtype.type(source[i, j, k])
                b[i, j, k] = val
                x[i, j, k] = inv_diag[i, j, k] * val if k % 2 == parity else 0.0


@njit(cache=True)
def symmetric_gauss_seidel(x, b, inv_diag, cx, cy, cz, sweeps):
    """``sweeps`` red-black Gauss–Seidel sweeps then as many black-red ones (a symmetric smoother),
    serial: the coarsest multigrid level, where a parallel launch costs more than the work."""
    one = x.dtype.type(1.0)
    for s in range(2 * sweeps):
        first = 0 if s < sweeps else 1
        for c in range(2):
            redblack_sweep_serial(x, b, inv_diag, cx, cy, cz, first if c == 0 else 1 - first, one)


@njit(cache=True, parallel=True)
def cast_copy(src, dst):
    """dst[:] = src, converting the dtype (flat arrays)."""
    for n in prange(src.size):
        dst[n] = src[n]


@njit(cache=True, parallel=True, fastmath=REDUCE)
def dot(a, b):
    """a·b of flat arrays (any float dtypes), accumulated in float64."""
    acc = 0.0
    for n in prange(a.size):
        acc += a[n] * b[n]
    return acc


@njit(cache=True, parallel=True, fastmath=REDUCE)
def cg_step(x, r, p, q, alpha):
    """x += α p, r -= α q (flat arrays); returns |r|²."""
    acc = 0.0
    for n in prange(x.size):
        x[n] += alpha * p[n]
        rn = r[n] - alpha * q[n]
        r[n] = rn
        acc += rn * rn
    return acc


@njit(cache=True, parallel=True)
def cg_direction(p, z, beta):
    """p = z + β p (flat arrays; z may be the float32 preconditioner output)."""
    for n in prange(p.size):
        p[n] = z[n] + beta * p[n]


# ------------------------------------------------------------------------------------------------
# Multigrid transfers between a padded fine level and its padded coarse level (cell centred, factor 2)


@njit(cache=True)
def _restrict_weight(a, factor):
    """Weight of fine tap ``a`` (0..3 when coarsened by 2, 0 only when not) along one axis; sum 1."""
    if factor == 1:
        return 1.0
    return 0.125 if (a == 0 or a == 3) else 0.375


@njit(cache=True, parallel=True)
def restrict(fine, coarse, coarse_diag, fx, fy, fz):
    """coarse = Pᵀ fine / (fx fy fz): the transpose of :func:`prolong_add`'s trilinear weights.

    ``fx, fy, fz`` (1 or 2): the coarsening factor per axis (1: that axis is not coarsened, the
    semi-coarsening of an anisotropic grid). Per coarse row, the fine rows of its x and y taps are
    first summed into one line (a vectorised loop), then the z taps are taken from that line.
    The fine array's ghost layer must be 0 (a residual's is).
    """
    nx, ny, nz = fine.shape[0] - 2, fine.shape[1] - 2, fine.shape[2] - 2
    cx, cy, cz = coarse.shape[0] - 2, coarse.shape[1] - 2, coarse.shape[2] - 2
    ta = 4 if fx == 2 else 1
    tb = 4 if fy == 2 else 1
    tc = 4 if fz == 2 else 1
    # z taps per coarse cell: padded fine index of tap 0 and the weights (ghost taps read 0)
    kw = np.empty(tc, fine.dtype)
    for c in range(tc):
        kw[c] = _restrict_weight(c, fz)
    for ci in prange(cx):
        line = np.empty(nz + 2, fine.dtype)
        # padded fine index of the first x tap (fine index 2 ci - 1 when coarsened)
        pi0 = np.int64(2 * ci if fx == 2 else ci + 1)
        for cj in range(cy):
            pj0 = np.int64(2 * cj if fy == 2 else cj + 1)
            line[:] = 0.0
            for a in range(ta):
                pi = pi0 + a
                if pi < 1 or pi > nx:
                    continue
                for b in range(tb):
                    pj = pj0 + b
                    if pj < 1 or pj > ny:
                        continue
                    wab = fine.dtype.type(_restrict_weight(a, fx) * _restrict_weight(b, fy))
                    for kk in range(nz + 2):
                        line[kk] += wab * fine[pi, pj, kk]
            for ck in range(cz):
                if coarse_diag[ci + 1, cj + 1, ck + 1] <= 0.0:
                    coarse[ci + 1, cj + 1, ck + 1] = 0.0
                    continue
                k0 = 2 * ck if fz == 2 else ck + 1  # padded index of the first tap (fine k0 - 1)
                acc = line[k0] * kw[0]
                for c in range(1, tc):
                    if k0 + c <= nz + 1:
                        acc += kw[c] * line[k0 + c]
                coarse[ci + 1, cj + 1, ck + 1] = acc


@njit(cache=True)
def _prolong_pair(i, factor):
    """Padded coarse indices (own, neighbour) and weights of fine cell ``i`` along one axis."""
    if factor == 1:
        return i + 1, i + 1, 1.0, 0.0
    c = i // 2
    n = c + 1 if i % 2 == 1 else c - 1
    return c + 1, n + 1, 0.75, 0.25


@njit(cache=True, parallel=True)
def prolong_add(coarse, fine, fine_diag, fx, fy, fz):
    """fine += P coarse on fluid fine cells: trilinear interpolation of the cell-centred coarse values
    (linear along the axes coarsened by 2, identity along those with factor 1).

    Coarse values outside the coarse grid are the open boundary's 0 (the padded ghost layer). Per
    fine row, the four coarse rows around it are first blended into one line (a vectorised loop),
    then interpolated along z.
    """
    nx, ny, nz = fine.shape[0] - 2, fine.shape[1] - 2, fine.shape[2] - 2
    pcz = coarse.shape[2]
    # z interpolation per fine cell: the two padded coarse indices and their weights
    kc0 = np.empty(nz, np.int64)
    kc1 = np.empty(nz, np.int64)
    kw0 = np.empty(nz, coarse.dtype)
    kw1 = np.empty(nz, coarse.dtype)
    for k in range(nz):
        c0, c1, w0, w1 = _prolong_pair(k, fz)
        kc0[k], kc1[k], kw0[k], kw1[k] = c0, c1, w0, w1
    for i in prange(nx):
        a0, a1, wa0, wa1 = _prolong_pair(i, fx)
        line = np.empty(pcz, coarse.dtype)
        for j in range(ny):
            b0, b1, wb0, wb1 = _prolong_pair(j, fy)
            w00 = coarse.dtype.type(wa0 * wb0)
            w01 = coarse.dtype.type(wa0 * wb1)
            w10 = coarse.dtype.type(wa1 * wb0)
            w11 = coarse.dtype.type(wa1 * wb1)
            for kk in range(pcz):
                line[kk] = (w00 * coarse[a0, b0, kk] + w01 * coarse[a0, b1, kk]
                            + w10 * coarse[a1, b0, kk] + w11 * coarse[a1, b1, kk])
            for k in range(nz):
                if fine_diag[i + 1, j + 1, k + 1] > 0.0:
                    fine[i + 1, j + 1, k + 1] += kw0[k] * line[kc0[k]] + kw1[k] * line[kc1[k]]


# ------------------------------------------------------------------------------------------------
# Setup helpers


@njit(cache=True)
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


# Serial builds of the same operators, for small multigrid levels (a parallel launch there costs more
# than the work, above all on a loaded machine).
redblack_sweep_serial = serial_twin(redblack_sweep)
mg_residual_serial = serial_twin(mg_residual)
first_half_sweep_serial = serial_twin(first_half_sweep)
restrict_serial = serial_twin(restrict)
prolong_add_serial = serial_twin(prolong_add)
