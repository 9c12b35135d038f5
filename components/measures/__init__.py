"""Measures of the spray cloud, per window (the paper's Fig. 4 described in numbers).

Definitions (D_c the cloud density on the cloud grid, dV the cell volume, u the air velocity):

- ``cloud_mass`` M = Σ D_c dV  [m3; D_c is dimensionless, the paper's β n];
- ``cloud_centroid`` = Σ D_c x dV / M  [m];
- ``soaring_height``: the height above the basin floor below which 90 % (``quantile``) of the cloud in
  front of the rock lies: the cloud with front_x ≤ x ≤ x_crest, front_x halfway between the wall face
  and the rock's toe by default, so that the cloud in the falling curtain itself does not count;
- ``spreading_share``: the part of M downstream of the rock crest, x > x_crest (the front top edge of
  the rock; the rock's toe when there is no rock; the middle of the domain without a rock) [1];
- ``lee_circulation``: the circulation Γ = ∮ u·dl around the box x ∈ [x_crest, x_crest + lee_length],
  z ∈ [z_top, z_top + lee_height] above the rock top, oriented with the +y normal, averaged over y
  [m2 s-1]; computed as the area integral of ω_y = ∂u/∂z − ∂w/∂x. Positive Γ is a roll that rises on
  its upstream (−x) side and moves forward (+x) at its top: the rotation over the rock;
- ``outflow_share``: the cumulative cloud amount that left through each face of the domain,
  (x-, x+, y-, y+, z-, z+), over the cumulative total [1], from the upwind flux Σ D_c max(u·n, 0) dA dt
  of the cells next to each face, every window.
"""

from __future__ import annotations

import numpy as np

from kegon.framework.core import Component, Grid, Parameters, geometry, grid_field, param, readonly, scalar

FACES = ("x-", "x+", "y-", "y+", "z-", "z+")


class CloudMeasures(Component):
    """Cloud mass, centroid, soaring height, spreading over the rock, lee circulation, outflow by face."""

    kind = "analysis"
    impl = "cloud-measures"

    class Parameters(Parameters):
        quantile: float = param(0.9, gt=0, lt=1, description="soaring height: share of the cloud below it")
        lee_length: float = param(60.0, units="m", gt=0, description="x extent of the lee box behind the crest")
        lee_height: float = param(40.0, units="m", gt=0, description="z extent of the lee box above the rock top")
        crest_x: float | None = param(None, units="m", description="x of the rock crest (default: from the terrain)")
        front_x: float | None = param(None, units="m", description="soaring height counts the cloud from here to "
                                      "the crest (default: halfway between the wall face and the rock's toe)")

    inputs = (
        geometry("cloud_grid", "the cloud's grid"),
        geometry("solid", "the terrain: floor level and rock crest"),
        grid_field("cloud_density", "1", description="D_c"),
        grid_field("air_velocity", "m s-1", vector=True, required=False),
    )
    outputs = (
        scalar("cloud_mass", "m3", view="scalar", long_name="total cloud amount, sum of D_c dV"),
        scalar("cloud_centroid", "m", dims=("xyz",), long_name="centroid of the cloud (x, y, z)"),
        scalar("soaring_height", "m", view="scalar", long_name="height above the basin floor below which "
               "the quantile of the cloud lies"),
        scalar("spreading_share", "1", view="scalar", long_name="share of the cloud downstream of the rock crest"),
        scalar("lee_circulation", "m2 s-1", view="scalar", long_name="circulation in the lee box above the rock"),
        scalar("outflow_share", "1", dims=("face",), labels=("x-", "x+", "y-", "y+", "z-", "z+"),
               long_name="cumulative outflow by face x-, x+, y-, y+, z-, z+"),
    )

    def setup(self, context):
        super().setup(context)
        self.grid: Grid = context.inputs["cloud_grid"]
        solid = context.inputs["solid"]
        rock = getattr(solid, "rock", None) or {}
        self.floor = float(getattr(solid, "floor_level", self.grid.lo[2]))
        lo, hi = np.asarray(solid.lo, float), np.asarray(solid.hi, float)
        if self.params.crest_x is not None:
            self.crest_x = self.params.crest_x
        elif rock:
            self.crest_x = float(rock["front_top_x"])
        else:
            self.crest_x = float(0.5 * (lo[0] + hi[0]))
        self.top_z = float(rock.get("top_z", self.floor)) if rock else self.floor
        if self.params.front_x is not None:
            self.front_x = self.params.front_x
        else:
            wall = float(getattr(solid, "wall_face_x", lo[0]))
            toe = float(rock.get("toe_x", self.crest_x)) if rock else self.crest_x
            self.front_x = 0.5 * (wall + toe)
        self.outflow = np.zeros(6)
        self.values = self._measure(np.zeros(self.grid.shape, np.float32), None)

    def do_step(self, t, dt):
        density = np.asarray(self.input_values["cloud_density"], np.float64)
        velocity = self.input_values.get("air_velocity")
        if velocity is not None:
            self.outflow += self._face_flux(density, np.asarray(velocity, np.float64)) * dt
        self.values = self._measure(density, velocity)

    def _face_flux(self, d, u) -> np.ndarray:
        dx, dy, dz = self.grid.spacing
        area = (dy * dz, dy * dz, dx * dz, dx * dz, dx * dy, dx * dy)
        flux = [
            np.sum(d[0] * np.maximum(-u[0, ..., 0], 0)), np.sum(d[-1] * np.maximum(u[-1, ..., 0], 0)),
            np.sum(d[:, 0] * np.maximum(-u[:, 0, :, 1], 0)), np.sum(d[:, -1] * np.maximum(u[:, -1, :, 1], 0)),
            np.sum(d[:, :, 0] * np.maximum(-u[:, :, 0, 2], 0)), np.sum(d[:, :, -1] * np.maximum(u[:, :, -1, 2], 0)),
        ]
        return np.array(flux) * np.array(area)

    def _measure(self, d: np.ndarray, u) -> dict[str, np.ndarray]:
        g = self.grid
        dv = g.cell_volume
        x, y, z = (g.centers(i) for i in range(3))
        mass = float(d.sum()) * dv
        by_x, by_y, by_z = d.sum(axis=(1, 2)), d.sum(axis=(0, 2)), d.sum(axis=(0, 1))
        if mass > 0:
            centroid = np.array([by_x @ x, by_y @ y, by_z @ z]) * dv / mass
            front = (x >= self.front_x) & (x <= self.crest_x)
            soaring = self._quantile_height(d[front].sum(axis=(0, 1))) if front.any() else 0.0
            spreading = float(by_x[x > self.crest_x].sum()) * dv / mass
        else:
            centroid = np.full(3, np.nan)
            soaring, spreading = 0.0, 0.0
        circulation = self._lee_circulation(u) if u is not None else 0.0
        total = self.outflow.sum()
        share = self.outflow / total if total > 0 else np.zeros(6)
        if mass == 0:
            centroid = np.zeros(3)
        return {"cloud_mass": mass, "cloud_centroid": centroid, "soaring_height": soaring,
                "spreading_share": spreading, "lee_circulation": circulation, "outflow_share": share}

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
        return g.lo[2] + (k + frac) * g.spacing[2] - self.floor

    def _lee_circulation(self, u) -> float:
        g = self.grid
        u = np.asarray(u, np.float64)
        x, z = g.centers(0), g.centers(2)
        sx = (x >= self.crest_x) & (x <= self.crest_x + self.params.lee_length)
        sz = (z >= self.top_z) & (z <= self.top_z + self.params.lee_height)
        if sx.sum() < 2 or sz.sum() < 2:
            return 0.0
        ux = u[..., 0].mean(axis=1)  # (nx, nz), averaged over y
        uz = u[..., 2].mean(axis=1)
        omega = np.gradient(ux, g.spacing[2], axis=1) - np.gradient(uz, g.spacing[0], axis=0)
        return float(omega[np.ix_(sx, sz)].sum() * g.spacing[0] * g.spacing[2])

    def get_outputs(self):
        return {k: readonly(np.asarray(v, np.float64)) for k, v in self.values.items()}

    def get_state(self):
        return {"outflow": self.outflow.copy(), "values": {k: np.copy(v) for k, v in self.values.items()}}

    def set_state(self, state):
        self.outflow = state["outflow"].copy()
        self.values = {k: np.copy(v) for k, v in state["values"].items()}
