"""Parameters of the stream components and the water classes of eqs 1–3."""

from __future__ import annotations

from typing import Literal

from pydantic import model_validator

from kegon.framework.core import Parameters, param

MAIN, SURFACE, ISOLATED = 0, 1, 2  # water_class values (eqs 1–3)


class StreamParameters(Parameters):
    """Parameters shared by both stream implementations (defaults for a ~100 m fall, parcels 0.5 m)."""

    spacing: float = param(
        0.5, units="m", gt=0, description="parcel spacing s (the emitted lattice); parcel volume ≈ s³"
    )
    smoothing_ratio: float = param(
        2.2,
        units="1",
        ge=1.5,
        le=4.0,
        description="radius of influence r_e / spacing. 2.2: 32 neighbours on "
        "the lattice (~45 disordered), and a flat face of a lattice block reads "
        "0.778 ρ0 < α_sur ρ0, so it is classified free surface (at 2.1: 0.792)",
    )
    rest_density: float = param(1000.0, units="kg m-3", gt=0, description="ρ0 = ρ_main of water")
    air_density: float = param(1.2, units="kg m-3", ge=0, description="ρ_a in eq 16 (still air)")
    drag_coefficient: float = param(0.47, units="1", ge=0, description="C_r of a sphere, eq 16")
    drag_diameter: float | None = param(
        None, units="m", gt=0, description="D_p in eq 16; None: the sphere of the parcel volume"
    )
    flow_rate: float = param(24.0, units="m3 s-1", ge=0, description="volume flux leaving the lip")
    lip_width: float = param(8.0, units="m", gt=0, description="width of the sheet at the lip (along y)")
    entry_velocity: float = param(2.0, units="m s-1", gt=0, description="speed of the water at the lip (+x)")
    removal_level: float | None = param(
        None, units="m", description="z below which parcels join the basin; None: pool_level"
    )
    max_particles: int = param(262_144, units="1", ge=1, description="cap on the particle count")
    at_capacity: Literal["refuse-emission", "error"] = param(
        "refuse-emission", description="at the cap: skip (and count) lip layers that do not fit, or fail"
    )
    prefill: bool = param(
        False,
        description="start in steady state: the layers of one fall time placed on "
        "their drag-free paths from the lip (counted as 'added')",
    )
    alpha_sur: float = param(0.79, units="1", gt=0, lt=1, description="eq 1: ρ_sur = α_sur ρ_main")
    alpha_iso: float = param(0.45, units="1", gt=0, lt=1, description="eq 2: ρ_iso = α_iso ρ_main")
    cfl: float = param(0.4, units="1", gt=0, le=1.0, description="λ in dt ≤ λ r_e / (c + |u|max)")
    wall_distance: float = param(
        0.5, units="1", gt=0, le=1.0, description="closest approach to the solid, in units of spacing"
    )
    restitution: float = param(
        0.0, units="1", ge=0, le=1.0, description="share of the normal velocity kept after touching the solid"
    )
    air_coupling: Literal["none", "two-way"] = param(
        "none",
        description="'none': eq 16 against still air and no effect on the air (the paper's "
        "algorithm A, computed first); 'two-way': eq 16 against the cloud's air velocity "
        "(input air_velocity on the input cloud_grid), its reaction published as "
        "curtain_drag for the cloud: the falling curtain drags the air along",
    )

    @model_validator(mode="after")
    def _check_alphas(self):
        if not self.alpha_iso < self.alpha_sur:  # eq 3
            raise ValueError(
                f"alpha_iso ({self.alpha_iso}) must be below alpha_sur ({self.alpha_sur}): "
                "eq 3 needs 0 < alpha_iso < alpha_sur < 1"
            )
        return self


class SPHParameters(StreamParameters):
    """Weakly compressible SPH: a soft equation of state (c of the order of |u|max) by default."""

    sound_speed: float = param(
        30.0,
        units="m s-1",
        gt=0,
        description="c, the signal speed of the discrete equations: eq 14's gas constant is "
        "k = 2c² (m² s⁻²), see SPHStream",
    )
    viscosity: float = param(
        0.5, units="m2 s-1", ge=0, description="ν in eq 13 (numerical: stabilises parcels of r_e ~ 1 m)"
    )
