"""Measures of the spray cloud, per window (the paper's Fig. 4 described in numbers).

Only *visible* cloud counts: a voxel is visible where D_c ≥ ``visible_density`` (default 500: β times one
spray particle, the eq 20 density of one particle per voxel). Below that a value is the numerical tail
of advection (D_c falls by orders of magnitude per voxel beyond the cloud's edge), not cloud. The
*source region* is the curtain and the plunge, x < ``source_x`` (default: halfway between the wall face
and the rock's toe): cloud there is where the spray is made, not where the rock sends it.

Definitions (D_c the cloud density on the cloud grid, dV the cell volume, u the air velocity, x_face(z)
the x of the rock's front face at height z, x_crest its front top edge, z_top the rock top):

- ``cloud_mass`` M = Σ D_c dV over all voxels [m3; D_c is dimensionless, the paper's β n];
  ``cloud_centroid`` = Σ D_c x dV / M [m];
- ``visible_mass``: Σ D_c dV over the visible voxels outside the source region [m3];
- ``soaring_height``: height above the basin floor below which ``quantile`` (0.9) of the visible cloud
  in the band in front of the face lies: x_face(z) − ``face_band`` ≤ x ≤ x_face(z) for z below the
  rock top, the same band in front of the crest above it [m] (0 where the band holds no visible cloud);
- ``crest_flux``: the visible cloud carried through the vertical plane x = x_crest above the rock top,
  Σ D_c u_x dA with D_c upwind of the plane and u_x the mean of the two cells beside it, positive
  downstream [m3 s-1]; ``crest_transport`` its time integral since the start [m3]. One visible voxel
  carried over is visible_density · dV (62,500 m3 for 5 m voxels): below that the transport is zero;
- ``beyond_crest_share``: the visible cloud at x > x_crest over the visible cloud outside the source
  region [1];
- ``lee_circulation``: Γ = ∮ u·dl around the box x ∈ [x_crest, x_crest + lee_length],
  z ∈ [z_top, z_top + lee_height], averaged over y, computed as the area integral of
  ω_y = ∂u/∂z − ∂w/∂x [m2 s-1]; positive is a roll that rises on its upstream (−x) side: the rotation over
  the rock;
- ``outflow_share``: the cumulative cloud that left through each face of the domain, (x-, x+, y-, y+, z-,
  z+), over the cumulative total [1], from the upwind flux Σ D_c max(u·n, 0) dA dt of the boundary cells.

Without a rock the crest is the middle of the domain (x), the face band is the band in front of it and
the rock top is the floor.
"""

from __future__ import annotations

import numpy as np

from kegon.framework.core import Component, Display, Grid, Parameters, geometry, grid_field, param, readonly, scalar
from kegon.framework.numerics import as_input

from . import kernels as K

FACES = ("x-", "x+", "y-", "y+", "z-", "z+")


class CloudMeasures(Component):
    """Visible cloud: soaring along the rock face, flux over the crest, share beyond it, lee circulation."""

    kind = "analysis"
    impl = "cloud-measures"

    class Parameters(Parameters):
        visible_density: float = param(
            500.0,
            units="1",
            gt=0,
            description="D_c at and above which a voxel is visible cloud (500: β times one spray particle per voxel)",
        )
        quantile: float = param(0.9, gt=0, lt=1, description="soaring height: share of the visible cloud below it")
        face_band: float = param(
            10.0, units="m", gt=0, description="soaring height: width of the band in front of the rock face"
        )
        source_x: float | None = param(
            None,
            units="m",
            description="the source region (curtain, plunge) is "
            "x < source_x (default: halfway between the wall face and the rock's toe)",
        )
        lee_length: float = param(60.0, units="m", gt=0, description="x extent of the lee box behind the crest")
        lee_height: float = param(40.0, units="m", gt=0, description="z extent of the lee box above the rock top")

    inputs = (
        geometry("cloud_grid", "the cloud's grid"),
        geometry("solid", "the terrain: floor level, wall face, rock toe, crest and top"),
        grid_field("cloud_density", "1", description="D_c"),
        grid_field("air_velocity", "m s-1", vector=True, required=False),
    )
    outputs = (
        scalar(
            "cloud_mass",
            "m3",
            view="scalar",
            display=Display(label="cloud amount"),
            long_name="total cloud amount, sum of D_c dV",
        ),
        scalar("cloud_centroid", "m", dims=("xyz",), long_name="centroid of the cloud (x, y, z)"),
        scalar(
            "visible_mass",
            "m3",
            view="scalar",
            display=Display(label="visible cloud"),
            long_name="visible cloud outside the source region",
        ),
        scalar(
            "soaring_height",
            "m",
            view="scalar",
            display=Display(label="soaring height"),
            long_name="height above the basin floor below which the quantile of the visible cloud in front "
            "of the rock face lies",
        ),
        scalar(
            "crest_flux",
            "m3 s-1",
            view="scalar",
            display=Display(label="flux over the crest"),
            long_name="visible cloud carried over the crest per second",
        ),
        scalar(
            "crest_transport",
            "m3",
            view="scalar",
            display=Display(label="cloud over the crest"),
            long_name="visible cloud carried over the crest so far",
        ),
        scalar(
            "beyond_crest_share",
            "1",
            view="scalar",
            display=Display(label="share beyond the crest"),
            long_name="share of the visible cloud downstream of the rock crest",
        ),
        scalar(
            "lee_circulation",
            "m2 s-1",
            view="scalar",
            display=Display(label="lee circulation"),
            long_name="circulation in the lee box above the rock",
        ),
        scalar(
            "outflow_share",
            "1",
            dims=("face",),
            labels=FACES,
            long_name="cumulative outflow by face x-, x+, y-, y+, z-, z+",
        ),
    )

    def setup(self, context):
        super().setup(context)
        self.grid: Grid = context.inputs["cloud_grid"]
        solid = context.inputs["solid"]
        self._landmarks(solid)
        self.outflow = np.zeros(6)
        self.transport = 0.0
        nx, ny, nz = self.grid.shape
        # the kernels' outputs, overwritten each window: plane sums (by x, y, z, visible by x, visible in
        # the band by z) and the means over y of u_x and u_z
        self._sums = (np.zeros(nx), np.zeros(ny), np.zeros(nz), np.zeros(nx), np.zeros(nz))
        self._y_means = (np.zeros((nx, nz)), np.zeros((nx, nz)))
        self.values = self._measure(as_input(np.zeros(self.grid.shape), np.float32), None, 0.0)

    def compile(self):
        """The kernels, for the float32 fields the cloud delivers (read-only, as inputs are)."""
        density = as_input(np.zeros(self.grid.shape), np.float32)
        K.density_sums(density, self.params.visible_density, self.band, *self._sums)
        K.y_means(as_input(np.zeros((*self.grid.shape, 3)), np.float32), *self._y_means)

    def _landmarks(self, solid):
        """Floor, wall face, the rock's toe, crest and top: the terrain's declared landmarks."""
        lo, hi = np.asarray(solid.lo, float), np.asarray(solid.hi, float)
        self.floor, wall, rock = float(solid.floor_level), float(solid.wall_face_x), solid.rock
        if rock is not None:
            self.toe, self.crest, self.top = float(rock.toe_x), float(rock.crest_x), float(rock.top_z)
        else:
            self.toe = self.crest = float(0.5 * (lo[0] + hi[0]))
            self.top = self.floor
        p = self.params
        self.source_x = p.source_x if p.source_x is not None else 0.5 * (wall + self.toe)
        g = self.grid
        x, z = g.centers(0), g.centers(2)
        height = self.top - self.floor
        run = self.crest - self.toe
        # x of the face at each cell height (the crest above the top, the toe below the floor)
        frac = np.clip((z - self.floor) / height, 0.0, 1.0) if height > 0 else np.ones_like(z)
        face = self.toe + frac * run
        self.band = (x[:, None] <= face[None, :]) & (x[:, None] >= face[None, :] - p.face_band)  # (nx, nz)
        self.outside_source = x >= self.source_x
        self.beyond = x > self.crest
        # the crest plane: between cells i0 and i0 + 1 with the face at x_crest nearest
        self.plane = int(np.clip(round((self.crest - g.lo[0]) / g.spacing[0]), 1, g.shape[0] - 1))
        self.above_top = z > self.top

    def do_step(self, t, dt):
        # float32 as the cloud delivers them (a view, no copy; a float64 provider's fields are rounded)
        density = as_input(self.input_values["cloud_density"], np.float32)
        velocity = self.input_values.get("air_velocity")  # read in slices and float64 sums, never copied whole
        if velocity is not None:
            velocity = as_input(velocity, np.float32)
            self.outflow += self._face_flux(density, velocity) * dt
        flux = self._crest_flux(density, velocity) if velocity is not None else 0.0
        self.transport += flux * dt
        self.values = self._measure(density, velocity, flux)

    def _face_flux(self, d, u) -> np.ndarray:
        dx, dy, dz = self.grid.spacing
        area = (dy * dz, dy * dz, dx * dz, dx * dz, dx * dy, dx * dy)
        flux = [
            np.sum(_f64(d[0]) * np.maximum(-_f64(u[0, ..., 0]), 0)),
            np.sum(_f64(d[-1]) * np.maximum(_f64(u[-1, ..., 0]), 0)),
            np.sum(_f64(d[:, 0]) * np.maximum(-_f64(u[:, 0, :, 1]), 0)),
            np.sum(_f64(d[:, -1]) * np.maximum(_f64(u[:, -1, :, 1]), 0)),
            np.sum(_f64(d[:, :, 0]) * np.maximum(-_f64(u[:, :, 0, 2]), 0)),
            np.sum(_f64(d[:, :, -1]) * np.maximum(_f64(u[:, :, -1, 2]), 0)),
        ]
        return np.array(flux) * np.array(area)

    def _crest_flux(self, d, u) -> float:
        """Σ D_c u_x dA of the visible cloud through the plane x = x_crest above the rock top [m3 s-1]."""
        i = self.plane
        ux = 0.5 * (_f64(u[i - 1, :, :, 0]) + _f64(u[i, :, :, 0]))  # (ny, nz)
        upwind = np.where(ux > 0, _f64(d[i - 1]), _f64(d[i]))
        upwind = np.where(upwind >= self.params.visible_density, upwind, 0.0)
        dy, dz = self.grid.spacing[1], self.grid.spacing[2]
        return float((upwind * ux)[:, self.above_top].sum() * dy * dz)

    def _measure(self, d: np.ndarray, u, flux: float) -> dict[str, np.ndarray]:
        g = self.grid
        dv = g.cell_volume
        x, y, z = (g.centers(i) for i in range(3))
        K.density_sums(d, self.params.visible_density, self.band, *self._sums)
        by_x, by_y, by_z, visible_by_x, in_band = self._sums
        mass = float(by_x.sum()) * dv
        centroid = np.zeros(3)
        if mass > 0:
            centroid = np.array([by_x @ x, by_y @ y, by_z @ z]) * dv / mass
        visible_by_x *= dv
        visible_mass = float(visible_by_x[self.outside_source].sum())
        beyond = float(visible_by_x[self.beyond].sum()) / visible_mass if visible_mass > 0 else 0.0
        soaring = self._quantile_height(in_band)  # the visible cloud in the band in front of the face, by z
        total = self.outflow.sum()
        share = self.outflow / total if total > 0 else np.zeros(6)
        return {
            "cloud_mass": mass,
            "cloud_centroid": centroid,
            "visible_mass": visible_mass,
            "soaring_height": soaring,
            "crest_flux": flux,
            "crest_transport": self.transport,
            "beyond_crest_share": beyond,
            "lee_circulation": self._lee_circulation(u) if u is not None else 0.0,
            "outflow_share": share,
        }

    def _quantile_height(self, by_z: np.ndarray) -> float:
        """Height above the floor below which the quantile of a vertical distribution lies."""
        total = by_z.sum()
        if total <= 0:
            return 0.0
        g = self.grid
        cdf = np.cumsum(by_z) / total
        k = min(int(np.searchsorted(cdf, self.params.quantile)), len(cdf) - 1)
        # interpolate inside the layer where the cumulative share crosses the quantile
        below = cdf[k - 1] if k > 0 else 0.0
        frac = (self.params.quantile - below) / max(cdf[k] - below, 1e-300)
        return max(g.lo[2] + (k + frac) * g.spacing[2] - self.floor, 0.0)

    def _lee_circulation(self, u) -> float:
        g = self.grid
        x, z = g.centers(0), g.centers(2)
        sx = (x >= self.crest) & (x <= self.crest + self.params.lee_length)
        sz = (z >= self.top) & (z <= self.top + self.params.lee_height)
        if sx.sum() < 2 or sz.sum() < 2:
            return 0.0
        K.y_means(u, *self._y_means)
        ux, uz = self._y_means  # (nx, nz), averaged over y
        omega = np.gradient(ux, g.spacing[2], axis=1) - np.gradient(uz, g.spacing[0], axis=0)
        return float(omega[np.ix_(sx, sz)].sum() * g.spacing[0] * g.spacing[2])

    def get_outputs(self, names=None):
        return {k: readonly(np.asarray(v, np.float64)) for k, v in self.values.items()}

    def get_state(self):
        return {
            "outflow": self.outflow.copy(),
            "transport": self.transport,
            "values": {k: np.copy(v) for k, v in self.values.items()},
        }

    def set_state(self, state):
        self.outflow = np.array(state["outflow"], copy=True)
        self.transport = float(state["transport"])
        self.values = {k: np.copy(v) for k, v in state["values"].items()}


def _f64(a: np.ndarray) -> np.ndarray:
    """A slice of a float32 input in float64 (exact), so that the products and sums are taken in float64."""
    return np.asarray(a, np.float64)
