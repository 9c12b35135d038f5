"""cloud.stable-fluids: the spray cloud on a Stable Fluids voxel grid (paper §4.3, algorithm B4–B6).

The air in the box solid.lo..solid.hi moves by the incompressible Navier–Stokes equations (eqs 21–22),
advanced by Stam's six steps (the paper's "Algorithm for spray cloud"):

1. u0 = u + f dt with f the push of the water on the air per unit mass: the spray's ``spray_drag``
   (already solved with the droplets point-implicitly by the spray: the momentum the droplets lost) and
   the falling curtain's ``curtain_drag`` f_c, applied implicitly in its sensitivity K
   (``curtain_drag_rate``), Δu = f_c dt / (ρ + K dt), so that the air never overtakes the water however
   long the window. Each cell's change is shared half and half by its two faces per axis. The paper's
   rule (§4.3: "the velocity of the voxel is also defined as the average velocity of the particles")
   is the option ``spray_velocity_rate`` r: faces bordering voxels with spray relax towards their mean
   spray velocity by 1 - exp(-r dt) per step (the same for any window; 0, the default, turns it off).
2. u1 = u0 + f dt, f the buoyancy of the atmosphere (eq 31, vertical, on the z faces).
3. u2(x) = u1(x - u1 dt): semi-Lagrangian (the paper) or MacCormack with a min/max limiter.
4. (1 - ν dt ∇²) u3 = u2 (implicit), skipped when ν dt / h² is negligible.
5. A φ = -∇·u3 with A = -∇², φ = dt p / ρ (eq 28): jacobi, sor, cg or mgpcg.
6. u4 = u3 - ∇φ.

The cloud density D_c (eq 20) is then carried by u4, removed at the rate 1/``cloud_lifetime``
(B4: "remove them after a constant time"; an exponential decay whose e-folding time is the mean
residence time) and set to zero below ``density_floor`` (the far tail of the advection, which would
otherwise sink into subnormal floats and slow every step by an order of magnitude), and raised to β n
in the voxels holding spray: D <- max(D, β n), which makes eq 20 hold where the spray is, independently
of the time step.

Grid: MAC (staggered). The discrete divergence and gradient are then exact adjoints, the projection is
an orthogonal projection (kinetic energy never grows in it), the 7-point Poisson matrix has no
checkerboard null modes, and a face next to a solid is simply a zero unknown: no flow through solids
to solver precision. (A collocated grid leaves a divergence that the projection cannot remove.) The
published ``air_velocity`` is the cell-centred mean of each cell's faces.

Boundaries: terrain voxels (solid.occupancy on the grid) are solid: their faces carry no flow and the
cloud inside them is zero. Air pockets sealed off from the box faces are treated as solid too (they
have no pressure reference). The six box faces are open: φ = 0 outside (Dirichlet), velocity free, so
air and cloud leave ("the spray cloud that goes out of the boundary is just removed"); air entering
through them carries no cloud.

Budget: per step, mass(after) = mass(before) + source - outflow - decay (+ advection_error, zero with
``conserve_mass``), mass = Σ D_c · cell volume [m3]; diagnostics() gives every term for the window.
The outflow integrates D along the characteristic through each box face. Semi-Lagrangian advection
does not conserve mass by itself; with ``conserve_mass`` the advected density is rescaled globally so
that the advection changes the mass by exactly -outflow, and the relative size of that correction is
reported (``advection_mass_correction``).

Precision: float64 inside (the pressure solve must reach relative residuals well below float32's
reach), except the multigrid preconditioner of mgpcg (float32: CG in float64 still reaches the
tolerance, and float32 kernels with float32 constants vectorise twice as wide), float32 on the
output ports. Memory: about 45 float64 arrays of the grid (more with MacCormack).

Speed: one numba kernel per operator (``kernels``), run on threads over x-planes where that pays:
stencil sweeps from ``numerics.STENCIL_FROM`` cells, kernels that only stream through memory from
``STREAMING_FROM`` (both on two threads at the paper's 80³). The multigrid preconditioner runs in float32 with
semi-coarsening of anisotropic grids (``pressure``); diagnostics come out of passes that read the
data anyway (the divergence before the projection with its right-hand side, the speed with the
gradient subtraction), and the advection writes the masked result directly and skips closed faces
and solid cells. ``threads`` limits the kernels' threads (on a machine shared with other work, one
thread can be faster). ``kegon bench cloud``
measures it.
"""

from __future__ import annotations

import dataclasses
import math

import numba
import numpy as np

from kegon.framework.core import (
    Component,
    Display,
    Grid,
    PhaseTimer,
    SimulationError,
    geometry,
    grid_field,
    readonly,
)
from kegon.framework.numerics import as_input

from . import advection_kernels as A
from . import kernels as K
from .operators import CELL, FACE, Advector, MacGrid, Projector, diffuse
from .params import CloudParameters

__all__ = ["StableFluidsCloud"]

# what set_inputs derives from a window's inputs, and the window's bookkeeping: compile() sets them for
# its trial step and puts them back
_WINDOW_INPUTS = ("forces", "count", "has_spray", "spray_box", "accel", "has_buoyancy", "window_terms", "last")


class StableFluidsCloud(Component):
    """Spray cloud: Stable Fluids air flow on a voxel grid carrying the cloud density D_c = β n."""

    kind = "cloud"
    impl = "stable-fluids"

    Parameters = CloudParameters

    inputs = (
        geometry("solid", "terrain: the box and the occupied voxels"),
        grid_field("spray_count", "1", required=False, description="droplets per voxel n(x) (eq 20)"),
        grid_field(
            "spray_velocity",
            "m s-1",
            vector=True,
            required=False,
            description="mean droplet velocity per voxel (u0 of step 1)",
        ),
        grid_field("buoyancy", "m s-2", required=False, description="vertical acceleration (eq 31)"),
        grid_field(
            "spray_drag",
            "N m-3",
            vector=True,
            required=False,
            description="force of the spray on the air per volume (eq 18's reaction)",
        ),
        grid_field(
            "curtain_drag",
            "N m-3",
            vector=True,
            required=False,
            description="force of the falling stream on the air per volume (eq 16's reaction)",
        ),
        grid_field(
            "curtain_drag_rate",
            "kg m-3 s-1",
            required=False,
            description="sensitivity of curtain_drag to the air velocity (applied implicitly)",
        ),
        grid_field("air_density", "kg m-3", required=False, description="ρ of the air per voxel"),
    )
    outputs = (
        geometry("cloud_grid", "the voxel grid over solid.lo..solid.hi"),
        grid_field("air_velocity", "m s-1", vector=True, description="air velocity at cell centres (u_a of eq 18)"),
        grid_field(
            "cloud_density",
            "1",
            view="volume",
            long_name="spray cloud density D_c (eq 20)",
            display=Display(label="spray cloud", value_range=(500.0, 1e6), log=True),
        ),
    )

    @classmethod
    def ports(cls, params):
        """The cloud drawn from β (one droplet per voxel: visible) to 2000 β, on a log scale."""
        outputs = tuple(
            dataclasses.replace(
                p, display=Display(label="spray cloud", log=True, value_range=(params.beta, 2000 * params.beta))
            )
            if p.name == "cloud_density"
            else p
            for p in cls.outputs
        )
        return tuple(cls.inputs), outputs

    # -- lifecycle ---------------------------------------------------------------------------------
    def setup(self, context):
        super().setup(context)
        p = self.params
        solid = context.inputs["solid"]
        self.grid = Grid.over_box(solid.lo, solid.hi, p.grid)
        occupied = np.asarray(solid.occupancy(self.grid), bool)
        if occupied.shape != tuple(p.grid):
            raise SimulationError(
                f"{self.name}: solid.occupancy returned shape {occupied.shape}, expected the grid {tuple(p.grid)}"
            )
        fluid = K.connected_to_boundary(~occupied)
        self.sealed_cells = int((~occupied).sum() - fluid.sum())
        self.mac = MacGrid.from_fluid(fluid, self.grid.spacing)
        self.advector = Advector(p.advection, p.backtrace == "rk2", self.grid.spacing)
        self.projector = Projector(self.mac, smoothing=p.multigrid_smoothing, omega=p.sor_omega)
        self.faces = self.mac.zeros_faces()
        self.faces_next = self.mac.zeros_faces()
        self.density = np.zeros(self.mac.shape)
        self.density_next = np.zeros(self.mac.shape)
        self.count = np.zeros(self.mac.shape)
        self.spray = np.zeros((*self.mac.shape, 3))
        self.accel = np.zeros(self.mac.shape)
        self.rho = np.full(self.mac.shape, p.air_density)
        self.forces = {}  # spray_drag, curtain_drag: (nx, ny, nz, 3) float32, read-only
        self._no_push = as_input(np.zeros((1, 3)), np.float32)  # stands for a push that is off (not read)
        self._inputs: dict[str, np.ndarray] = {}  # each grid input's float64 copy (``_field``)
        self.curtain_rate = np.zeros(self.mac.shape)
        self.dv = np.zeros((3, *self.mac.shape))  # step 2's change per cell, a component at a time
        self.has_spray = False
        self.has_buoyancy = False
        self.spray_box = (np.zeros(3, np.int64), np.zeros(3, np.int64))  # the box of spray voxels
        self.timer = PhaseTimer()
        self._reset_window()

    def _reset_window(self):
        self.window_terms = {
            "source": 0.0,
            "outflow": 0.0,
            "decay": 0.0,
            "correction": 0.0,
            "advection_error": 0.0,
            "mass_start": self.mass(),
        }
        self.last = {}

    def _field(self, values, name, shape, dtype=None):
        """The input in float64, copied into the component's own array for it (no grid-sized array
        allocated per window); with ``dtype`` float32 (step 2's pushes, 12 MB each at 80³, as the ports
        carry them) read as it is, a read-only view, copied only if it comes in another type."""
        value = np.asarray(values[name])
        if value.shape != shape:
            raise SimulationError(
                f"{self.name}: input {name!r} has shape {value.shape}, expected {shape} "
                f"(the cloud_grid of parameter grid={tuple(self.params.grid)})"
            )
        if dtype is not None:
            return as_input(value, dtype)
        buffer = self._inputs.get(name)
        if buffer is None:
            buffer = self._inputs[name] = np.empty(shape)
        np.copyto(buffer, value)
        return buffer

    def set_inputs(self, values):
        super().set_inputs(values)
        shape = self.mac.shape
        if values.get("spray_count") is not None:
            self.count = self._field(values, "spray_count", shape)
            box = (np.zeros(3, np.int64), np.zeros(3, np.int64))  # of the spray voxels: where step 1 has work
            self.has_spray = K.mask_and_box(self.count, self.mac.fluid, *box) > 0
            if self.has_spray:
                self.spray_box = box
        if values.get("spray_velocity") is not None and self.params.spray_velocity_rate > 0:  # else unread
            self.spray = self._field(values, "spray_velocity", (*shape, 3))
        if values.get("buoyancy") is not None:
            self.accel = self._field(values, "buoyancy", shape)
            self.has_buoyancy = bool(self.accel.any())
        if values.get("air_density") is not None:
            self.rho = self._field(values, "air_density", shape)
        for name in ("spray_drag", "curtain_drag"):
            if values.get(name) is not None:
                force = self._field(values, name, (*shape, 3), np.float32)
                if force.any():
                    self.forces[name] = force
                else:
                    self.forces.pop(name, None)
        if values.get("curtain_drag_rate") is not None:
            self.curtain_rate = self._field(values, "curtain_drag_rate", shape)
        self._reset_window()

    def mass(self) -> float:
        """Σ D_c · cell volume [m3]."""
        return float(K.total(self.density.size, self.density.ravel())) * self.grid.cell_volume

    def do_step(self, t, dt):
        if self.params.threads is None:
            self._step(t, dt)
            return
        previous = numba.get_num_threads()
        numba.set_num_threads(min(self.params.threads, numba.config.NUMBA_NUM_THREADS))
        try:
            self._step(t, dt)
        finally:
            numba.set_num_threads(previous)

    def _step(self, t, dt):
        """The paper's six steps on the air, then B4–B5 on the cloud, each timed (:meth:`timings`)."""
        timer = self.timer
        with timer("forces"):  # steps 1–2: the water's push, buoyancy
            self._add_forces(dt)
        with timer("advect"):  # step 3: self-advection
            self._advect_air(dt)
        with timer("diffuse"):  # step 4: implicit viscosity
            visc = self._diffuse(dt)
        with timer("project"):  # steps 5–6: pressure solve and projection
            solve, div_before, div_after = self._project(t)
        with timer("cloud"):  # B4–B5: the cloud carried, removed, raised to β n at the spray
            self._carry_cloud(t, dt)
        h = min(self.grid.spacing)
        speed = self.projector.max_speed  # max |u| over the faces, from the projection's pass
        self.last = {
            "pressure_iterations": float(solve.iterations),
            "pressure_residual": float(solve.residual),
            "pressure_converged": float(solve.converged),
            "max_divergence": div_after,
            "max_divergence_before_projection": div_before,
            "viscosity_skipped": float(visc.skipped),
            "viscosity_iterations": float(visc.iterations),
            "viscosity_residual": float(visc.residual),
            "max_speed": speed,
            "cfl": speed * dt / h,
        }

    def _add_forces(self, dt):
        """Steps 1–2: u1 = u + f dt, f the water's push (and the paper's spray velocity rule if asked
        for), then the buoyancy of eq 31 on the z faces."""
        p, g, u = self.params, self.mac, self.faces
        if self.forces:
            self._push(u, dt)
        if self.has_spray and p.spray_velocity_rate > 0:
            weight = -math.expm1(-p.spray_velocity_rate * dt)
            for axis in range(3):
                K.blend_spray_velocity(
                    u[axis].size, u[axis], axis, self.count, self.spray, weight, g.open[axis], *self.spray_box
                )
        if self.has_buoyancy:
            K.add_vertical_force(u[2].size, u[2], self.accel, dt, g.open[2])

    def _advect_air(self, dt):
        """Step 3: u2(x) = u1(x - u1 dt), closed faces 0."""
        u, nxt = self.faces, self.faces_next
        for axis in range(3):
            self.advector(u[axis], FACE[axis], u, dt, nxt[axis], mask=self.mac.open[axis])
        self.faces, self.faces_next = nxt, u

    def _diffuse(self, dt):
        """Step 4: (1 - ν dt ∇²) u3 = u2."""
        p = self.params
        return diffuse(
            self.mac,
            self.faces,
            p.viscosity,
            dt,
            skip_below=p.viscosity_skip,
            tol=p.viscosity_tolerance,
            max_iterations=p.viscosity_max_iterations,
        )

    def _project(self, t):
        """Steps 5–6 (eq 28): A φ = -∇·u3, u4 = u3 - ∇φ. Returns the solve and max |∇·u| before and after."""
        p, u = self.params, self.faces
        solve = self.projector(
            u, p.pressure_solver, p.pressure_tolerance, p.pressure_max_iterations, warm_start=p.warm_start
        )
        if not math.isfinite(solve.residual):
            raise SimulationError(
                f"{self.name}: the pressure solve ({p.pressure_solver}) diverged at "
                f"t={t:.4g} s; try pressure_solver='mgpcg' or check the inputs"
            )
        if p.require_convergence and not solve.converged:
            raise SimulationError(
                f"{self.name}: pressure_solver={p.pressure_solver!r} stopped after {solve.iterations} "
                f"iterations at relative residual {solve.residual:.3g} > pressure_tolerance="
                f"{p.pressure_tolerance:g}; raise pressure_max_iterations or use 'mgpcg'"
            )
        return solve, self.projector.divergence_before, self.projector.max_divergence(u)

    def _carry_cloud(self, t, dt):
        """B4–B5: D_c carried by the divergence-free air (leaving through the box faces), removed at
        1/cloud_lifetime, and raised to β n where the spray is (eq 20); every term into the budget."""
        p, g, u = self.params, self.mac, self.faces
        volume = self.grid.cell_volume
        mass_before = self.mass()
        outflow = min(A.boundary_outflow(self.density.size, self.density, *u, *self.grid.spacing, dt), mass_before)
        self.advector(self.density, CELL, u, dt, self.density_next, outside_zero=True, mask=g.fluid)
        self.density, self.density_next = self.density_next, self.density
        mass_advected = self.mass()
        correction, error = 0.0, 0.0
        if p.conserve_mass and mass_advected > 0.0:
            factor = (mass_before - outflow) / mass_advected
            K.scale(self.density.size, self.density.ravel(), factor)
            correction = factor - 1.0
        else:  # what advection created or destroyed besides the outflow (kept in the budget)
            error = mass_advected - (mass_before - outflow)
        factor = 1.0 if p.cloud_lifetime is None else math.exp(-dt / p.cloud_lifetime)
        removed = K.decay(self.density.size, self.density.ravel(), factor, p.density_floor) * volume
        added = 0.0
        if self.has_spray:  # eq 20: D_c = β n where the spray is
            added = K.raise_to_source(self.density.size, self.density, self.count, p.beta, g.fluid) * volume
        if not math.isfinite(self.mass()):
            raise SimulationError(f"{self.name}: the cloud density became non-finite at t={t:.4g} s")
        w = self.window_terms
        w["source"] += added
        w["outflow"] += outflow
        w["decay"] += removed
        w["correction"] = correction
        w["advection_error"] += error

    def _push(self, u, dt):
        """Δu = dt (f_spray / ρ + f_curtain / (ρ + K dt)) per cell, shared by the cell's faces."""
        spray, curtain = (self.forces.get(name, self._no_push) for name in ("spray_drag", "curtain_drag"))
        K.cell_push(
            self.rho.size,
            self.dv.reshape(3, -1),
            *(a.reshape(-1, a.shape[-1]) for a in (spray, curtain)),
            "spray_drag" in self.forces,
            "curtain_drag" in self.forces,
            self.rho.ravel(),
            self.curtain_rate.ravel(),
            dt,
        )
        for axis in range(3):
            K.add_cell_velocity_change(u[axis].size, u[axis], axis, self.dv[axis], self.mac.open[axis])

    def get_outputs(self, names=None):
        velocity = np.empty((*self.mac.shape, 3), dtype=np.float32)
        K.cell_velocity(velocity.size // 3, *self.faces, velocity)
        return {
            "cloud_grid": self.grid,
            "air_velocity": readonly(velocity, copy=False),
            "cloud_density": readonly(self.density.astype(np.float32), copy=False),
        }

    def diagnostics(self):
        w = self.window_terms
        mass = self.mass()
        out = {
            "cloud_mass": mass,
            "cloud_mass_change": mass - w["mass_start"],
            "cloud_source": w["source"],
            "cloud_outflow": w["outflow"],
            "cloud_decay": w["decay"],
            "advection_mass_correction": w["correction"],
            "cloud_advection_error": w["advection_error"],
            "sealed_cells": float(self.sealed_cells),
        }
        out.update(self.last)
        return out

    def get_state(self):
        return {
            "faces": [q.copy() for q in self.faces],
            "density": self.density.copy(),
            "phi": self.projector.phi.copy(),
        }

    def set_state(self, state):
        for q, saved in zip(self.faces, state["faces"]):
            q[...] = saved
        self.density[...] = state["density"]
        self.projector.phi[...] = state["phi"]

    def max_dt(self):
        return None  # unconditionally stable (semi-Lagrangian advection, implicit viscosity)

    def timings(self):
        """Wall seconds per phase since setup: forces (steps 1–2), advect (3), diffuse (4), project
        (5–6), cloud (B4–B5)."""
        return dict(self.timer.seconds)

    def compile(self):
        """One step of a window with every input present (zero pushes and spray, a small checkerboard
        buoyancy so that the pressure solve iterates, a unit cloud to carry), so that each branch's
        kernels load on this grid, hence in the builds the run uses; then the state as it was."""
        saved = self.get_state()
        held = {name: getattr(self, name) for name in _WINDOW_INPUTS}
        zero = as_input(np.zeros((*self.mac.shape, 3)), np.float32)  # as the ports deliver the pushes
        self.forces = {"spray_drag": zero, "curtain_drag": zero}
        self.count, self.has_spray = np.zeros(self.mac.shape), True
        K.mask_and_box(self.count, self.mac.fluid, np.zeros(3, np.int64), np.zeros(3, np.int64))  # set_inputs' kernel
        self.spray_box = (np.zeros(3, np.int64), np.array(self.mac.shape, np.int64))
        # a buoyancy with divergence (a checkerboard), so that the pressure solve iterates
        i, j, k = np.indices(self.mac.shape)
        self.accel, self.has_buoyancy = 1e-3 * ((i + j + k) % 2), True
        self.density[...] = self.mac.fluid  # a cloud to carry, rescale and decay
        try:
            self.do_step(self.context.t_start, self.context.window)
        finally:
            for name, value in held.items():
                setattr(self, name, value)
            self.set_state(saved)
            self.timer = PhaseTimer()
