"""Numba kernels of the cloud's advection (step 3, and the cloud density of B4) and of its outflow through
the open box faces. Arrays and scalars in, results into preallocated arrays.

Layout (a MAC grid, see ``model``): cell arrays ``(nx, ny, nz)``; face arrays ``u (nx+1, ny, nz)``,
``v (nx, ny+1, nz)``, ``w (nx, ny, nz+1)``. Positions are local: 0 at the grid corner ``lo``.
Every loop kernel is a :func:`~kegon.framework.numerics.threaded` kernel over the rows [r0, r1) of its
outer index, called with its number of items first.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from kegon.framework.numerics import FAST, JIT, STREAMING_FROM, SUM, sample_index_bounds, threaded

# ------------------------------------------------------------------------------------------------
# Interpolation helpers (serial, inlined into the kernels)


@njit(**JIT)
def _velocity(u, v, w, px, py, pz, ihx, ihy, ihz):
    """Velocity of the MAC field at local point p [m s-1] (constant extrapolation outside)."""
    a, _, _ = sample_index_bounds(u, px * ihx, py * ihy - 0.5, pz * ihz - 0.5)
    b, _, _ = sample_index_bounds(v, px * ihx - 0.5, py * ihy, pz * ihz - 0.5)
    c, _, _ = sample_index_bounds(w, px * ihx - 0.5, py * ihy - 0.5, pz * ihz)
    return a, b, c


@njit(inline="always", **JIT)
def _node_sample(q, i, j, k, dx, dy, dz):
    """q averaged onto a grid node of another staggering: along each axis, offset 0 reads the node's own
    sample, +1 the mean of samples (i, i+1), -1 of (i-1, i), clamped to the array (the 8 corners of that
    box, repeated where an axis has offset 0)."""
    nx, ny, nz = q.shape
    i0 = max(i - 1, 0) if dx < 0 else i
    i1 = min(i + 1, nx - 1) if dx > 0 else min(i, nx - 1)
    j0 = max(j - 1, 0) if dy < 0 else j
    j1 = min(j + 1, ny - 1) if dy > 0 else min(j, ny - 1)
    k0 = max(k - 1, 0) if dz < 0 else k
    k1 = min(k + 1, nz - 1) if dz > 0 else min(k, nz - 1)
    # never negative: unsigned, so that numba indexes without its wraparound test (numerics)
    i0, i1, j0, j1, k0, k1 = np.uint64(i0), np.uint64(i1), np.uint64(j0), np.uint64(j1), np.uint64(k0), np.uint64(k1)
    return 0.125 * (
        q[i0, j0, k0]
        + q[i1, j0, k0]
        + q[i0, j1, k0]
        + q[i1, j1, k0]
        + q[i0, j0, k1]
        + q[i1, j0, k1]
        + q[i0, j1, k1]
        + q[i1, j1, k1]
    )


@njit(inline="always", **JIT)
def _offset(o, s):
    """Averaging direction from a storage offset s to a node offset o (both 0 or 0.5)."""
    if o == s:
        return 0
    return 1 if o > s else -1


# ------------------------------------------------------------------------------------------------
# Advection (step 3) and the MacCormack correction


@threaded(rows=lambda q, *_: q.shape[0], fastmath=set(FAST))
def advect(r0, r1, q, ox, oy, oz, u, v, w, hx, hy, hz, dt, rk2, outside_zero, mask, out, qmin, qmax, bounds):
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
    for i in range(r0, r1):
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
                    a, b, c = _velocity(u, v, w, px - 0.5 * dt * a, py - 0.5 * dt * b, pz - 0.5 * dt * c, ihx, ihy, ihz)
                dx = px - dt * a
                dy = py - dt * b
                dz = pz - dt * c
                if outside_zero and (dx < 0.0 or dx > lx or dy < 0.0 or dy > ly or dz < 0.0 or dz > lz):
                    out[i, j, k] = 0.0
                    if bounds:
                        qmin[i, j, k] = 0.0
                        qmax[i, j, k] = 0.0
                    continue
                val, lo, hi = sample_index_bounds(q, dx * ihx - ox, dy * ihy - oy, dz * ihz - oz)
                out[i, j, k] = val * mask[i, j, k]
                if bounds:
                    qmin[i, j, k] = lo
                    qmax[i, j, k] = hi


@threaded(rows=lambda forward, *_: forward.size, parallel_from=STREAMING_FROM)
def maccormack_correct(r0, r1, forward, original, backward, qmin, qmax, out):
    """out = forward + (original - backward)/2, clamped to the forward stencil bounds (the limiter).

    Flat (1-d) views of equally shaped arrays.
    """
    forward, original, backward = forward[r0:r1], original[r0:r1], backward[r0:r1]
    qmin, qmax, out = qmin[r0:r1], qmax[r0:r1], out[r0:r1]
    for n in range(out.size):
        val = forward[n] + 0.5 * (original[n] - backward[n])
        out[n] = min(max(val, qmin[n]), qmax[n])


@threaded(rows=lambda q, mask: q.size, parallel_from=STREAMING_FROM)
def multiply(r0, r1, q, mask):
    """q *= mask, elementwise on flat views (zero the closed faces or solid cells)."""
    q, mask = q[r0:r1], mask[r0:r1]
    for n in range(q.size):
        q[n] *= mask[n]


# ------------------------------------------------------------------------------------------------
# Outflow through the open boundary (budget of the cloud)


@njit(**JIT)
def _face_outflow(density, u, v, w, px, py, pz, un, dt, hx, hy, hz, area, hn):
    """Mass leaving through one boundary face in dt: ∫ D(x_f - u s) u_n ds along the characteristic."""
    if un <= 0.0:
        return 0.0
    ihx, ihy, ihz = 1.0 / hx, 1.0 / hy, 1.0 / hz
    a, b, c = _velocity(u, v, w, px, py, pz, ihx, ihy, ihz)
    steps = int(math.ceil(un * dt / hn)) * 2 + 1  # noqa: RUF046 (compiled, math.ceil's type is numba's)
    if steps > 256:
        steps = 256
    acc = 0.0
    for s in range(steps):
        tau = (s + 0.5) * dt / steps
        qx = px - a * tau
        qy = py - b * tau
        qz = pz - c * tau
        val, _, _ = sample_index_bounds(density, qx * ihx - 0.5, qy * ihy - 0.5, qz * ihz - 0.5)
        acc += val
    return acc / steps * un * dt * area


@threaded(rows=lambda density, *_: max(density.shape[0], density.shape[1]), reduce=SUM, parallel_from=STREAMING_FROM)
def boundary_outflow(r0, r1, density, u, v, w, hx, hy, hz, dt):
    """Cloud (sum of D times cell volume) leaving through the six open box faces during dt.

    Each face integrates D along the straight characteristic through it (the density sampled
    upstream), so the estimate holds for time steps far above the CFL limit too. Rows: j of the x faces,
    i of the y and z faces.
    """
    nx, ny, nz = density.shape
    lx, ly, lz = nx * hx, ny * hy, nz * hz
    ax, ay, az = hy * hz, hx * hz, hx * hy
    out_x = 0.0
    for j in range(r0, min(r1, ny)):
        for k in range(nz):
            py = (j + 0.5) * hy
            pz = (k + 0.5) * hz
            lo_face = _face_outflow(density, u, v, w, 0.0, py, pz, -u[0, j, k], dt, hx, hy, hz, ax, hx)
            hi_face = _face_outflow(density, u, v, w, lx, py, pz, u[nx, j, k], dt, hx, hy, hz, ax, hx)
            out_x += lo_face + hi_face
    out_y = 0.0
    for i in range(r0, min(r1, nx)):
        for k in range(nz):
            px = (i + 0.5) * hx
            pz = (k + 0.5) * hz
            lo_face = _face_outflow(density, u, v, w, px, 0.0, pz, -v[i, 0, k], dt, hx, hy, hz, ay, hy)
            hi_face = _face_outflow(density, u, v, w, px, ly, pz, v[i, ny, k], dt, hx, hy, hz, ay, hy)
            out_y += lo_face + hi_face
    out_z = 0.0
    for i in range(r0, min(r1, nx)):
        for j in range(ny):
            px = (i + 0.5) * hx
            py = (j + 0.5) * hy
            lo_face = _face_outflow(density, u, v, w, px, py, 0.0, -w[i, j, 0], dt, hx, hy, hz, az, hz)
            hi_face = _face_outflow(density, u, v, w, px, py, lz, w[i, j, nz], dt, hx, hy, hz, az, hz)
            out_z += lo_face + hi_face
    out = out_x + out_y + out_z
    return out
