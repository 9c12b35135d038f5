"""The spray's parameters (:class:`SprayParameters`): sources, droplet sizes, drag, coupling, removal."""

from __future__ import annotations

from typing import Literal

from pydantic import model_validator

from kegon.framework.core import GRAVITY, Parameters, param


class SprayParameters(Parameters):
    """Droplet sources, motion, removal and coupling of the drag-particles spray."""

    # shedding by isolated parcels (the paper)
    droplets_per_particle: int = param(8, ge=1, le=4096, description="super-droplets shed by each isolated parcel")
    shed_mass_fraction: float = param(
        0.01,
        ge=0.0,
        le=1.0,
        description="share of an isolated parcel's water it sheds as spray (the "
        "stream keeps the parcel: it is computed first)",
    )
    jitter: float = param(
        1.0, units="m s-1", ge=0.0, description="standard deviation of each velocity component added at shedding"
    )
    diameter_distribution: Literal["fixed", "log-normal"] = param(
        "log-normal",
        description="shed droplet diameter: all `diameter`, or log-normal with median `diameter` "
        "and log standard deviation `diameter_sigma`",
    )
    diameter: float = param(2e-4, units="m", ge=1e-6, le=1e-2, description="shed droplet diameter (median)")
    diameter_sigma: float = param(0.5, ge=0.0, le=3.0, description="standard deviation of ln D (log-normal)")
    # splash from the plunge pool
    splash_mass_fraction: float = param(
        0.05,
        ge=0.0,
        le=1.0,
        description="share of the water reaching the pool that is thrown up as spray at "
        "impact speeds well above splash_speed_threshold (an assumption of "
        "this model, not a measured value)",
    )
    splash_speed_threshold: float = param(
        3.0,
        units="m s-1",
        ge=0.0,
        description="impact speed below which nothing splashes; the share grows as 1 - (threshold / speed)^2",
    )
    mist_mass_fraction: float = param(
        0.05, ge=0.0, le=1.0, description="share of the splashed water that is fine mist, the rest is splash drops"
    )
    splash_droplet_mass: float = param(
        0.5,
        units="kg",
        gt=0.0,
        description="water carried by one splash super-droplet (a numerical "
        "choice: fewer, heavier super-droplets are cheaper)",
    )
    mist_droplet_mass: float = param(
        0.02, units="kg", gt=0.0, description="water carried by one mist super-droplet (numerical)"
    )
    splash_diameter_mean: float = param(
        1.5e-3, units="m", ge=1e-6, le=1e-2, description="mean splash drop diameter (gamma distribution)"
    )
    splash_diameter_shape: float = param(3.0, gt=0.0, le=100.0, description="gamma shape of the splash drops")
    mist_release_time: float = param(
        0.2,
        units="s",
        ge=0.0,
        le=10.0,
        description="the mist forms where the thrown-up sheet breaks up: it starts "
        "where a drop launched like it is after this time in free flight",
    )
    mist_diameter: float = param(2e-5, units="m", ge=1e-6, le=1e-2, description="median mist diameter")
    mist_diameter_sigma: float = param(0.5, ge=0.0, le=3.0, description="standard deviation of ln D of the mist")
    launch_speed_min: float = param(0.1, ge=0.0, le=2.0, description="launch speed / impact speed, lowest")
    launch_speed_max: float = param(0.5, ge=0.0, le=2.0, description="launch speed / impact speed, highest")
    launch_elevation_min: float = param(
        20.0, units="degree", ge=0.0, le=90.0, description="launch elevation above the horizontal, lowest"
    )
    launch_elevation_max: float = param(
        80.0, units="degree", ge=0.0, le=90.0, description="launch elevation above the horizontal, highest"
    )
    diameter_min: float = param(1e-6, units="m", ge=1e-6, description="drawn diameters are clipped here")
    diameter_max: float = param(5e-3, units="m", le=1e-2, description="drawn diameters are clipped here")
    # motion
    particle_density: float = param(1000.0, units="kg m-3", gt=0.0, description="ρ_p, water")
    air_density: float = param(
        1.2, units="kg m-3", gt=0.0, description="ρ_a in eqs 18-19 where the input air_density is not connected"
    )
    air_viscosity: float = param(1.81e-5, units="Pa s", gt=0.0, description="μ of air (1.81e-5 at 20 degC)")
    drag_law: Literal["morrison", "constant"] = param(
        "morrison",
        description="C_r of eq 18: Morrison's (2013) fit of a sphere's drag curve (right at every "
        "size), or the constant drag_coefficient (the paper)",
    )
    drag_coefficient: float = param(0.47, gt=0.0, le=10.0, description="C_r with drag_law 'constant'")
    gravity: float = param(float(-GRAVITY[2]), units="m s-2", ge=0.0, description="|g|, acting along -z")
    air_coupling: Literal["two-way", "one-way"] = param(
        "two-way",
        description="'two-way': droplets and air exchange momentum (spray_drag); 'one-way': the "
        "droplets feel the air, the air does not feel them",
    )
    exchange: Literal["point-implicit", "explicit"] = param(
        "point-implicit",
        description="two-way: droplets and the air of a voxel solved together (stable for any "
        "window and load), or the air updated after the droplets (the same "
        "momentum; overshoots where the water outweighs the air)",
    )
    count_cross_section: float = param(
        0.25,
        units="m2",
        gt=0.0,
        description="droplet cross-section that counts as one particle in eq 20's n; "
        "0.25 m2 in a 5 m voxel is an extinction of 4e-3 m-1, 1 km "
        "visibility: fog",
    )
    # removal
    lifetime: float = param(3.0, units="s", gt=0.0, description="shed and splash droplets are removed at this age")
    mist_lifetime: float = param(10.0, units="s", gt=0.0, description="mist droplets are removed at this age")
    max_particles: int = param(262_144, ge=1, le=2**26, description="droplet capacity")
    cap_policy: Literal["drop-oldest", "skip-new"] = param(
        "drop-oldest",
        description="when new droplets would exceed max_particles: remove the oldest droplets to "
        "make room, or do not create the excess new ones (counted as removed by 'cap')",
    )
    terrain_test: Literal["grid", "exact"] = param(
        "grid",
        description="terrain hits from the solid's signed distance sampled once on the cloud grid and "
        "interpolated ('grid', fast), or queried at every droplet every step ('exact')",
    )
    remove_below_pool: bool = param(
        True, description="remove droplets that fall below solid.pool_level (counted as 'pool')"
    )
    max_step: float | None = param(
        None, units="s", gt=0.0, description="largest substep, for accuracy only: the update is stable for any step"
    )

    @model_validator(mode="after")
    def _check(self):
        problems = []
        if self.air_density >= self.particle_density:
            problems.append(
                f"air_density ({self.air_density} kg m-3) must be below particle_density "
                f"({self.particle_density} kg m-3): droplets are heavier than air"
            )
        if self.diameter_min > self.diameter_max:
            problems.append(
                f"diameter_min ({self.diameter_min} m) must not exceed diameter_max ({self.diameter_max} m)"
            )
        for name in ("diameter", "splash_diameter_mean", "mist_diameter"):
            value = getattr(self, name)
            if not self.diameter_min <= value <= self.diameter_max:
                problems.append(
                    f"{name} ({value} m) must lie in [diameter_min, diameter_max] = "
                    f"[{self.diameter_min}, {self.diameter_max}] m"
                )
        for low, high in (("launch_speed_min", "launch_speed_max"), ("launch_elevation_min", "launch_elevation_max")):
            if getattr(self, low) > getattr(self, high):
                problems.append(f"{low} ({getattr(self, low)}) must not exceed {high} ({getattr(self, high)})")
        if problems:
            raise ValueError("; ".join(problems))
        return self
