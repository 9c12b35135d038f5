"""Numba kernels of the cloud measures: the plane sums and means that the measures are made of.

numpy took about 20 reductions and float64 copies of both inputs per window for these (11.5 ms a
window on an 80³ grid, 3.1 ms on the default scene's 48 x 32 x 40); these kernels read the float32
fields once each, summing in float64 (3.0 and 0.9 ms for the whole component: README, Performance).
They write into arrays the component keeps (no allocation, so that numba compiles no array
constructor for them).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from kegon.framework.numerics import FAST, JIT


@njit(fastmath=set(FAST), **JIT)
def density_sums(d, visible_density, band, by_x, by_y, by_z, visible_by_x, band_by_z):
    """Sums of the cloud density d (nx, ny, nz) over planes, in float64, in one pass (the outputs are
    overwritten): by_x[i] = Σ_jk d, by_y[j] = Σ_ik d, by_z[k] = Σ_ij d; visible_by_x[i] = Σ_jk of the
    visible d (d ≥ visible_density); band_by_z[k] = Σ_ij of the visible d where band[i, k] ((nx, nz)
    bool). A NaN counts in the first three (so that it shows) and is never visible."""
    nx, ny, nz = d.shape
    for i in range(nx):
        by_x[i] = 0.0
        visible_by_x[i] = 0.0
    for j in range(ny):
        by_y[j] = 0.0
    for k in range(nz):
        by_z[k] = 0.0
        band_by_z[k] = 0.0
    for i in range(nx):
        for j in range(ny):
            row = 0.0
            visible = 0.0
            for k in range(nz):  # selects, not branches: the loop vectorises
                v = np.float64(d[i, j, k])
                w = v if v >= visible_density else 0.0
                row += v
                visible += w
                by_z[k] += v
                band_by_z[k] += w if band[i, k] else 0.0
            by_x[i] += row
            by_y[j] += row
            visible_by_x[i] += visible


@njit(**JIT)
def y_means(u, ux, uz):
    """The means over y of the x and z components of a vector field u (nx, ny, nz, 3) into ux and uz
    (nx, nz) float64 (overwritten), each summed in y order and divided by ny: what numpy's float64 mean
    over that axis gives, bit for bit, in one pass over u."""
    nx, ny, nz, _ = u.shape
    for i in range(nx):
        for k in range(nz):
            ux[i, k] = 0.0
            uz[i, k] = 0.0
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                ux[i, k] += np.float64(u[i, j, k, 0])
                uz[i, k] += np.float64(u[i, j, k, 2])
    for i in range(nx):
        for k in range(nz):
            ux[i, k] /= ny
            uz[i, k] /= ny
