"""The cloud's parameters (:class:`CloudParameters`)."""

from __future__ import annotations

from typing import Literal

from pydantic import field_validator, model_validator

from kegon.framework.core import Parameters, param


class CloudParameters(Parameters):
    """The cloud's parameters: grid, eq 20's β, the six steps' options, the cloud's removal."""

    grid: tuple[int, int, int] = param((80, 80, 80), description="voxels along x, y, z (paper: 80³)")
    beta: float = param(500.0, gt=0, description="β of eq 20: cloud density per spray droplet in a voxel")
    spray_velocity_rate: float = param(
        0.0,
        units="s-1",
        ge=0,
        description="step 1, the paper's rule as a rate: faces of voxels with spray "
        "relax towards the spray's mean velocity by 1 - exp(-rate dt) "
        "(0: off; the momentum of spray_drag is the physical push)",
    )
    air_density: float = param(
        1.2, units="kg m-3", gt=0, description="ρ of the air where the input air_density is not connected"
    )
    cloud_lifetime: float | None = param(
        10.0, units="s", gt=0, description="B4: e-folding time of the cloud's removal (None: never)"
    )
    density_floor: float = param(
        1e-6,
        ge=0,
        description="D_c below this is set to 0 (and counted as "
        "decay): the far tail of advection, 8 orders below one particle per voxel",
    )
    viscosity: float = param(1.5e-5, units="m2 s-1", ge=0, description="ν of eq 21 (air: 1.5e-5)")
    viscosity_skip: float = param(1e-4, ge=0, description="step 4 is skipped when ν dt / h² is below this")
    viscosity_tolerance: float = param(1e-6, gt=0, lt=1, description="relative residual of step 4")
    viscosity_max_iterations: int = param(200, ge=1, description="Gauss-Seidel sweeps of step 4 at most")
    advection: Literal["semi-lagrangian", "maccormack"] = param(
        "semi-lagrangian",
        description="step 3: the paper's semi-Lagrangian, or MacCormack (about "
        "twice the cost, less numerical diffusion) with a min/max limiter",
    )
    backtrace: Literal["euler", "rk2"] = param(
        "euler", description="departure point: x - u dt (the paper) or the midpoint rule"
    )
    pressure_solver: Literal["jacobi", "sor", "cg", "mgpcg"] = param(
        "mgpcg",
        description="step 5: Jacobi sweeps, red-black SOR, conjugate gradients, or multigrid-preconditioned CG",
    )
    pressure_tolerance: float = param(1e-5, gt=0, lt=1, description="relative residual ‖b-Aφ‖/‖b‖")
    pressure_max_iterations: int = param(1000, ge=1, description="iteration cap (sweeps for jacobi and sor)")
    sor_omega: float | None = param(None, gt=0, lt=2, description="SOR factor (None: optimal for the box)")
    multigrid_smoothing: int = param(
        2, ge=1, le=8, description="red-black sweeps before and after each coarse correction"
    )
    warm_start: bool = param(True, description="start the pressure solve from the last step's φ")
    require_convergence: bool = param(
        False,
        description="raise when the pressure solve stops at its cap above the tolerance "
        "(otherwise the residual is reported in diagnostics)",
    )
    conserve_mass: bool = param(
        True, description="rescale the advected cloud so that only the outflow changes its mass"
    )
    threads: int | None = param(
        None,
        ge=1,
        description="numba threads for this component's kernels "
        "(None: numba's setting); 1 can be faster "
        "on an oversubscribed machine",
    )

    @field_validator("grid")
    @classmethod
    def _grid_size(cls, value):
        if any(n < 4 for n in value) or any(n > 1024 for n in value):
            raise ValueError(f"grid: each of the three counts must lie in 4..1024, got {value}")
        return value

    @model_validator(mode="after")
    def _jacobi_cap(self):
        if self.pressure_solver in ("jacobi", "sor") and self.pressure_max_iterations < 10:
            raise ValueError(
                "pressure_max_iterations: jacobi and sor check the residual every 10 sweeps; give at least 10"
            )
        return self
