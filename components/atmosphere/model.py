"""The ``atmosphere.vapor-density`` component."""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import model_validator

from kegon.framework.core import (
    GRAVITY,
    Component,
    Grid,
    Parameters,
    ScenarioError,
    SimulationError,
    geometry,
    grid_field,
    param,
    readonly,
    scalar,
)
from kegon.framework.numerics import as_input

from . import formulas, kernels

_SURFACE = ("surface_temperature", "surface_pressure", "surface_vapor_pressure")


class VaporDensityAtmosphere(Component):
    """Moist-air density (eq 30) and the buoyancy it drives (eq 31) on the cloud grid.

    Ambient column: T [degC] falls from ``surface_temperature`` at ``surface_height`` with
    ``lapse_rate``; humidity is well mixed (e / p constant, from ``surface_vapor_pressure`` /
    ``surface_pressure``, or ``surface_relative_humidity`` times the saturation vapour pressure); the
    pressure is hydrostatic, integrated exactly with eq 30's density
    (isothermal or constant-lapse-rate barometric formula). eq 30:
    rho = 1.293 * 273.15 / (273.15 + T) * p / 1013.25 * (1 - 0.378 e / p) [kg m-3].

    ``buoyancy_model`` selects the vertical acceleration published as ``buoyancy`` (m s-2, positive up):

    - ``paper``: eq 31 per voxel as the paper states it, ((rho_l - rho_u) / rho_l) |g|, upward as the
      paper's text says ("makes spray cloud move up"), rho_l the voxel's ambient density and rho_u
      the voxel's above. The top layer takes rho_u from the ambient column one cell above the grid.
      The cloud does not enter: this is a static, horizontally uniform push of about
      g^2 dz / (R T) ~ 1e-3..1e-2 m s-2 that exists even in a calm, uniform atmosphere (pressure falls
      with height). ``air_density`` is the ambient eq 30 column.
    - ``balanced`` (default): buoyancy of cloud-laden air against the ambient air at the same height,
      g (rho_ambient - rho_voxel) / rho_voxel. Cloud fraction f = min(1, D_c / saturation_cloud_density)
      from the input ``cloud_density`` (the paper's D_c = beta n); the voxel's air is the ambient air
      brought towards saturation, e + f (e_s - e) (Magnus formula), and warmed by
      f * cloud_temperature_offset (default 0: an explicit option, standing in for heat the spray
      brings or takes), at the ambient pressure, plus the optional input ``liquid_water`` [kg m-3] (cloud
      water the voxel carries that is not a spray droplet: the spray's droplets hand their weight to the
      air through their drag, so connecting their water here would count it twice). No cloud and no
      liquid means exactly no buoyancy. ``air_density`` is that voxel density (eq 30 plus the liquid).

    Optional scalar inputs ``surface_temperature`` [degC], ``surface_pressure`` [hPa] and
    ``surface_vapor_pressure`` [hPa] override the parameters of the same names while connected (an
    FMU may drive them); impossible values (T <= -273.15 degC, p <= 0, e < 0 or e >= p) raise a
    SimulationError. Evaporative cooling of the spray is not modelled (the offset parameter can stand in
    for it).
    """

    kind = "atmosphere"
    impl = "vapor-density"

    class Parameters(Parameters):
        buoyancy_model: Literal["paper", "balanced"] = param(
            "balanced",
            description="'paper': eq 31 between a voxel and the one above (ambient column); "
            "'balanced': cloud-laden air against ambient air at the same height",
        )
        surface_temperature: float = param(
            15.0, units="degC", gt=-273.15, description="air temperature at surface_height"
        )
        surface_pressure: float = param(1013.25, units="hPa", gt=0, description="air pressure at surface_height")
        surface_vapor_pressure: float = param(
            12.0,
            units="hPa",
            ge=0,
            description="water vapour pressure at surface_height, below "
            "surface_pressure (saturation at 15 degC: 17.0 hPa)",
        )
        surface_relative_humidity: float | None = param(
            None,
            units="1",
            ge=0,
            le=1,
            description="if set, the surface vapour pressure is this fraction of saturation (Magnus) at the "
            "surface temperature, also when that is driven by an input; replaces "
            "surface_vapor_pressure (an input surface_vapor_pressure still overrides it)",
        )
        surface_height: float = param(0.0, units="m", description="z at which the surface values hold")
        lapse_rate: float = param(
            0.0065,
            units="K m-1",
            ge=-0.1,
            le=0.1,
            description="temperature decrease with height (0.0065: standard atmosphere; "
            "0: isothermal; negative: inversion)",
        )
        gravity: float = param(float(-GRAVITY[2]), units="m s-2", gt=0, description="magnitude of gravity")
        saturation_cloud_density: float = param(
            500.0,
            units="1",
            gt=0,
            description="balanced model: cloud density D_c at and above which a voxel's "
            "air is saturated (cloud fraction 1); the paper's beta = 500 "
            "makes that one spray droplet per voxel",
        )
        cloud_temperature_offset: float = param(
            0.0,
            units="K",
            ge=-50,
            le=50,
            description="balanced model: temperature of saturated cloud air "
            "minus ambient (scaled by the cloud fraction)",
        )

        @model_validator(mode="after")
        def _check_vapor(self):
            if self.surface_relative_humidity is not None:
                if "surface_vapor_pressure" in self.model_fields_set:
                    raise ValueError("give either surface_vapor_pressure or surface_relative_humidity, not both")
                return self
            if self.surface_vapor_pressure >= self.surface_pressure:
                raise ValueError(
                    f"surface_vapor_pressure = {self.surface_vapor_pressure} hPa must be below "
                    f"surface_pressure = {self.surface_pressure} hPa (allowed 0 <= e < p)"
                )
            return self

    inputs = (
        geometry("cloud_grid", description="the cloud's grid: density and buoyancy live on its cells"),
        grid_field(
            "cloud_density",
            "1",
            lag=True,
            initial=0.0,
            required=False,
            description="spray cloud density D_c = beta n (balanced model only)",
        ),
        grid_field(
            "liquid_water",
            "kg m-3",
            required=False,
            description="cloud water per volume not carried by spray droplets (balanced model only)",
        ),
        scalar("surface_temperature", "degC", required=False, description="overrides the parameter"),
        scalar("surface_pressure", "hPa", required=False, description="overrides the parameter"),
        scalar("surface_vapor_pressure", "hPa", required=False, description="overrides the parameter"),
    )
    outputs = (
        grid_field("air_density", "kg m-3", long_name="density of moist air (eq 30)", standard_name="air_density"),
        grid_field("buoyancy", "m s-2", long_name="upward buoyancy acceleration (eq 31 or balanced)"),
    )

    # -- lifecycle ---------------------------------------------------------------------------------
    def setup(self, context):
        super().setup(context)
        grid = context.inputs.get("cloud_grid")
        if not isinstance(grid, Grid):
            raise ScenarioError(
                f"atmosphere {self.name!r}: the static input 'cloud_grid' must be a "
                f"kegon.framework.core.Grid, got {type(grid).__name__}: connect a cloud "
                f"component's cloud_grid output"
            )
        self.grid = grid
        self.z = grid.centers(2)
        self._column_key = None
        self._compute()

    def do_step(self, t, dt):
        self._compute()

    def get_outputs(self, names=None):
        return {"air_density": self.air_density, "buoyancy": self.buoyancy}

    def get_state(self):
        return {"air_density": self.air_density, "buoyancy": self.buoyancy, "surface": self._surface_used}

    def set_state(self, state):
        self.air_density = readonly(state["air_density"])
        self.buoyancy = readonly(state["buoyancy"])
        self._surface_used = tuple(state["surface"])
        self._column_key = None  # the restored arrays may belong to other surface values: recompute

    def diagnostics(self):
        t, p, e = self._surface_used
        return {
            "surface_temperature": t,
            "surface_pressure": p,
            "surface_vapor_pressure": e,
            "buoyancy_max": float(self.buoyancy.max()),
            "buoyancy_min": float(self.buoyancy.min()),
        }

    # -- the physics -------------------------------------------------------------------------------
    def column(self, z: np.ndarray | None = None):
        """Ambient (T [degC], p [hPa], e [hPa], rho [kg m-3]) at heights z [m] (default: cell centres)."""
        t_s, p_s, e_s = self._surface()
        p = self.params
        z = self.z if z is None else np.asarray(z, dtype=np.float64)
        t_top_k = formulas.CELSIUS_OFFSET + t_s - p.lapse_rate * (np.max(z) - p.surface_height)
        t_bottom_k = formulas.CELSIUS_OFFSET + t_s - p.lapse_rate * (np.min(z) - p.surface_height)
        if min(t_top_k, t_bottom_k) <= 0.0:
            raise SimulationError(
                f"atmosphere {self.name!r}: lapse_rate = {p.lapse_rate} K m-1 gives a "
                f"temperature at or below absolute zero inside the grid: use a smaller "
                f"|lapse_rate| or a higher surface_temperature"
            )
        return formulas.ambient_column(z, t_s, p_s, e_s, p.lapse_rate, p.surface_height, p.gravity)

    def _compute(self) -> None:
        surface = self._surface()
        shape = tuple(self.grid.shape)
        if self.params.buoyancy_model == "paper":
            if self._column_key == surface:
                return  # static while the surface values stay: keep the published arrays
            _, _, _, rho = self.column()
            dz = self.grid.spacing[2]
            _, _, _, rho_above_top = self.column(np.array([self.z[-1] + dz]))
            rho_upper = np.concatenate([rho[1:], rho_above_top])
            # eq 31: ((rho_l - rho_u) / rho_l) |g|, the upper voxel's density against the lower's
            accel = (rho - rho_upper) / rho * self.params.gravity
            density = np.empty(shape, dtype=np.float32)
            buoyancy = np.empty(shape, dtype=np.float32)
            density[...] = rho
            buoyancy[...] = accel
            self._column_key = surface
        else:
            t_c, p, e, rho = self.column()
            cloud = self._cloud(shape)
            density = np.empty(shape, dtype=np.float32)
            buoyancy = np.empty(shape, dtype=np.float32)
            # eq 30 in cloud voxels (saturated towards the cloud fraction), buoyancy against the column
            kernels.balanced_buoyancy(
                cloud.size,
                cloud,
                self._liquid(shape),
                self.params.saturation_cloud_density,
                self.params.cloud_temperature_offset,
                t_c,
                p,
                e,
                rho,
                self.params.gravity,
                density,
                buoyancy,
            )
        self.air_density = readonly(density, copy=False)
        self.buoyancy = readonly(buoyancy, copy=False)
        self._surface_used = surface

    def _surface(self) -> tuple[float, float, float]:
        """Surface (T [degC], p [hPa], e [hPa]): connected inputs override the parameters; checked."""
        values = []
        for name in _SURFACE:
            value = self.input_values.get(name)
            values.append(float(getattr(self.params, name)) if value is None else float(np.asarray(value)))
        t, p, e = values
        rh = self.params.surface_relative_humidity
        if rh is not None and self.input_values.get("surface_vapor_pressure") is None:
            e = float(rh * formulas.saturation_vapor_pressure(t)) if math.isfinite(t) else math.nan
        problems = []
        if not math.isfinite(t) or t <= -formulas.CELSIUS_OFFSET:
            problems.append(f"surface_temperature = {t} degC is at or below absolute zero (-273.15 degC)")
        if not math.isfinite(p) or p <= 0.0:
            problems.append(f"surface_pressure = {p} hPa must be positive")
        if not math.isfinite(e) or e < 0.0:
            problems.append(f"surface_vapor_pressure = {e} hPa must be >= 0")
        elif math.isfinite(p) and p > 0.0 and e >= p:
            problems.append(f"surface_vapor_pressure = {e} hPa must be below surface_pressure = {p} hPa")
        if problems:
            raise SimulationError(
                f"atmosphere {self.name!r}: "
                + "; ".join(problems)
                + ": check the inputs (or parameters) surface_temperature, surface_pressure "
                "and surface_vapor_pressure and what drives them"
            )
        return t, p, e

    def _liquid(self, shape) -> np.ndarray:
        value = self.input_values.get("liquid_water")
        if value is None:
            return as_input(np.zeros(shape), np.float32)
        liquid = np.asarray(value, dtype=np.float32)
        if liquid.shape != shape or not np.all(liquid >= 0):
            raise SimulationError(
                f"atmosphere {self.name!r}: input liquid_water must be >= 0 on the cloud_grid "
                f"{shape}, got shape {liquid.shape} (min {liquid.min() if liquid.size else 0})"
            )
        return as_input(liquid, np.float32)

    def _cloud(self, shape) -> np.ndarray:
        value = self.input_values.get("cloud_density")
        if value is None:
            return as_input(np.zeros(shape), np.float32)
        cloud = np.asarray(value, dtype=np.float32)
        if cloud.ndim == 0:
            return as_input(np.full(shape, float(cloud)), np.float32)
        if cloud.shape != shape:
            raise SimulationError(
                f"atmosphere {self.name!r}: input cloud_density has shape {cloud.shape}, "
                f"the cloud_grid has {shape}: connect the cloud component whose grid this is"
            )
        if not np.all(np.isfinite(cloud)):
            raise SimulationError(
                f"atmosphere {self.name!r}: input cloud_density holds NaN or inf: the cloud "
                f"solver diverged (reduce its time step)"
            )
        return as_input(cloud, np.float32)
