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
# Interpolation helpers (serial). Mostly functions of their own (numerics' module docstring): with every
# helper inlined by numba, ``advect`` took 12.4 s to compile and ``boundary_outflow`` 10.4 s, now 6.7
# and 2.7 s. Those that only the advection kernels call are compiled with their flags (``_AS_KERNELS``),
# so that they round as they did inlined; the per-row helpers of the trace stay inlined (as calls, the
# kernel ran 3-7 % slower), and ``_lerp3`` too (called, LLVM rounds it otherwise by 1e-16).

_AS_KERNELS = {"fastmath": set(FAST), **JIT}


@njit(**JIT)
def _value(field, fx, fy, fz):
    """Trilinear value of ``field`` at fractional indices (:func:`sample_index_bounds` called, not
    inlined at each of its uses here)."""
    val, _, _ = sample_index_bounds(field, fx, fy, fz)
    return val


@njit(**JIT)
def _velocity(u, v, w, px, py, pz, ihx, ihy, ihz):
    """Velocity of the MAC field at local point p [m s-1] (constant extrapolation outside)."""
    a = _value(u, px * ihx, py * ihy - 0.5, pz * ihz - 0.5)
    b = _value(v, px * ihx - 0.5, py * ihy, pz * ihz - 0.5)
    c = _value(w, px * ihx - 0.5, py * ihy - 0.5, pz * ihz)
    return a, b, c


@njit(**JIT)
def _node_line(q, i, j, dx, dy, dz, ext, line):
    """line[k] = q averaged onto the nodes (i, j, k) of another staggering, for k < line.size: along each
    axis, offset 0 reads the node's own sample, +1 the mean of samples (i, i+1), -1 of (i-1, i), clamped
    to the array (the mean of the 8 corners of that box, repeated where an axis has offset 0).

    The four rows of the x and y pairs are summed into ``ext`` (one loop the compiler vectorises), padded
    by their end values (the clamp along z), then the z pair is taken from two shifted views of it.
    Called, not inlined: its three call sites inlined took 1.5 s more to compile, a call per row costs
    under 5 % of the row's work."""
    nx, ny, nzq = q.shape
    i0 = max(i - 1, 0) if dx < 0 else i
    i1 = min(i + 1, nx - 1) if dx > 0 else min(i, nx - 1)
    j0 = max(j - 1, 0) if dy < 0 else j
    j1 = min(j + 1, ny - 1) if dy > 0 else min(j, ny - 1)
    r00, r10, r01, r11 = q[i0, j0], q[i1, j0], q[i0, j1], q[i1, j1]
    for k in range(nzq):
        ext[k + 1] = (r00[k] + r10[k]) + (r01[k] + r11[k])
    ext[0] = ext[1]
    ext[nzq + 1] = ext[nzq]
    e0 = 0 if dz < 0 else 1  # the pair (k - 1, k), (k, k + 1) or (k, k) in q, shifted by the pad
    e1 = 2 if dz > 0 else 1
    lo, hi = ext[e0 : e0 + line.size], ext[e1 : e1 + line.size]
    for k in range(line.size):
        line[k] = 0.125 * (lo[k] + hi[k])


@njit(inline="always", **JIT)
def _offset(o, s):
    """Averaging direction from a storage offset s to a node offset o (both 0 or 0.5)."""
    if o == s:
        return 0
    return 1 if o > s else -1


@njit(**_AS_KERNELS)
def _extent(q, ox, oy, oz, hx, hy, hz):
    """The box spanned by a field's samples [m]: a face array has one more sample along its own axis
    (offset 0) than there are cells."""
    nx, ny, nz = q.shape
    return (
        (nx - 1) * hx if ox == 0.0 else nx * hx,
        (ny - 1) * hy if oy == 0.0 else ny * hy,
        (nz - 1) * hz if oz == 0.0 else nz * hz,
    )


@njit(inline="always", **JIT)
def _lerp3(low, m, c, p, t):
    """Linear interpolation at t between (m, c) when ``low``, else between (c, p). Both are computed and
    one kept by weights 1 and 0 (exact: a x 1 + b x 0 is a, for finite values). A choice between two
    loads would be compiled as a load from a chosen address, which does not vectorise (a gather); a
    select of the two results lets the compiler move each load into its arm, and the vectorised loop
    then loads m and p through masked loads (slow on AMD Zen 1: the advection 23 % slower)."""
    return _pick(low, m + (c - m) * t, c + (p - c) * t)


@njit(fastmath=False, **JIT)
def _pick(low, a, b):
    """a when ``low``, else b, by weights 1 and 0 (exact for finite values). Without fastmath (the
    flags are set so that the caller's are not inherited): reassociated, the weighted sum would not be
    exact."""
    w = 1.0 if low else 0.0
    return a * w + b * (1.0 - w)


@njit(**_AS_KERNELS)
def _far_nodes(la, lb, lc, sx, sy, sz):
    """How many nodes of a row move more than one cell along an axis (|velocity| dt / h > 1; a NaN is not
    counted: it gives NaN either way). A count, not a maximum: an integer sum vectorises."""
    far = 0
    for k in range(la.size):
        far += (abs(la[k]) * sx > 1.0) | (abs(lb[k]) * sy > 1.0) | (abs(lc[k]) * sz > 1.0)
    return far


# ------------------------------------------------------------------------------------------------
# Advection (step 3) and the MacCormack correction


@threaded(rows=lambda q, *_: q.shape[0], fastmath=set(FAST))
def advect(r0, r1, q, ox, oy, oz, u, v, w, hx, hy, hz, dt, outside_zero, mask, out, qmin, qmax, bounds):
    """Semi-Lagrangian advection of ``q`` stored at local positions ((i+ox)hx, (j+oy)hy, (k+oz)hz),
    departure points x - u dt (the paper's; :func:`advect_midpoint` for the midpoint rule).

    out = mask q(departure point) (``mask``: q's shape, 1.0 / 0.0, the open faces or fluid cells: no
    separate masking pass, and masked samples are not traced, 0 as a multiplication would give);
    when ``bounds``, qmin/qmax get the stencil bounds there (MacCormack's limiter; semi-Lagrangian
    skips them: two stores per sample fewer).
    ``outside_zero``: a departure point outside the box samples 0 (clean air entering), else the
    nearest value (zero-gradient open boundary).

    Per row (i, j) the velocity at its nodes is averaged first (:func:`_node_line`). Where no node of
    the row moves more than one cell (no bounds asked: the usual steps), the departure point lies
    between the neighbouring samples and the inner nodes are sampled by :func:`_near_row`, which
    vectorises; the others by the general trace (:func:`_trace_row`).
    """
    ny, nz = q.shape[1], q.shape[2]
    ext = np.empty(max(u.shape[2], v.shape[2], w.shape[2]) + 2)
    la, lb, lc = np.empty(nz), np.empty(nz), np.empty(nz)  # the velocity at the nodes of a row
    flat = (q.reshape(-1), mask.reshape(-1), out.reshape(-1))  # views (the arrays are C-contiguous)
    o, h, uvw = (ox, oy, oz), (hx, hy, hz), (u, v, w)
    near_ok = not bounds and nz >= 3
    for i in range(r0, r1):
        for j in range(ny):
            _node_lines(u, v, w, i, j, ox, oy, oz, ext, la, lb, lc)
            near = near_ok and _far_nodes(la, lb, lc, abs(dt) / hx, abs(dt) / hy, abs(dt) / hz) == 0
            if near:
                _near_row(q, flat, i, j, o, la, lb, lc, h, dt, outside_zero)
            step = nz - 1 if near else 1  # near: the two end nodes
            _trace_row(q, i, j, step, o, uvw, la, lb, lc, h, dt, False, outside_zero, mask, out, qmin, qmax, bounds)


@threaded(rows=lambda q, *_: q.shape[0], fastmath=set(FAST))
def advect_midpoint(r0, r1, q, ox, oy, oz, u, v, w, hx, hy, hz, dt, outside_zero, mask, out, qmin, qmax, bounds):
    """:func:`advect` with the departure point by the midpoint rule (``backtrace: rk2``): the velocity at
    x - u dt / 2 traced back. A kernel of its own, so that a scene without it does not compile it."""
    ny, nz = q.shape[1], q.shape[2]
    ext = np.empty(max(u.shape[2], v.shape[2], w.shape[2]) + 2)
    la, lb, lc = np.empty(nz), np.empty(nz), np.empty(nz)
    o, h, uvw = (ox, oy, oz), (hx, hy, hz), (u, v, w)
    for i in range(r0, r1):
        for j in range(ny):
            _node_lines(u, v, w, i, j, ox, oy, oz, ext, la, lb, lc)
            _trace_row(q, i, j, 1, o, uvw, la, lb, lc, h, dt, True, outside_zero, mask, out, qmin, qmax, bounds)


@njit(inline="always", **JIT)
def _node_lines(u, v, w, i, j, ox, oy, oz, ext, la, lb, lc):
    """The three velocity components averaged onto the nodes of row (i, j) of a field stored at offsets
    (ox, oy, oz) (the departure velocity; :func:`_node_line`)."""
    _node_line(u, i, j, _offset(ox, 0.0), _offset(oy, 0.5), _offset(oz, 0.5), ext, la)
    _node_line(v, i, j, _offset(ox, 0.5), _offset(oy, 0.0), _offset(oz, 0.5), ext, lb)
    _node_line(w, i, j, _offset(ox, 0.5), _offset(oy, 0.5), _offset(oz, 0.0), ext, lc)


@njit(inline="always", **JIT)
def _trace_row(q, i, j, step, o, uvw, la, lb, lc, h, dt, midpoint, outside_zero, mask, out, qmin, qmax, bounds):
    """The general trace of the nodes k = 0, step, 2 step, ... of row (i, j): any distance, the midpoint
    rule when ``midpoint`` (the velocity ``uvw`` at x - u dt / 2 traced back), the limiter's bounds when
    ``bounds``. ``o``, ``h``: the field's offsets and the spacing. Inlined: the per-node loop of the
    MacCormack trace ran 7 % slower as a call (``midpoint`` a constant at each call site, whose branch
    numba drops)."""
    (ox, oy, oz), (hx, hy, hz), (u, v, w) = o, h, uvw
    ihx, ihy, ihz = 1.0 / hx, 1.0 / hy, 1.0 / hz
    lx, ly, lz = _extent(q, ox, oy, oz, hx, hy, hz)
    for k in range(0, q.shape[2], step):
        val, lo, hi = 0.0, 0.0, 0.0  # a closed face or solid cell: 0, nothing to trace
        if mask[i, j, k] != 0.0:
            a, b, c = la[k], lb[k], lc[k]
            px, py, pz = (i + ox) * hx, (j + oy) * hy, (k + oz) * hz
            if midpoint:
                a, b, c = _velocity(u, v, w, px - 0.5 * dt * a, py - 0.5 * dt * b, pz - 0.5 * dt * c, ihx, ihy, ihz)
            dx, dy, dz = px - dt * a, py - dt * b, pz - dt * c
            gone = outside_zero and (dx < 0.0 or dx > lx or dy < 0.0 or dy > ly or dz < 0.0 or dz > lz)
            if not gone:
                val, lo, hi = sample_index_bounds(q, dx * ihx - ox, dy * ihy - oy, dz * ihz - oz)
                val *= mask[i, j, k]
        out[i, j, k] = val
        if bounds:
            qmin[i, j, k] = lo
            qmax[i, j, k] = hi


@njit(**_AS_KERNELS)
def _near_row(q, flat, i, j, o, la, lb, lc, h, dt, outside_zero):
    """The inner nodes k = 1 .. nz-2 of row (i, j) of :func:`advect` when every departure point lies
    within one cell of its node: the trilinear sample reads the 3 x 3 x 3 samples around the node
    (rows clamped to the array, as the general sample clamps) and interpolates along z, y, then x
    between the lower or upper pair of each (:func:`_lerp3`): no gathers, so the loop vectorises.
    ``flat``: flat views of q, the mask and out. Indices are unsigned and flat (numba tests a signed
    index for wraparound, and a view per row costs more than the row's work)."""
    nx, ny, nz = q.shape
    U = np.uint64
    one, sny, snz = U(1), U(ny), U(nz)
    im, ip, jm, jp = U(max(i - 1, 0)), U(min(i + 1, nx - 1)), U(max(j - 1, 0)), U(min(j + 1, ny - 1))
    ui, uj = U(i), U(j)
    r0, r1, r2 = (im * sny + jm) * snz, (im * sny + uj) * snz, (im * sny + jp) * snz  # flat row starts
    r3, r4, r5 = (ui * sny + jm) * snz, (ui * sny + uj) * snz, (ui * sny + jp) * snz
    r6, r7, r8 = (ip * sny + jm) * snz, (ip * sny + uj) * snz, (ip * sny + jp) * snz
    qf, mf, of = flat
    (ox, oy, oz), (hx, hy, hz) = o, h
    lx, ly, lz = _extent(q, ox, oy, oz, hx, hy, hz)
    ihx, ihy, ihz = 1.0 / hx, 1.0 / hy, 1.0 / hz
    fi, fj = float(i), float(j)
    px, py = (fi + ox) * hx, (fj + oy) * hy
    for n in range(one, U(nz - 1)):
        fk = float(n)
        dx, dy, dz = px - dt * la[n], py - dt * lb[n], (fk + oz) * hz - dt * lc[n]
        fx, fy, fz = dx * ihx - ox, dy * ihy - oy, dz * ihz - oz
        xl, yl, zl = fx < fi, fy < fj, fz < fk  # the departure point below the node along each axis
        tx = fx - (fi - 1.0 if xl else fi)
        ty = fy - (fj - 1.0 if yl else fj)
        tz = fz - (fk - 1.0 if zl else fk)
        m, p = n - one, n + one
        s0 = _lerp3(zl, qf[r0 + m], qf[r0 + n], qf[r0 + p], tz)
        s1 = _lerp3(zl, qf[r1 + m], qf[r1 + n], qf[r1 + p], tz)
        s2 = _lerp3(zl, qf[r2 + m], qf[r2 + n], qf[r2 + p], tz)
        s3 = _lerp3(zl, qf[r3 + m], qf[r3 + n], qf[r3 + p], tz)
        s4 = _lerp3(zl, qf[r4 + m], qf[r4 + n], qf[r4 + p], tz)
        s5 = _lerp3(zl, qf[r5 + m], qf[r5 + n], qf[r5 + p], tz)
        s6 = _lerp3(zl, qf[r6 + m], qf[r6 + n], qf[r6 + p], tz)
        s7 = _lerp3(zl, qf[r7 + m], qf[r7 + n], qf[r7 + p], tz)
        s8 = _lerp3(zl, qf[r8 + m], qf[r8 + n], qf[r8 + p], tz)
        val = _lerp3(xl, _lerp3(yl, s0, s1, s2, ty), _lerp3(yl, s3, s4, s5, ty), _lerp3(yl, s6, s7, s8, ty), tx)
        if outside_zero:
            gone = (dx < 0.0) | (dx > lx) | (dy < 0.0) | (dy > ly) | (dz < 0.0) | (dz > lz)
            val = 0.0 if gone else val
        keep = mf[r4 + n]
        of[r4 + n] = val * keep if keep != 0.0 else 0.0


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
        acc += _value(density, qx * ihx - 0.5, qy * ihy - 0.5, qz * ihz - 0.5)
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
