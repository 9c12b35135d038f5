"""The water stream: parcels leave the lip, fall, and vanish into the basin (paper section 4.1, algorithm A).

``stream.sph`` (:class:`SPHStream`) is weakly compressible SPH exactly as the paper writes it: density by
the poly6 kernel (eqs 8, 11), pressure gradient by the spiky kernel with the averaged pressure
(eqs 9, 12), viscosity (eqs 10, 13), the equation of state p = k(ρ − ρ0) clamped at 0 (eq 14), gravity
and the air resistance of a sphere (eqs 15–16). ``stream.ballistic`` (:class:`BallisticStream`) is the
cheap option: parcels under gravity and drag only (eqs 15–16), with the same poly6 density for the
classification. Both share emission, removal, boundaries, neighbour search, density, classification
(eqs 1–3) and time integration through :class:`StreamBase`.

Design choices
- float32 particle state. The parcels are tens of centimetres with r_e of order a metre in a domain of
  a few hundred metres: float32 resolves ~10⁻⁵ m there, far below anything SPH at this resolution
  resolves, while halving the memory traffic of the neighbour loops (the cost of every step).
  Neighbour sums accumulate per cell row in float32 and over rows in float64. State per particle:
  position, velocity, acceleration (3 × 12 B), density 4 B, id 8 B, class 1 B = 49 B. Work arrays of
  a step add wall distance and normal (16 B), cell key and sort order (8 B), neighbour count (4 B),
  1/ρ and p/ρ (8 B): 85 B per particle in all, plus one int32 per cell of the cell list and
  a per-cell buffer of its 27-cell neighbourhood (≈ 8 KB per thread).
- Eq 12 as written: Σ_j m p_i/ρ_j ∇W_ij ≈ p_i ∇1 = 0, so the averaged-pressure sum estimates ∇p/2 and
  the discrete momentum equation carries sound at sqrt(k/2). SPHStream therefore sets eq 14's gas
  constant k = 2c² from the parameter ``sound_speed`` c: c is then the real signal speed (used in the
  CFL condition) and the resting density profile is ρ − ρ0 = ρ0 g depth / c² (the eq 14 pressure is
  twice the hydrostatic one). The density error of a setting is about (|u|/c)² in impacts and
  g·depth/c² at rest; ``diagnostics()`` reports the measured value.
- Time integration: velocity Verlet (half kick, drift, forces, half kick), one force evaluation per
  step, exact for constant acceleration (free fall is the parabola to round-off). Velocity-dependent
  terms (viscosity, drag) use the half-step velocity.
- Stability: dt ≤ cfl·r_e/(c + |u|max) for SPH, dt ≤ cfl·r_e/|u|max for ballistic parcels (so that no
  parcel skips a neighbour cell or the wall's reach), dt ≤ 0.125 r_e²/ν (SPH viscosity) and
  dt ≤ 0.5/(k_d |u|max) (explicit drag). ``max_dt()`` evaluates these with |u|max grown by
  max(|a|max, g) over one coupling window, with 10 % headroom; ``do_step`` raises SimulationError
  when handed a dt above the limit at the current state, so an unstable step is never taken.
- Boundaries from the terrain's signed distance: the signed distance is sampled once on a grid
  (cells ≥ r_e/2) and interpolated with its gradient for the wall terms; parcels whose interpolated
  distance is within wall_distance plus the grid diagonal (a bound on the interpolation error of a
  1-Lipschitz function) are queried exactly with ``solid.signed_distance``.
  A particle closer than ``wall_distance·spacing`` is moved out along the normal and loses its
  velocity into the wall. In SPH the wall also adds density ρ0 Ψ(d) (the share of the poly6 kernel
  beyond a plane at distance d) and a push (p_i/ρ_i) Φ(d) n (eq 12 with the wall a continuum at ρ0
  and pressure p_i), so a resting column is supported without ghost particles. Corners are treated
  as the nearest plane.
- Mass: the parcel mass m is chosen so that a simple cubic lattice of the given spacing has density ρ0
  under eq 11; the emitted mass flux is exactly ρ0·flow_rate.
- The air (eq 16): −k_d |u − u_a| (u − u_a) with k_d = 3 ρ_a C_r / (4 ρ0 D), D = ``drag_diameter`` (default
  the parcel's own sphere; a high fall breaks up into drops, whose drag per kg is larger by the ratio of
  the diameters). With ``air_coupling: two-way`` u_a is the cloud's air (lagged, trilinear at the
  parcel) and the reaction of every half kick, −m a_d dt/2, is summed on the cloud's cells: published as
  ``curtain_drag`` [N m-3], the window's mean force, with its sensitivity ``curtain_drag_rate``
  Σ m 2 k_d |u − u_a| / V, so that the cloud can apply it implicitly. What the parcels lose, the air gains:
  water and air exchange momentum, they do not create it (tests). Otherwise u_a = 0 (still air) and the
  air feels nothing (the paper: the stream is computed first, algorithm A).
- Impacts: the parcels removed by 'basin' in a window, moved back along their velocity onto the removal
  level, with their velocity and mass (port group ``impacts``): the plunge pool's source of spray.
- Removal causes: 'basin' (below the removal level, the pool surface by default), 'domain' (outside
  solid.lo..hi), 'solid' (still inside the solid after three pushes: never silently kept inside).
- Particle cap: at max_particles a lip layer that does not fit whole is not emitted (counted as
  'refused'; at_capacity: error stops the run instead).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import model_validator

from kegon.framework.core import (
    GRAVITY, Component, Grid, Parameters, ScenarioError, SimulationError, geometry, grid_field, param,
    particles, readonly)

from . import kernels

MAIN, SURFACE, ISOLATED = 0, 1, 2  # water_class values (eqs 1–3)
_F32 = np.float32


class StreamParameters(Parameters):
    """Parameters shared by both stream implementations (defaults for a ~100 m fall, parcels 0.5 m)."""

    spacing: float = param(0.5, units="m", gt=0, description="parcel spacing s (the emitted lattice); "
                           "parcel volume ≈ s³")
    smoothing_ratio: float = param(2.2, units="1", ge=1.5, le=4.0,
                                   description="radius of influence r_e / spacing. 2.2: 32 neighbours on "
                                   "the lattice (~45 disordered), and a flat face of a lattice block reads "
                                   "0.778 ρ0 < α_sur ρ0, so it is classified free surface (at 2.1: 0.792)")
    rest_density: float = param(1000.0, units="kg m-3", gt=0, description="ρ0 = ρ_main of water")
    air_density: float = param(1.2, units="kg m-3", ge=0, description="ρ_a in eq 16 (still air)")
    drag_coefficient: float = param(0.47, units="1", ge=0, description="C_r of a sphere, eq 16")
    drag_diameter: float | None = param(None, units="m", gt=0,
                                        description="D_p in eq 16; None: the sphere of the parcel volume")
    flow_rate: float = param(24.0, units="m3 s-1", ge=0, description="volume flux leaving the lip")
    lip_width: float = param(8.0, units="m", gt=0, description="width of the sheet at the lip (along y)")
    entry_velocity: float = param(2.0, units="m s-1", gt=0, description="speed of the water at the lip (+x)")
    removal_level: float | None = param(None, units="m",
                                        description="z below which parcels join the basin; None: pool_level")
    max_particles: int = param(262_144, units="1", ge=1, description="cap on the particle count")
    at_capacity: Literal["refuse-emission", "error"] = param(
        "refuse-emission", description="at the cap: skip (and count) lip layers that do not fit, or fail")
    prefill: bool = param(False, description="start in steady state: the layers of one fall time placed on "
                                             "their drag-free paths from the lip (counted as 'added')")
    alpha_sur: float = param(0.79, units="1", gt=0, lt=1, description="eq 1: ρ_sur = α_sur ρ_main")
    alpha_iso: float = param(0.45, units="1", gt=0, lt=1, description="eq 2: ρ_iso = α_iso ρ_main")
    cfl: float = param(0.4, units="1", gt=0, le=1.0, description="λ in dt ≤ λ r_e / (c + |u|max)")
    wall_distance: float = param(0.5, units="1", gt=0, le=1.0,
                                 description="closest approach to the solid, in units of spacing")
    restitution: float = param(0.0, units="1", ge=0, le=1.0,
                               description="share of the normal velocity kept after touching the solid")
    air_coupling: Literal["none", "two-way"] = param(
        "none", description="'none': eq 16 against still air and no effect on the air (the paper's "
                            "algorithm A, computed first); 'two-way': eq 16 against the cloud's air velocity "
                            "(input air_velocity on the input cloud_grid), its reaction published as "
                            "curtain_drag for the cloud: the falling curtain drags the air along")

    @model_validator(mode="after")
    def _check_alphas(self):
        if not self.alpha_iso < self.alpha_sur:  # eq 3
            raise ValueError(f"alpha_iso ({self.alpha_iso}) must be below alpha_sur ({self.alpha_sur}): "
                             "eq 3 needs 0 < alpha_iso < alpha_sur < 1")
        return self


class StreamBase(Component):
    """Shared machinery: emission at the lip, boundaries, removal, neighbour search, eq 11 density,
    eqs 1–3 classification, velocity Verlet. Subclasses provide the accelerations."""

    kind = "stream"
    parallel_from = 16_384  # particles: below this the neighbour loops run serially (thread start-up
    #                          and barriers cost more than they save on a loaded 2-core machine)
    Parameters = StreamParameters
    inputs = (geometry("solid", "terrain: signed distance, lip, pool level"),)
    outputs = (
        particles("water_id", "1", group="water", dtype="int64", description="stable parcel id"),
        particles("water_position", "m", group="water", vector=True, dtype="float32", view="points",
                  color_by="water_class"),
        particles("water_velocity", "m s-1", group="water", vector=True, dtype="float32"),
        particles("water_density", "kg m-3", group="water", dtype="float32", description="eq 11"),
        particles("water_class", "1", group="water", dtype="int8",
                  description="eqs 1-3: 0 main, 1 free surface, 2 isolated",
                  attrs={"flag_values": (MAIN, SURFACE, ISOLATED), "flag_meanings": "main free_surface isolated"}),
        particles("isolated_id", "1", group="isolated", dtype="int64"),
        particles("isolated_position", "m", group="isolated", vector=True, dtype="float32", view="points"),
        particles("isolated_velocity", "m s-1", group="isolated", vector=True, dtype="float32"),
        particles("isolated_mass", "kg", group="isolated", dtype="float32", description="water mass of the parcel"),
        particles("impact_position", "m", group="impacts", vector=True, dtype="float32", view="points",
                  description="where a parcel reached the pool this window (on the removal level)"),
        particles("impact_velocity", "m s-1", group="impacts", vector=True, dtype="float32",
                  description="its velocity as it reached the pool"),
        particles("impact_mass", "kg", group="impacts", dtype="float32", description="its water mass"),
    )
    coupling_inputs = (
        geometry("cloud_grid", "the cloud's grid: air_velocity lives there and curtain_drag is deposited there"),
        grid_field("air_velocity", "m s-1", vector=True, lag=True, initial=0.0, required=False,
                   description="u_a of eq 16 at the cloud's cell centres (still air when not connected)"),
    )
    coupling_outputs = (
        grid_field("curtain_drag", "N m-3", vector=True, long_name="force of the falling water on the air per volume",
                   description="the reaction of eq 16, averaged over the window"),
        grid_field("curtain_drag_rate", "kg m-3 s-1", long_name="sensitivity of curtain_drag to the air velocity",
                   description="Σ m 2 k_d |u − u_a| / V: the cloud applies curtain_drag implicitly with it"),
    )

    @classmethod
    def ports(cls, params):
        if params.air_coupling == "two-way":
            return cls.inputs + cls.coupling_inputs, cls.outputs + cls.coupling_outputs
        return tuple(cls.inputs), tuple(cls.outputs)

    # -- setup -------------------------------------------------------------------------------------
    def setup(self, context):
        super().setup(context)
        p = self.params
        self.solid = context.inputs["solid"]
        self.domain_lo = np.asarray(self.solid.lo, np.float64)
        self.domain_hi = np.asarray(self.solid.hi, np.float64)
        self.removal_level = float(self.solid.pool_level if p.removal_level is None else p.removal_level)
        self.gravity = np.asarray(GRAVITY, np.float64)

        # kernels (eqs 8–10) and the parcel: mass so that a cubic lattice of `spacing` has density ρ0
        self.re = p.smoothing_ratio * p.spacing
        self.c_density = 315.0 / (64.0 * math.pi * self.re ** 9)
        self.c_grad = 45.0 / (math.pi * self.re ** 6)
        self.mass = p.rest_density / (self.c_density * p.spacing ** 6 *
                                      kernels.lattice_kernel_sum(p.smoothing_ratio))
        self.parcel_volume = self.mass / p.rest_density
        diameter = p.drag_diameter or (6.0 * self.parcel_volume / math.pi) ** (1.0 / 3.0)
        # eq 15–16 with ρ_p V_p = ρ0 π D³/6: F_air/(ρ_p V_p) = −(3 ρ_a C_r / (4 ρ0 D)) |u| u
        self.drag_k = 3.0 * p.air_density * p.drag_coefficient / (4.0 * p.rest_density * diameter)
        self.drag_diameter = diameter
        self.d_min = p.wall_distance * p.spacing

        self._setup_emission()
        self._check_scene()
        self._setup_boundary_grid()
        self._setup_air(context.inputs.get("cloud_grid"))

        n = 0  # positions, velocities, accelerations are stored (3, n): rows contiguous for the kernels
        self.pos = np.zeros((3, n), _F32)
        self.vel = np.zeros((3, n), _F32)
        self.acc = np.zeros((3, n), _F32)
        self.rho = np.zeros(n, _F32)
        self.cls = np.zeros(n, np.int8)
        self.ids = np.zeros(n, np.int64)
        self.n_neighbours = np.zeros(n, np.int32)
        self.a_drag = np.zeros((3, n), _F32)     # eq 16 part of acc (kept for the reaction on the air)
        self.drag_rate = np.zeros(n, _F32)       # 2 k_d |u − u_a| [s-1]
        self._reset_window()
        self.next_id = 0
        self.layers_emitted = 0
        self.counts = {"emitted": 0, "added": 0, "refused": 0,
                       "removed_basin": 0, "removed_domain": 0, "removed_solid": 0}
        self.impact_total = 0.0  # kg that reached the pool (cumulative)
        self.vmax = 0.0
        self.amax = 0.0
        self.window_substeps = 0
        self.t_start = float(context.t_start)
        if p.prefill:
            self._prefill()

    def _prefill(self):
        """The stream as if the lip had emitted for one fall time: layer k, of age k·period, on the
        parabola x = x0 + U τ, z = z0 − g τ²/2 (no drag), youngest first up to max_particles."""
        if not math.isfinite(self.layer_period):
            return
        g = -float(self.gravity[2])
        drop = float(self.layer[:, 2].min()) - self.removal_level
        fall_time = math.sqrt(2.0 * max(drop, 0.0) / g)
        n_layer = self.layer.shape[0]
        ages = np.arange(1, int(fall_time / self.layer_period) + 1) * self.layer_period
        ages = ages[: self.params.max_particles // n_layer]
        if ages.size == 0:
            return
        tau = np.repeat(ages, n_layer)
        pos = np.tile(self.layer, (ages.size, 1))
        pos[:, 0] += self.params.entry_velocity * tau
        pos[:, 2] -= 0.5 * g * tau ** 2
        vel = np.zeros_like(pos)
        vel[:, 0] = self.params.entry_velocity
        vel[:, 2] = -g * tau
        self.add_particles(pos, vel)

    def _setup_emission(self):
        """The lip: a sheet of width W and thickness T = Q/(U W) on a lattice of ny × nz parcels per
        layer; a layer every period = ny·nz·m/(ρ0 Q), so the mass flux is exactly ρ0 Q."""
        p = self.params
        s = p.spacing
        ny = max(1, round(p.lip_width / s))
        thickness = p.flow_rate / (p.entry_velocity * p.lip_width)
        nz = max(1, round(thickness / s))
        sy = p.lip_width / ny
        sz = thickness / nz if nz > 1 else s
        lip = np.asarray(self.solid.lip, np.float64)
        y = lip[1] + (np.arange(ny) - 0.5 * (ny - 1)) * sy
        z = lip[2] + self.d_min + np.arange(nz) * sz
        yy, zz = np.meshgrid(y, z, indexing="ij")
        # one radius of influence beyond the lip edge: the new parcels feel no wall density there
        self.layer = np.stack([np.full(yy.size, lip[0] + self.re), yy.ravel(), zz.ravel()], axis=1)
        self.layer_period = (self.layer.shape[0] * self.parcel_volume / p.flow_rate
                             if p.flow_rate > 0 else math.inf)

    def _check_scene(self):
        """The lip sheet must start inside the domain and above the removal level."""
        if not math.isfinite(self.layer_period):
            return
        problems = []
        lo, hi = self.layer.min(axis=0), self.layer.max(axis=0)
        if np.any(lo < self.domain_lo) or np.any(hi > self.domain_hi):
            problems.append(f"stream '{self.name}': the lip sheet spans {lo.round(3).tolist()} .. "
                            f"{hi.round(3).tolist()} m, outside the terrain's domain "
                            f"{self.domain_lo.tolist()} .. {self.domain_hi.tolist()} m; lower lip_width or "
                            "flow_rate, or enlarge the terrain's domain")
        if lo[2] <= self.removal_level:
            problems.append(f"stream '{self.name}': the lip sheet starts at z = {lo[2]:.3g} m, not above the "
                            f"removal level {self.removal_level:.3g} m; set removal_level below the lip")
        if problems:
            raise ScenarioError(problems)

    def _setup_boundary_grid(self):
        """Signed distance sampled once at cell centres (cells ≥ r_e/2, at most ~4·10⁶ of them)."""
        extent = self.domain_hi - self.domain_lo
        h = max(0.5 * self.re, (float(np.prod(extent)) / 4.0e6) ** (1.0 / 3.0))
        shape = tuple(int(max(2, math.ceil(e / h))) for e in extent)
        grid = Grid.over_box(self.domain_lo, self.domain_hi, shape)
        self.sdf_grid = np.ascontiguousarray(self.solid.sdf_on(grid), dtype=_F32)
        self.sdf_lo = np.asarray(grid.lo, np.float64)
        self.sdf_inv_h = 1.0 / np.asarray(grid.spacing, np.float64)
        # |interpolated − true distance| ≤ the cell diagonal (the distance is 1-Lipschitz)
        self.sdf_error = float(np.linalg.norm(grid.spacing))

    def _setup_air(self, grid):
        """The air the parcels drag (eq 16): the cloud's grid when coupled two-way, else still air."""
        self.coupled = self.params.air_coupling == "two-way"
        if self.coupled and not isinstance(grid, Grid):
            raise ScenarioError(f"stream '{self.name}': air_coupling 'two-way' needs the static input cloud_grid "
                                f"(a core.Grid; got {type(grid).__name__}): connect a cloud component's cloud_grid")
        self.air_grid = grid if self.coupled else Grid((1, 1, 1), (0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
        self.air_lo = np.asarray(self.air_grid.lo, np.float64)
        self.air_inv_h = 1.0 / np.asarray(self.air_grid.spacing, np.float64)
        self.still_air = np.zeros((1, 1, 1, 3), _F32)
        self.air = self.still_air

    def _reset_window(self):
        """Start the accumulators of a coupling window: the curtain's push on the air and the impacts."""
        shape = tuple(self.air_grid.shape) if self.coupled else (1, 1, 1)
        self.reaction = np.zeros((*shape, 3))    # Σ over half kicks of −m a_drag dt/2 [kg m s-1]
        self.reaction_rate = np.zeros(shape)      # Σ m rate dt/2 [kg]
        self.window_time = 0.0
        self.impacts = {"position": np.zeros((0, 3), _F32), "velocity": np.zeros((0, 3), _F32)}

    # -- the step ----------------------------------------------------------------------------------
    def set_inputs(self, values):
        super().set_inputs(values)
        self.window_substeps = 0  # a new coupling window begins
        self._reset_window()
        air = values.get("air_velocity")
        if self.coupled and air is not None:
            air = np.asarray(air)
            shape = (*self.air_grid.shape, 3)
            if air.ndim == 0:
                air = np.full(shape, float(air), _F32)
            if air.shape != shape:
                raise SimulationError(f"stream '{self.name}': air_velocity has shape {air.shape}, expected {shape} "
                                      "(the cloud_grid's cells x 3); connect the cloud's air_velocity")
            self.air = np.ascontiguousarray(air, dtype=_F32)

    def do_step(self, t, dt):
        self._check_time_step(dt)
        kernels.kick(self.vel, self.acc, 0.5 * dt)   # velocity Verlet: half kick with a(t)
        self._push_air(0.5 * dt)                     # ... whose eq 16 part the air feels back
        kernels.drift(self.pos, self.vel, dt)        # x += u dt
        self._emit_at_lip(t + dt)                    # A2: add water parcels at the lip
        self._update_particles()                     # A2–A4: boundaries, removal, ρ, classes, a(t+dt)
        kernels.kick(self.vel, self.acc, 0.5 * dt)   # half kick with a(t + dt)
        self._push_air(0.5 * dt)
        self.vmax, self.amax = kernels.max_norms(self.vel, self.acc) if self.present else (0.0, 0.0)
        self.window_substeps += 1
        self.window_time += dt

    def _push_air(self, dt):
        """The reaction of eq 16 over a half kick, onto the cells of the cloud grid."""
        if self.coupled and self.present:
            kernels.deposit_reaction(self.pos, self.a_drag, self.drag_rate, self.mass * dt, self.air_lo,
                                     self.air_inv_h, self.reaction, self.reaction_rate)

    def _update_particles(self):
        wall_d, wall_n, stuck = self._enforce_boundaries()
        keep = self._removal_mask(stuck)
        cells, cell_start, dims, wall_d, wall_n = self._sort_by_cell(keep, wall_d, wall_n)
        if self.present == 0:
            return
        # eq 11 (+ the wall's share of the kernel): density of every parcel
        density = kernels.density_parallel if self.present >= self.parallel_from else kernels.density
        density(self.pos, cells, cell_start, dims, self.cell_lo, self.mass, self.re, self.c_density,
                self.params.rest_density, wall_d, self.rho, self.n_neighbours)
        # A3, eqs 1–3: main, free surface, isolated by density
        kernels.classify(self.rho, self.params.rest_density, self.params.alpha_sur,
                         self.params.alpha_iso, self.cls)
        # A4: accelerations at the new positions; eq 16 against the air (still air unless coupled)
        self._accelerations(cells, cell_start, dims, wall_d, wall_n)
        self.a_drag = np.empty((3, self.present), _F32)
        self.drag_rate = np.empty(self.present, _F32)
        kernels.air_drag(self.pos, self.vel, self.air, self.air_lo, self.air_inv_h, self.drag_k, self.acc,
                         self.a_drag, self.drag_rate)

    def _accelerations(self, cells, cell_start, dims, wall_d, wall_n):
        raise NotImplementedError

    # -- emission ----------------------------------------------------------------------------------
    def _emit_at_lip(self, t_end):
        """Emit every lip layer due by t_end, advanced by its age along the entry velocity."""
        if not math.isfinite(self.layer_period):
            return
        p = self.params
        due = math.floor((t_end - self.t_start) / self.layer_period + 1e-9) + 1
        new_pos = []
        for k in range(self.layers_emitted, due):
            self.layers_emitted += 1
            n_layer = self.layer.shape[0]
            if self.present + sum(len(a) for a in new_pos) + n_layer > p.max_particles:
                if p.at_capacity == "error":
                    raise SimulationError(
                        f"stream '{self.name}': max_particles = {p.max_particles} reached at t = {t_end:.4g} s; "
                        "raise max_particles, lower flow_rate or enlarge spacing, or set "
                        "at_capacity: refuse-emission")
                self.counts["refused"] += n_layer
                continue
            age = t_end - (self.t_start + k * self.layer_period)
            layer = self.layer.copy()
            layer[:, 0] += p.entry_velocity * age
            new_pos.append(layer)
        if new_pos:
            pos = np.concatenate(new_pos)
            vel = np.zeros_like(pos)
            vel[:, 0] = p.entry_velocity
            self._append(pos, vel)
            self.counts["emitted"] += len(pos)

    def _append(self, pos, vel):
        n = len(pos)
        self.pos = np.concatenate([self.pos, pos.T.astype(_F32)], axis=1)
        self.vel = np.concatenate([self.vel, vel.T.astype(_F32)], axis=1)
        self.acc = np.concatenate([self.acc, np.repeat(self.gravity.astype(_F32)[:, None], n, axis=1)], axis=1)
        self.rho = np.concatenate([self.rho, np.full(n, self.params.rest_density, _F32)])
        self.cls = np.concatenate([self.cls, np.zeros(n, np.int8)])
        self.ids = np.concatenate([self.ids, np.arange(self.next_id, self.next_id + n, dtype=np.int64)])
        self.n_neighbours = np.concatenate([self.n_neighbours, np.zeros(n, np.int32)])
        self.a_drag = np.concatenate([self.a_drag, np.zeros((3, n), _F32)], axis=1)
        self.drag_rate = np.concatenate([self.drag_rate, np.zeros(n, _F32)])
        self.next_id += n

    def add_particles(self, positions, velocities=None):
        """Place parcels directly (initial conditions, tests): positions (n,3) [m], velocities [m s-1].
        Their densities, classes and accelerations are evaluated at once."""
        pos = np.asarray(positions, np.float64).reshape(-1, 3)
        vel = np.zeros_like(pos) if velocities is None else np.asarray(velocities, np.float64).reshape(-1, 3)
        if self.present + len(pos) > self.params.max_particles:
            raise SimulationError(f"stream '{self.name}': adding {len(pos)} parcels exceeds max_particles = "
                                  f"{self.params.max_particles}; raise max_particles")
        self._append(pos, vel)
        self.counts["added"] += len(pos)
        self._update_particles()
        self.vmax, self.amax = kernels.max_norms(self.vel, self.acc) if self.present else (0.0, 0.0)

    # -- boundaries and removal --------------------------------------------------------------------
    def _enforce_boundaries(self):
        """No parcel ends a step inside the solid. The sampled signed distance gives every parcel its
        wall distance and normal (for the wall terms of eqs 11–12); parcels that may touch the solid
        (sampled distance < wall_distance + the sampling error) are queried exactly and pushed out
        along the terrain's normal (up to three times, for corners); a parcel still inside after that
        is removed (cause 'solid')."""
        n = self.present
        wall_d = np.empty(n, _F32)
        wall_n = np.empty((3, n), _F32)
        if n == 0:
            return wall_d, wall_n, np.zeros(0, np.int64)
        kernels.sample_grid(self.pos, self.sdf_grid, self.sdf_lo, self.sdf_inv_h, wall_d, wall_n)
        idx = np.flatnonzero(wall_d < self.d_min + self.sdf_error)
        np.minimum(wall_d, _F32(self.re), out=wall_d)
        for _ in range(3):
            if idx.size == 0:
                break
            d, normal = self.solid.signed_distance(self.pos[:, idx].T.astype(np.float64))
            d = np.asarray(d, np.float64)
            normal = np.ascontiguousarray(normal, np.float64)
            kernels.push_out(self.pos, self.vel, idx, d, normal, self.d_min, self.params.restitution,
                             wall_d, wall_n)
            idx = idx[d < 0.999 * self.d_min]
        stuck = np.zeros(0, np.int64)
        if idx.size:
            d, _ = self.solid.signed_distance(self.pos[:, idx].T.astype(np.float64))
            stuck = idx[np.asarray(d) < 0.0]
        return wall_d, wall_n, stuck

    def _removal_mask(self, stuck):
        """A2: parcels below the removal level join the basin; parcels outside the domain leave."""
        pos = self.pos
        keep = np.ones(self.present, bool)
        keep[stuck] = False
        self.counts["removed_solid"] += int(stuck.size)
        basin = keep & (pos[2] < self.removal_level)
        keep &= ~basin
        self.counts["removed_basin"] += int(basin.sum())
        if basin.any():
            self._record_impacts(np.flatnonzero(basin))
        outside = keep & (np.any(pos < self.domain_lo[:, None], axis=0) |
                          np.any(pos > self.domain_hi[:, None], axis=0))
        keep &= ~outside
        self.counts["removed_domain"] += int(outside.sum())
        return keep

    def _record_impacts(self, idx):
        """Parcels that reached the pool: moved back along their velocity onto the removal level."""
        pos = self.pos[:, idx].T.astype(np.float64)
        vel = self.vel[:, idx].T.astype(np.float64)
        below = self.removal_level - pos[:, 2]                      # ≥ 0
        vz = np.minimum(vel[:, 2], -1e-9)                           # they came down
        pos -= vel * (below / -vz)[:, None]
        pos[:, 2] = self.removal_level
        for key, value in (("position", pos), ("velocity", vel)):
            self.impacts[key] = np.concatenate([self.impacts[key], value.astype(_F32)])
        self.impact_total += float(idx.size * self.mass)

    # -- neighbour search --------------------------------------------------------------------------
    def _sort_by_cell(self, keep, wall_d, wall_n):
        """Cell list with cells of r_e over the particles' bounding box; particles (and every
        per-particle array) reordered by cell, removed particles dropped."""
        n_keep = int(keep.sum())
        if n_keep == 0:
            for name in ("pos", "vel", "acc"):
                setattr(self, name, np.zeros((3, 0), _F32))
            self.rho, self.cls = np.zeros(0, _F32), np.zeros(0, np.int8)
            self.ids, self.n_neighbours = np.zeros(0, np.int64), np.zeros(0, np.int32)
            self.a_drag, self.drag_rate = np.zeros((3, 0), _F32), np.zeros(0, _F32)
            return None, None, None, wall_d[:0], wall_n[:, :0]
        lo, hi = kernels.bounds(self.pos[:, keep]) if n_keep < len(keep) else kernels.bounds(self.pos)
        inv_cell = 1.0 / self.re
        self.cell_lo = lo  # corner of the cell grid (cells of size r_e)
        dims = (np.floor((hi - lo) * inv_cell).astype(np.int64) + 1)
        n_cells = int(np.prod(dims))
        if n_cells > 2**31 - 2:
            raise SimulationError(f"stream '{self.name}': the particles span {n_cells} cells of r_e = "
                                  f"{self.re:.3g} m; enlarge spacing or shrink the domain")
        keys = np.empty(len(keep), np.int32)
        kernels.cell_keys(self.pos, keep, lo, inv_cell, dims, keys)
        order = np.empty(len(keep), np.int32)
        cell_start = np.empty(n_cells + 2, np.int32)
        kernels.counting_sort(keys, n_cells, order, cell_start)
        order = order[:n_keep]
        occupied = np.flatnonzero(cell_start[1:n_cells + 1] != cell_start[:n_cells])
        self.pos, self.vel, self.acc = self.pos[:, order], self.vel[:, order], self.acc[:, order]
        self.rho, self.cls, self.ids = self.rho[order], self.cls[order], self.ids[order]
        self.n_neighbours = self.n_neighbours[order]
        return occupied, cell_start, dims, wall_d[order], wall_n[:, order]

    # -- time step ---------------------------------------------------------------------------------
    def _signal_speed(self, speed):
        """Speed that information travels at for the CFL condition [m s-1]."""
        raise NotImplementedError

    def _dt_limit(self, speed):
        limits = []
        signal = self._signal_speed(speed)
        if signal > 0:
            limits.append(self.params.cfl * self.re / signal)
        if self.drag_k > 0 and speed > 0:
            limits.append(0.5 / (self.drag_k * speed))  # explicit drag: dt k_d |u| ≤ 1/2
        return min(limits) if limits else math.inf

    def _speed_now(self):
        entry = self.params.entry_velocity if self.params.flow_rate > 0 else 0.0
        return max(self.vmax, entry)

    def stable_dt(self) -> float:
        """The stability limit at the current state [s] (inf when nothing limits it)."""
        return self._dt_limit(self._speed_now())

    headroom = 0.9  # max_dt() stays this factor below the predicted limit

    def max_dt(self):
        """The limit with |u|max grown by max(|a|max, g) over one coupling window, times ``headroom``
        (so that every substep of the window stays below the limit as the parcels accelerate)."""
        window = getattr(self.context, "window", 0.0) or 0.0
        a = max(self.amax, float(np.linalg.norm(self.gravity)))
        limit = self.headroom * self._dt_limit(self._speed_now() + a * window)
        return None if not math.isfinite(limit) else limit

    def _check_time_step(self, dt):
        limit = self.stable_dt()
        if dt > limit * (1.0 + 1e-9):
            raise SimulationError(
                f"stream '{self.name}': dt = {dt:.4g} s exceeds the stable limit {limit:.4g} s "
                f"(cfl = {self.params.cfl}, r_e = {self.re:.3g} m, |u|max = {self._speed_now():.3g} m/s); "
                "take n = ceil(window / max_dt()) substeps, or lower cfl / enlarge spacing")

    # -- outputs, state, diagnostics ---------------------------------------------------------------
    def get_outputs(self):
        iso = self.cls == ISOLATED

        def rows(a):  # (3, n) -> a fresh (n, 3)
            return readonly(np.ascontiguousarray(a.T), copy=False)

        return {
            "water_id": readonly(self.ids), "water_position": rows(self.pos),
            "water_velocity": rows(self.vel), "water_density": readonly(self.rho),
            "water_class": readonly(self.cls),
            "isolated_id": readonly(self.ids[iso], copy=False),
            "isolated_position": rows(self.pos[:, iso]),
            "isolated_velocity": rows(self.vel[:, iso]),
            "isolated_mass": readonly(np.full(int(iso.sum()), self.mass, _F32), copy=False),
            "impact_position": readonly(self.impacts["position"]),
            "impact_velocity": readonly(self.impacts["velocity"]),
            "impact_mass": readonly(np.full(len(self.impacts["position"]), self.mass, _F32), copy=False),
            **self._air_outputs(),
        }

    def _air_outputs(self):
        """curtain_drag [N m-3] and curtain_drag_rate [kg m-3 s-1]: the window's means per cell volume."""
        if not self.coupled:
            return {}
        per = 1.0 / (max(self.window_time, 1e-300) * self.air_grid.cell_volume)
        return {"curtain_drag": readonly((self.reaction * per).astype(_F32), copy=False),
                "curtain_drag_rate": readonly((self.reaction_rate * per).astype(_F32), copy=False)}

    _ARRAYS = ("pos", "vel", "acc", "rho", "cls", "ids", "n_neighbours", "a_drag", "drag_rate")

    def get_state(self):
        state = {name: getattr(self, name).copy() for name in self._ARRAYS}
        state.update(next_id=self.next_id, layers_emitted=self.layers_emitted, counts=dict(self.counts),
                     vmax=self.vmax, amax=self.amax, rng=self.context.rng.bit_generator.state,
                     impact_total=self.impact_total, window_time=self.window_time,
                     reaction=self.reaction.copy(), reaction_rate=self.reaction_rate.copy(),
                     impacts={k: v.copy() for k, v in self.impacts.items()}, air=self.air.copy())
        return state

    def set_state(self, state):
        for name in self._ARRAYS:
            setattr(self, name, np.array(state[name], copy=True))
        self.next_id = int(state["next_id"])
        self.layers_emitted = int(state["layers_emitted"])
        self.counts = dict(state["counts"])
        self.vmax, self.amax = float(state["vmax"]), float(state["amax"])
        self.context.rng.bit_generator.state = state["rng"]
        self.impact_total = float(state["impact_total"])
        self.window_time = float(state["window_time"])
        self.reaction = np.array(state["reaction"], copy=True)
        self.reaction_rate = np.array(state["reaction_rate"], copy=True)
        self.impacts = {k: np.array(v, copy=True) for k, v in state["impacts"].items()}
        self.air = np.array(state["air"], copy=True)

    @property
    def present(self) -> int:
        """Parcels in the stream now."""
        return self.pos.shape[1]

    def diagnostics(self):
        """Counts (cumulative: emitted, added, refused, removed by cause; now: present and per class),
        substeps of the last window, the density error |ρ/ρ0 − 1| of main parcels (max, mean; up to
        1 − α_sur from parcels near a surface), the largest compression ρ/ρ0 − 1 of any parcel (what
        the sound speed controls), mean neighbours, |u|max and the stable dt."""
        c = self.counts
        main = self.cls == MAIN
        err = np.abs(self.rho[main].astype(np.float64) / self.params.rest_density - 1.0)
        return {
            "emitted": float(c["emitted"]), "added": float(c["added"]), "refused": float(c["refused"]),
            "removed": float(c["removed_basin"] + c["removed_domain"] + c["removed_solid"]),
            "removed_basin": float(c["removed_basin"]), "removed_domain": float(c["removed_domain"]),
            "removed_solid": float(c["removed_solid"]),
            "present": float(self.present), "substeps": float(self.window_substeps),
            "isolated": float(np.count_nonzero(self.cls == ISOLATED)),
            "surface": float(np.count_nonzero(self.cls == SURFACE)), "main": float(main.sum()),
            "density_error_max": float(err.max()) if err.size else 0.0,
            "density_error_mean": float(err.mean()) if err.size else 0.0,
            "compression_max": float(max(self.rho.max() / self.params.rest_density - 1.0, 0.0))
            if self.present else 0.0,
            "mean_neighbours": float(self.n_neighbours.mean()) if self.present else 0.0,
            "max_speed": float(self.vmax), "stable_dt": float(self.stable_dt()),
            "parcel_mass": float(self.mass), "impact_mass_total": float(self.impact_total),
            "impacts": float(len(self.impacts["position"])),
        }


class SPHParameters(StreamParameters):
    """Weakly compressible SPH: a soft equation of state (c of the order of |u|max) by default."""

    sound_speed: float = param(30.0, units="m s-1", gt=0,
                               description="c; eq 14's gas constant is k = c² (m² s⁻²)")
    viscosity: float = param(0.5, units="m2 s-1", ge=0,
                             description="ν in eq 13 (numerical: stabilises parcels of r_e ~ 1 m)")


class SPHStream(StreamBase):
    """Weakly compressible SPH stream (eqs 8–16), parcels classified by eqs 1–3.

    Eq 14's gas constant is k = 2c² (see the module docstring: eq 12's averaged pressure halves the
    discrete gradient), so ``sound_speed`` is the true signal speed of the discrete equations."""

    impl = "sph"
    Parameters = SPHParameters

    def setup(self, context):
        # eq 14: p = k (ρ − ρ0). eq 12 averages (p_i + p_j)/2, and Σ_j m p_i/ρ_j ∇W_ij ≈ p_i ∇1 = 0, so
        # the discrete gradient is ∇p/2: the momentum equation then carries sound at sqrt(k/2). k = 2c²
        # makes c the true sound speed, and the density profile ρ − ρ0 = ρ0 g depth / c².
        # (Set before the base setup: a prefilled stream evaluates its forces there.)
        self.gas_k = 2.0 * self.params.sound_speed ** 2
        super().setup(context)

    def _accelerations(self, cells, cell_start, dims, wall_d, wall_n):
        # eq 14: pressure from density
        inv_rho = np.empty_like(self.rho)
        p_over_rho = np.empty_like(self.rho)
        kernels.pressure_terms(self.rho, self.gas_k, self.params.rest_density, inv_rho, p_over_rho)
        # eqs 12–15: pressure (averaged), viscosity, gravity, the wall's push
        accelerate = (kernels.sph_acceleration_parallel if self.present >= self.parallel_from
                      else kernels.sph_acceleration)
        accelerate(self.pos, self.vel, inv_rho, p_over_rho, cells, cell_start, dims, self.cell_lo, self.mass,
                   self.re, self.c_grad, self.params.viscosity, self.gravity, wall_d, wall_n, self.acc)

    def _signal_speed(self, speed):
        return self.params.sound_speed + speed

    def _dt_limit(self, speed):
        limit = super()._dt_limit(speed)
        if self.params.viscosity > 0:
            limit = min(limit, 0.125 * self.re ** 2 / self.params.viscosity)
        return limit

    def diagnostics(self):
        d = super().diagnostics()
        d["gas_constant"] = float(self.gas_k)
        return d


class BallisticStream(StreamBase):
    """Ballistic parcels: gravity and drag only (eqs 15–16), poly6 density for the classification."""

    impl = "ballistic"

    def _accelerations(self, cells, cell_start, dims, wall_d, wall_n):
        # eq 15: gravity (the air resistance of eq 16 is added for every stream)
        kernels.gravity_only(self.gravity, self.acc)

    def _signal_speed(self, speed):
        return speed
