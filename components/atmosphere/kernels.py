"""Numba kernels of the vapor-density atmosphere: per-voxel air density and buoyancy on the cloud grid.

The ambient column (T, p, e, rho per z level) is computed once per window in numpy (formulas.py);
these kernels broadcast it over x, y and modify it where the spray cloud is. Eq 30 and the Magnus
formula are the ufuncs of ``formulas`` (one implementation, with its constants and sources there).
"""

from __future__ import annotations

from kegon.framework.numerics import threaded

from .formulas import moist_air_density, saturation_vapor_pressure


@threaded(rows=lambda cloud, *_: cloud.shape[0])
def balanced_buoyancy(r0, r1, cloud, liquid, saturation_cloud, dt_cloud, t_c, p, e, rho_ambient, g, rho_out, b_out):
    """Cloud-laden air against the ambient air at the same height.

    Cloud fraction f = clip(D_c / saturation_cloud, 0, 1). The voxel's air has temperature
    T + f dt_cloud and vapour pressure e + f (e_s(T + f dt_cloud) - e) (never below e: the cloud does
    not dry the air), at the ambient pressure; its density is eq 30, plus the liquid water ``liquid``
    [kg m-3] it carries. Buoyancy (positive up) is g (rho_ambient - rho) / rho. Where f = 0 and there
    is no liquid the voxel is the ambient air: rho = rho_ambient, b = 0. Rows are x slices; called
    ``balanced_buoyancy(voxels, cloud, ...)``: threads from ``PARALLEL_FROM`` voxels.
    """
    _, ny, nz = cloud.shape
    for i in range(r0, r1):
        for j in range(ny):
            for k in range(nz):
                f = cloud[i, j, k] / saturation_cloud
                water = liquid[i, j, k]
                if f <= 0.0:
                    rho = rho_ambient[k] + water
                    rho_out[i, j, k] = rho
                    b_out[i, j, k] = g * (rho_ambient[k] - rho) / rho
                    continue
                if f > 1.0:
                    f = 1.0
                t = t_c[k] + f * dt_cloud
                es = saturation_vapor_pressure(t)
                ev = e[k]
                if es > ev:
                    ev += f * (es - ev)
                if ev > p[k]:
                    ev = p[k]
                rho = moist_air_density(t, p[k], ev) + water
                rho_out[i, j, k] = rho
                b_out[i, j, k] = g * (rho_ambient[k] - rho) / rho
