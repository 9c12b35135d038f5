"""Numba kernels of the pressure Poisson problem (steps 5–6): the operator, smoothers, multigrid transfers
and the pieces of conjugate gradients. Arrays and scalars in, results into preallocated arrays.

Arrays are *padded* cell arrays ``(nx+2, ny+2, nz+2)``: the ghost layer is the open (Dirichlet, zero)
boundary, solid cells keep the value 0 and have ``diag == 0``. A = -∇² with couplings c = 1/h² per axis
(:func:`kegon.framework.numerics.poisson7`). The multigrid kernels take any float dtype: pass the
couplings in the arrays' dtype (a float64 scalar would widen a float32 kernel).

The Jacobi sweep and CG's x, r update are numerics' (``jacobi_sweep``, ``cg_step``). Every loop kernel is a
:func:`~kegon.framework.numerics.threaded` kernel over the rows [r0, r1) of its
outer index (interior rows: padded row r0 + 1 first), called with its number of cells first.
"""

from __future__ import annotations

import functools
import itertools

import numpy as np
from numba import njit

from kegon.framework.numerics import FAST, JIT, STENCIL_FROM, STREAMING_FROM, SUM, poisson7, stencil7, threaded


def _interior(x, *_):
    """The interior rows of a padded array, the rows of a kernel over it."""
    return x.shape[0] - 2


# -- the operator and its residual ------------------------------------------------------------------


@threaded(rows=_interior, reduce=SUM, fastmath=set(FAST), parallel_from=STENCIL_FROM)
def poisson_apply_dot(r0, r1, x, diag, cx, cy, cz, out):
    """out = A x on fluid cells (0 elsewhere; x must be 0 on solid and ghost cells); returns x·out
    (CG's pᵀAp in the same pass). The stencil is evaluated on every cell and the solid ones selected
    away (as in :func:`mg_residual`): a branch around it kept the loop from vectorising (3.2 -> 1.1 ms on
    82³ padded cells, the same bits)."""
    _, py, pz = x.shape
    acc = 0.0
    for i in range(r0 + 1, r1 + 1):
        for j in range(1, py - 1):
            for k in range(1, pz - 1):
                d = diag[i, j, k]
                val = poisson7(x, d, i, j, k, cx, cy, cz)
                val = val if d > 0.0 else 0.0
                out[i, j, k] = val
                acc += x[i, j, k] * val
    return acc


@threaded(rows=_interior, reduce=SUM, fastmath=set(FAST), parallel_from=STENCIL_FROM)
def poisson_residual(r0, r1, x, b, diag, cx, cy, cz, r):
    """r = b - A x on fluid cells, 0 elsewhere; returns |r|². Selected, not branched, as in
    :func:`poisson_apply_dot` (3.7 -> 1.3 ms on 82³ padded cells; r has the same bits, |r|² is summed
    in another order: it differs in the last bits)."""
    _, py, pz = x.shape
    acc = 0.0
    for i in range(r0 + 1, r1 + 1):
        for j in range(1, py - 1):
            for k in range(1, pz - 1):
                d = diag[i, j, k]
                val = b[i, j, k] - poisson7(x, d, i, j, k, cx, cy, cz)
                val = val if d > 0.0 else 0.0
                r[i, j, k] = val
                acc += val * val
    return acc


@threaded(rows=_interior, parallel_from=STENCIL_FROM)
def mg_residual(r0, r1, x, b, diag, cx, cy, cz, r):
    """r = b - A x on fluid cells, 0 elsewhere, without the norm (multigrid levels)."""
    _, py, pz = x.shape
    for i in range(r0 + 1, r1 + 1):
        for j in range(1, py - 1):
            for k in range(1, pz - 1):
                d = diag[i, j, k]
                val = b[i, j, k] - poisson7(x, d, i, j, k, cx, cy, cz)
                r[i, j, k] = val if d > 0.0 else 0.0


# -- smoothers --------------------------------------------------------------------------------------


@njit(**JIT)
def _sweep_plane(i, x, b, inv_diag, cx, cy, cz, color, omega, line):
    """Over-relaxed Gauss-Seidel on the cells of one colour ((i+j+k) % 2 == color) of the plane i.

    Each line is computed whole into ``line`` (a loop the compiler vectorises; a cell of one colour
    reads only the other colour), then the updated line is selected into ``line`` (new value on the
    colour's cells, the old one on the others) and copied into x whole. Selected into x directly, the
    compiler makes the store a masked one (``vmaskmovps``), microcoded on AMD Zen 1: the half sweep
    took twice as long there (3.3 against 1.6 ms on 82³ cells, the same bits)."""
    _, py, pz = x.shape
    for j in range(1, py - 1):
        for k in range(1, pz - 1):
            line[k] = inv_diag[i, j, k] * stencil7(b[i, j, k], x, i, j, k, cx, cy, cz)
        parity = (color + i + j) % 2
        for k in range(1, pz - 1):
            old = x[i, j, k]
            new = old + omega * (line[k] - old)
            line[k] = new if k % 2 == parity else old
        for k in range(1, pz - 1):
            x[i, j, k] = line[k]


@threaded(rows=_interior, parallel_from=STENCIL_FROM)
def redblack_sweep(r0, r1, x, b, inv_diag, cx, cy, cz, color, omega):
    """Over-relaxed Gauss-Seidel on the cells of one colour ((i+j+k) % 2 == color), plane by plane."""
    line = np.empty(x.shape[2], x.dtype)
    for i in range(r0 + 1, r1 + 1):
        _sweep_plane(i, x, b, inv_diag, cx, cy, cz, color, omega, line)


@threaded(rows=_interior, parallel_from=STENCIL_FROM)
def redblack_pair(r0, r1, x, b, inv_diag, cx, cy, cz, first, omega):
    """Half sweeps of colour ``first`` then of the other, in one pass over the planes: the second colour
    lags one plane, so that its cells read the first colour's new values on both neighbouring planes,
    and the planes are read from memory once, not twice (on a host whose memory is shared, the sweeps
    wait for it). The second colour is left out on the chunk's first and last planes, where the next
    chunk may not yet have swept the first colour: :func:`sweep_planes` does them after the call, on
    ``pair_edges(cuts)``. Together the same values as the two half sweeps, for any chunks."""
    line = np.empty(x.shape[2], x.dtype)
    second = 1 - first
    for i in range(r0 + 1, r1 + 1):
        _sweep_plane(i, x, b, inv_diag, cx, cy, cz, first, omega, line)
        if i >= r0 + 3:
            _sweep_plane(i - 1, x, b, inv_diag, cx, cy, cz, second, omega, line)


@functools.lru_cache(maxsize=64)
def pair_edges(cuts: tuple[int, ...]) -> np.ndarray:
    """The padded planes :func:`redblack_pair` leaves to :func:`sweep_planes`: each chunk's first and
    last (``cuts``: the chunks' row bounds). Cached: a V-cycle asks for the same few."""
    planes = {p for r0, r1 in itertools.pairwise(cuts) for p in (r0 + 1, r1) if r1 > r0}
    out = np.array(sorted(planes), np.int64)
    out.flags.writeable = False
    return out


@njit(**JIT)
def sweep_planes(x, b, inv_diag, cx, cy, cz, color, omega, planes):
    """The half sweep of ``color`` on the listed padded planes only (serial: a few planes)."""
    line = np.empty(x.shape[2], x.dtype)
    for t in range(planes.size):
        _sweep_plane(planes[t], x, b, inv_diag, cx, cy, cz, color, omega, line)


@threaded(rows=lambda source, b, x, inv_diag, color: x.shape[0] - 2, parallel_from=STENCIL_FROM)
def first_half_sweep(r0, r1, source, b, x, inv_diag, color):
    """The start of a V-cycle level from x = 0: b = source (cast to b's dtype), then the first
    Gauss-Seidel half sweep, which from x = 0 is x = b / diag on the cells of ``color`` and 0 on the
    others. One pass instead of a cast, a fill and a sweep. Interior cells only (ghosts stay 0)."""
    _, py, pz = x.shape
    for i in range(r0 + 1, r1 + 1):
        for j in range(1, py - 1):
            parity = (color + i + j) % 2
            for k in range(1, pz - 1):
                val = b.dtype.type(source[i, j, k])
                b[i, j, k] = val
                x[i, j, k] = inv_diag[i, j, k] * val if k % 2 == parity else 0.0


@njit(**JIT)
def symmetric_gauss_seidel(x, b, inv_diag, cx, cy, cz, sweeps):
    """``sweeps`` red-black Gauss–Seidel sweeps then as many black-red ones (a symmetric smoother),
    serial: the coarsest multigrid level, where a parallel launch costs more than the work. It sweeps
    :func:`redblack_sweep`'s planes itself: that kernel called here with r0 = 0, a literal, was compiled
    a second time for it."""
    one = x.dtype.type(1.0)
    line = np.empty(x.shape[2], x.dtype)
    for s in range(2 * sweeps):
        first = 0 if s < sweeps else 1
        for c in range(2):
            color = first if c == 0 else 1 - first
            for i in range(1, x.shape[0] - 1):
                _sweep_plane(i, x, b, inv_diag, cx, cy, cz, color, one, line)


@njit(**JIT)
def band_gauss_seidel(x, b, inv_diag, cx, cy, cz, cells, sweeps, backward):
    """``sweeps`` Gauss–Seidel sweeps over the listed cells only (``cells``: flat indices into the padded
    arrays), in list order, or in reverse order when ``backward`` (the adjoint sweep: a forward sweep
    before the coarse correction and a backward one after it keep the V-cycle symmetric). Serial."""
    _, py, pz = x.shape
    sx, sy = py * pz, pz
    xf, bf, df = x.ravel(), b.ravel(), inv_diag.ravel()
    m = cells.size
    for _ in range(sweeps):
        for t in range(m):
            c = cells[m - 1 - t] if backward else cells[t]
            s = bf[c] + cx * (xf[c - sx] + xf[c + sx]) + cy * (xf[c - sy] + xf[c + sy]) + cz * (xf[c - 1] + xf[c + 1])
            xf[c] = df[c] * s


# -- conjugate gradients ----------------------------------------------------------------------------


@threaded(rows=lambda src, dst: src.size, parallel_from=STREAMING_FROM)
def cast_copy(r0, r1, src, dst):
    """dst[:] = src, converting the dtype (flat arrays)."""
    src, dst = src[r0:r1], dst[r0:r1]  # the chunk's views: indices from 0 (see numerics: the loops vectorise)
    for n in range(src.size):
        dst[n] = src[n]


@threaded(rows=lambda a, b: a.size, reduce=SUM, fastmath=set(FAST), parallel_from=STREAMING_FROM)
def dot(r0, r1, a, b):
    """a·b of flat arrays (any float dtypes), accumulated in float64."""
    a, b = a[r0:r1], b[r0:r1]
    acc = 0.0
    for n in range(a.size):
        acc += a[n] * b[n]
    return acc


@threaded(rows=lambda p, z, beta: p.size, parallel_from=STREAMING_FROM)
def cg_direction(r0, r1, p, z, beta):
    """p = z + β p (flat arrays; z may be the float32 preconditioner output)."""
    p, z = p[r0:r1], z[r0:r1]
    for n in range(p.size):
        p[n] = z[n] + beta * p[n]


# -- multigrid transfers between a padded fine level and its padded coarse level ---------------------


@njit(**JIT)
def _restrict_weight(a, factor):
    """Weight of fine tap ``a`` (0..3 when coarsened by 2, 0 only when not) along one axis; sum 1."""
    if factor == 1:
        return 1.0
    return 0.125 if (a == 0 or a == 3) else 0.375


@threaded(rows=lambda fine, coarse, *_: coarse.shape[0] - 2, parallel_from=STENCIL_FROM)
def restrict(r0, r1, fine, coarse, coarse_diag, fx, fy, fz):
    """coarse = Pᵀ fine / (fx fy fz): the transpose of :func:`prolong_add`'s trilinear weights.

    ``fx, fy, fz`` (1 or 2): the coarsening factor per axis (1: that axis is not coarsened, the
    semi-coarsening of an anisotropic grid). Per coarse row, the fine rows of its x and y taps are
    first summed into one line (a vectorised loop), then the z taps are taken from that line.
    The fine array's ghost layer must be 0 (a residual's is).
    """
    nx, ny, nz = fine.shape[0] - 2, fine.shape[1] - 2, fine.shape[2] - 2
    cy, cz = coarse.shape[1] - 2, coarse.shape[2] - 2
    ta = 4 if fx == 2 else 1
    tb = 4 if fy == 2 else 1
    tc = 4 if fz == 2 else 1
    # z taps per coarse cell: padded fine index of tap 0 and the weights (ghost taps read 0)
    kw = np.empty(tc, fine.dtype)
    for c in range(tc):
        kw[c] = _restrict_weight(c, fz)
    # z coarsened: the coarse cells whose four taps lie in the line, as one affine loop (it vectorises;
    # through the tap loop and its bound test it did not: restrict took twice as long)
    full = (cz if 2 * cz <= nz else cz - 1) if fz == 2 else 0
    w0, w1 = fine.dtype.type(_restrict_weight(0, 2)), fine.dtype.type(_restrict_weight(1, 2))
    for ci in range(r0, r1):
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
            crow, drow = coarse[ci + 1, cj + 1], coarse_diag[ci + 1, cj + 1]
            for ck in range(full):
                acc = line[2 * ck] * w0 + w1 * line[2 * ck + 1] + w1 * line[2 * ck + 2] + w0 * line[2 * ck + 3]
                crow[ck + 1] = acc if drow[ck + 1] > 0.0 else 0.0
            # the other cells, stored through a select (no conditional store: numerics' module docstring)
            for ck in range(full, cz):
                k0 = 2 * ck if fz == 2 else ck + 1  # padded index of the first tap (fine k0 - 1)
                acc = line[k0] * kw[0]
                for c in range(1, tc):
                    if k0 + c <= nz + 1:
                        acc += kw[c] * line[k0 + c]
                crow[ck + 1] = acc if drow[ck + 1] > 0.0 else 0.0


@njit(**JIT)
def _prolong_pair(i, factor):
    """Padded coarse indices (own, neighbour) and weights of fine cell ``i`` along one axis."""
    if factor == 1:
        return i + 1, i + 1, 1.0, 0.0
    c = i // 2
    n = c + 1 if i % 2 == 1 else c - 1
    return c + 1, n + 1, 0.75, 0.25


@threaded(rows=lambda coarse, fine, *_: fine.shape[0] - 2, parallel_from=STENCIL_FROM)
def prolong_add(r0, r1, coarse, fine, fine_diag, fx, fy, fz):
    """fine += P coarse on fluid fine cells: trilinear interpolation of the cell-centred coarse values
    (linear along the axes coarsened by 2, identity along those with factor 1).

    Coarse values outside the coarse grid are the open boundary's 0 (the padded ghost layer). Per
    fine row, the four coarse rows around it are first blended into one line (a vectorised loop),
    then interpolated along z: where z is coarsened, in an affine loop (2.8x faster than through
    index arrays, which the compiler does not vectorise; the same bits).
    """
    ny, nz = fine.shape[1] - 2, fine.shape[2] - 2
    pcz = coarse.shape[2]
    # z interpolation per fine cell: the two padded coarse indices and their weights
    kc0 = np.empty(nz, np.int64)
    kc1 = np.empty(nz, np.int64)
    kw0 = np.empty(nz, coarse.dtype)
    kw1 = np.empty(nz, coarse.dtype)
    for k in range(nz):
        c0, c1, w0, w1 = _prolong_pair(k, fz)
        kc0[k], kc1[k], kw0[k], kw1[k] = c0, c1, w0, w1
    up = np.empty(nz + 1, coarse.dtype)  # a fine row's z-interpolated line (z coarsened)
    q, r = coarse.dtype.type(0.75), coarse.dtype.type(0.25)
    for i in range(r0, r1):
        a0, a1, wa0, wa1 = _prolong_pair(i, fx)
        line = np.empty(pcz, coarse.dtype)
        for j in range(ny):
            b0, b1, wb0, wb1 = _prolong_pair(j, fy)
            w00 = coarse.dtype.type(wa0 * wb0)
            w01 = coarse.dtype.type(wa0 * wb1)
            w10 = coarse.dtype.type(wa1 * wb0)
            w11 = coarse.dtype.type(wa1 * wb1)
            for kk in range(pcz):
                line[kk] = (
                    w00 * coarse[a0, b0, kk]
                    + w01 * coarse[a0, b1, kk]
                    + w10 * coarse[a1, b0, kk]
                    + w11 * coarse[a1, b1, kk]
                )
            if fz == 2:  # fine 2m from coarse m and its lower neighbour, 2m + 1 from m and its upper one
                for m in range((nz + 1) // 2):  # affine, so that it vectorises (the index arrays: gathers)
                    up[2 * m] = q * line[m + 1] + r * line[m]
                    up[2 * m + 1] = q * line[m + 1] + r * line[m + 2]
                row, drow = fine[i + 1, j + 1], fine_diag[i + 1, j + 1]
                for k in range(nz):  # selected, not branched (numerics' module docstring)
                    row[k + 1] += up[k] if drow[k + 1] > 0.0 else 0.0
                continue
            for k in range(nz):
                if fine_diag[i + 1, j + 1, k + 1] > 0.0:
                    fine[i + 1, j + 1, k + 1] += kw0[k] * line[kc0[k]] + kw1[k] * line[kc1[k]]
