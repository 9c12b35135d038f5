"""Physics-free numerical building blocks shared by the components' numba kernels.

Cell-centred grids: a field of shape (nx, ny, nz[, 3]) has its samples at the cell centres of a
:class:`kegon.framework.core.Grid` with corner ``lo`` [m] and inverse spacing ``inv_h`` [m-1]. A flat cell
index is C order, ``(i * ny + j) * nz + k``; -1 means outside the grid.
"""

from __future__ import annotations

import math
import types

from numba import njit


def serial_twin(kernel, **options):
    """A serial build of a ``parallel=True`` kernel (its ``prange`` loops become plain loops).

    The twin is a copy of the Python function under its own name, so that numba's on-disk cache keeps
    the two builds apart: ``njit(kernel.py_func)`` has the same cache key as ``kernel`` and silently
    loads whichever build was cached first (measured: "serial" multigrid sweeps that launched threads,
    1.5 ms each on a loaded machine). With NUMBA_DISABLE_JIT=1 ``kernel`` is the Python function itself.
    """
    f = getattr(kernel, "py_func", kernel)
    twin = types.FunctionType(f.__code__, f.__globals__, f.__name__ + "_serial", f.__defaults__, f.__closure__)
    twin.__qualname__ = f.__qualname__ + "_serial"
    twin.__doc__ = f.__doc__
    twin.__module__ = f.__module__
    return njit(cache=True, **options)(twin)


@njit(cache=True, inline="always")
def axis_weights(s, n, clamp):
    """Lower index, upper index and weight of the upper one along an axis of ``n`` centres.

    ``s`` is the position in cell units measured from the first centre. With ``clamp`` the value is
    held beyond the outer centres; otherwise the outer cells' slope is extended (linear).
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
def sample_vector(field, x, y, z, lo, inv_h, clamp):
    """Trilinear sample of a cell-centred (nx, ny, nz, 3) field at one point: a tuple of 3."""
    nx, ny, nz = field.shape[0], field.shape[1], field.shape[2]
    i0, i1, tx = axis_weights((x - lo[0]) * inv_h[0] - 0.5, nx, clamp)
    j0, j1, ty = axis_weights((y - lo[1]) * inv_h[1] - 0.5, ny, clamp)
    k0, k1, tz = axis_weights((z - lo[2]) * inv_h[2] - 0.5, nz, clamp)
    w000 = (1.0 - tx) * (1.0 - ty) * (1.0 - tz)
    w100 = tx * (1.0 - ty) * (1.0 - tz)
    w010 = (1.0 - tx) * ty * (1.0 - tz)
    w110 = tx * ty * (1.0 - tz)
    w001 = (1.0 - tx) * (1.0 - ty) * tz
    w101 = tx * (1.0 - ty) * tz
    w011 = (1.0 - tx) * ty * tz
    w111 = tx * ty * tz
    out0 = 0.0
    out1 = 0.0
    out2 = 0.0
    for a in range(3):
        v = (w000 * field[i0, j0, k0, a] + w100 * field[i1, j0, k0, a] + w010 * field[i0, j1, k0, a]
             + w110 * field[i1, j1, k0, a] + w001 * field[i0, j0, k1, a] + w101 * field[i1, j0, k1, a]
             + w011 * field[i0, j1, k1, a] + w111 * field[i1, j1, k1, a])
        if a == 0:
            out0 = v
        elif a == 1:
            out1 = v
        else:
            out2 = v
    return out0, out1, out2


@njit(cache=True, inline="always")
def sample_scalar(field, x, y, z, lo, inv_h, clamp):
    """Trilinear sample of a cell-centred (nx, ny, nz) field at one point."""
    nx, ny, nz = field.shape[0], field.shape[1], field.shape[2]
    i0, i1, tx = axis_weights((x - lo[0]) * inv_h[0] - 0.5, nx, clamp)
    j0, j1, ty = axis_weights((y - lo[1]) * inv_h[1] - 0.5, ny, clamp)
    k0, k1, tz = axis_weights((z - lo[2]) * inv_h[2] - 0.5, nz, clamp)
    c00 = field[i0, j0, k0] * (1.0 - tx) + field[i1, j0, k0] * tx
    c10 = field[i0, j1, k0] * (1.0 - tx) + field[i1, j1, k0] * tx
    c01 = field[i0, j0, k1] * (1.0 - tx) + field[i1, j0, k1] * tx
    c11 = field[i0, j1, k1] * (1.0 - tx) + field[i1, j1, k1] * tx
    c0 = c00 * (1.0 - ty) + c10 * ty
    c1 = c01 * (1.0 - ty) + c11 * ty
    return c0 * (1.0 - tz) + c1 * tz


@njit(cache=True, inline="always")
def flat_cell(x, y, z, lo, inv_h, nx, ny, nz):
    """Flat index of the cell holding (x, y, z), -1 outside the grid [lo, hi) (and for NaN)."""
    fi = math.floor((x - lo[0]) * inv_h[0])
    fj = math.floor((y - lo[1]) * inv_h[1])
    fk = math.floor((z - lo[2]) * inv_h[2])
    if not (0.0 <= fi < nx and 0.0 <= fj < ny and 0.0 <= fk < nz):
        return -1
    return (int(fi) * ny + int(fj)) * nz + int(fk)
