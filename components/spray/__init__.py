"""Splashing spray (paper section 4.2): droplets shed by isolated stream particles, moved by drag.

``drag-particles`` (:class:`DragParticleSpray`) follows the paper's algorithm B2-B3:

- B2, generation: each isolated stream particle (port ``isolated_id``, a stable id) sheds
  ``droplets_per_particle`` droplets once, at its position, with its velocity plus an isotropic Gaussian
  jitter; the id is then spent and never sheds again. Diameters are fixed or log-normal.
- B3, motion: eq 17 with the drag of eq 18 against the air velocity u_a (trilinear in the cloud's
  cell-centred ``air_velocity``; zero when that port is not connected) and the buoyancy-corrected
  gravity of eq 19, integrated by an unconditionally stable semi-implicit update (see ``kernels``).
- removal after ``lifetime``, on leaving the cloud grid's box, on entering terrain (signed distance < 0),
  below the pool surface (optional), and by the particle cap; each cause is counted.
- for the cloud (section 4.3): per-voxel droplet count n(x) and the mean droplet velocity of each voxel
  on the cloud grid (nearest-cell deposit; Σ n = droplet count and Σ n·ū = Σ u).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import model_validator

from kegon.framework.core import (
    Component,
    Grid,
    Parameters,
    ScenarioError,
    SimulationError,
    geometry,
    grid_field,
    param,
    particles,
    readonly,
)

from . import kernels

_CAUSES = {kernels.DOMAIN: "domain", kernels.TERRAIN: "terrain", kernels.POOL: "pool",
           kernels.LIFETIME: "lifetime"}


class DragParticleSpray(Component):
    """Spray droplets shed by isolated stream particles, moved by quadratic drag and gravity.

    Memory per droplet of capacity: position, velocity, age, diameter (8 float64) and its cell (int64)
    = 72 B, held for 1.25 x max_particles (slack so that dropping the oldest need not move the block
    every step), plus 1 B of removal cause: about 91 B, i.e. 24 MB for 262,144. Per cloud cell: the
    deposit accumulators (int32 count + 3 float64) and a zero air field (3 float32) = 40 B, 20 MB at 80³.
    """

    kind = "spray"
    impl = "drag-particles"

    class Parameters(Parameters):
        droplets_per_particle: int = param(8, description="droplets shed by each isolated particle", ge=1,
                                           le=4096)
        jitter: float = param(1.0, units="m s-1", ge=0.0,
                              description="standard deviation of each velocity component added at shedding")
        diameter_distribution: Literal["fixed", "log-normal"] = param(
            "log-normal", description="droplet diameter D_p: all equal to `diameter`, or log-normal with "
                                      "median `diameter` and log standard deviation `diameter_sigma`")
        diameter: float = param(2e-4, units="m", ge=1e-6, le=1e-2,
                                description="droplet diameter (the median for log-normal)")
        diameter_sigma: float = param(0.5, ge=0.0, le=3.0,
                                      description="standard deviation of ln D_p (log-normal only)")
        diameter_min: float = param(1e-6, units="m", ge=1e-6, description="log-normal draws are clipped here")
        diameter_max: float = param(5e-3, units="m", le=1e-2, description="log-normal draws are clipped here")
        particle_density: float = param(1000.0, units="kg m-3", gt=0.0, description="ρ_p, water")
        air_density: float = param(1.2, units="kg m-3", gt=0.0,
                                   description="ρ_a in eqs 18-19 (uniform; the atmosphere's field is not used)")
        drag_coefficient: float = param(0.47, gt=0.0, le=10.0, description="C_r of eq 18 (0.47: a sphere)")
        gravity: float = param(9.81, units="m s-2", ge=0.0, description="|g|, acting along -z")
        lifetime: float = param(3.0, units="s", gt=0.0, description="droplets are removed at this age")
        max_particles: int = param(262_144, ge=1, le=2**26, description="droplet capacity")
        cap_policy: Literal["drop-oldest", "skip-new"] = param(
            "drop-oldest", description="when shedding would exceed max_particles: remove the oldest "
                                       "droplets to make room, or do not create the excess new ones "
                                       "(both are counted as generated and removed by 'cap')")
        terrain_test: Literal["grid", "exact"] = param(
            "grid", description="terrain hits from the solid's signed distance sampled once on the cloud "
                                "grid and interpolated trilinearly ('grid', fast), or queried at every "
                                "droplet every step ('exact')")
        remove_below_pool: bool = param(True, description="remove droplets that fall below solid.pool_level "
                                                          "(they join the pool; counted as 'pool')")
        max_step: float | None = param(None, units="s", gt=0.0,
                                       description="largest substep, for accuracy only: the update is "
                                                   "stable for any step")

        @model_validator(mode="after")
        def _check(self):
            problems = []
            if self.air_density >= self.particle_density:
                problems.append(f"air_density ({self.air_density} kg m-3) must be below particle_density "
                                f"({self.particle_density} kg m-3): droplets are heavier than air")
            if self.diameter_min > self.diameter_max:
                problems.append(f"diameter_min ({self.diameter_min} m) must not exceed diameter_max "
                                f"({self.diameter_max} m)")
            elif self.diameter_distribution == "log-normal" and not (
                    self.diameter_min <= self.diameter <= self.diameter_max):
                problems.append(f"diameter ({self.diameter} m) must lie in [diameter_min, diameter_max] = "
                                f"[{self.diameter_min}, {self.diameter_max}] m")
            if problems:
                raise ValueError("; ".join(problems))
            return self

    inputs = (
        particles("isolated_id", group="isolated", dtype="int64",
                  description="stable ids of the stream's isolated particles"),
        particles("isolated_position", "m", group="isolated", vector=True),
        particles("isolated_velocity", "m s-1", group="isolated", vector=True),
        geometry("cloud_grid", "the cloud's cell-centred core.Grid: the spray's domain and deposit grid"),
        grid_field("air_velocity", "m s-1", vector=True, lag=True, initial=0.0, required=False,
                   description="u_a of eq 18 at the cloud's cell centres (zero when not connected)"),
        geometry("solid", "terrain (core.SolidGeometry): droplets entering it are removed", required=False),
    )
    outputs = (
        grid_field("spray_count", "1", description="droplets per voxel of the cloud grid, n(x)",
                   long_name="spray droplet count per voxel"),
        grid_field("spray_velocity", "m s-1", vector=True, long_name="mean spray droplet velocity per voxel",
                   description="mean velocity of the droplets in each voxel (0 where empty)"),
        particles("droplet_position", "m", group="droplets", vector=True, dtype="float32", view="points",
                  color_by="droplet_diameter"),
        particles("droplet_velocity", "m s-1", group="droplets", vector=True, dtype="float32"),
        particles("droplet_age", "s", group="droplets", dtype="float32"),
        particles("droplet_diameter", "m", group="droplets", dtype="float32"),
    )

    # live droplets (views into the storage), oldest first
    pos = property(lambda self: self._pos[self.head:self.head + self.n], doc="positions (n, 3) [m]")
    vel = property(lambda self: self._vel[self.head:self.head + self.n], doc="velocities (n, 3) [m s-1]")
    age = property(lambda self: self._age[self.head:self.head + self.n], doc="ages (n,) [s]")
    diam = property(lambda self: self._diam[self.head:self.head + self.n], doc="diameters D_p (n,) [m]")
    cell = property(lambda self: self._cell[self.head:self.head + self.n], doc="flat cloud-grid cells (n,)")

    # -- lifecycle ---------------------------------------------------------------------------------
    def setup(self, context):
        super().setup(context)
        p = self.params
        grid = context.inputs.get("cloud_grid")
        if not isinstance(grid, Grid):
            raise ScenarioError(f"{self.name}: input 'cloud_grid' must be a core.Grid, got "
                                  f"{type(grid).__name__}; connect the cloud's cloud_grid output")
        self.grid = grid
        self.lo = np.asarray(grid.lo, float)
        self.inv_h = 1.0 / np.asarray(grid.spacing, float)
        self.rng = context.rng
        self.solid = context.inputs.get("solid")

        # eqs 17-19 divided by the droplet mass: drag rate k |w| / D_p and buoyancy-corrected gravity
        self.drag_k = 3.0 * p.air_density * p.drag_coefficient / (4.0 * p.particle_density)
        self.g_eff = np.array([0.0, 0.0, -p.gravity * (p.particle_density - p.air_density) / p.particle_density])

        # terrain: signed distance sampled once at the cloud's cell centres (terrain_test = "grid")
        self.pool_level = -math.inf
        self.sdf = np.zeros((1, 1, 1), np.float32)
        if self.solid is not None:
            if p.remove_below_pool:
                self.pool_level = float(self.solid.pool_level)
            if p.terrain_test == "grid":
                self.sdf = self._sdf_at_centres()
        # cells where the sampled distance may be negative (only there is it interpolated)
        self.sdf_cells = (kernels.terrain_cells(self.sdf) if self.sdf.shape == tuple(grid.shape)
                          else np.zeros(int(np.prod(grid.shape)), np.int8))

        # droplet storage: the live droplets are the block [head, head + n), oldest first; dropping the
        # oldest moves head, and the block is moved back to 0 only when the slack behind it is used up
        cap = p.max_particles
        room = cap + max(cap // 4, 1)
        self._pos = np.zeros((room, 3))
        self._vel = np.zeros((room, 3))
        self._age = np.zeros(room)
        self._diam = np.zeros(room)
        self._cell = np.zeros(room, np.int64)   # each droplet's grid cell (derived: not in the state)
        self.cause = np.zeros(cap, np.int8)
        self.head = 0
        self.n = 0
        self.spent = np.zeros(0, np.int64)      # sorted ids of isolated particles that have shed
        self.generated = 0
        self.removed = np.zeros(kernels.N_CAUSES, np.int64)
        self.removed_cap = 0
        self.zero_air = np.zeros((*grid.shape, 3), np.float32)
        self.air = self.zero_air
        self.pending_shed = False
        cells = int(np.prod(grid.shape))
        self._count_acc = np.zeros(cells, np.int32)       # deposit accumulators, zero between deposits
        self._momentum_acc = np.zeros((cells, 3))
        self._outputs = None

    def set_inputs(self, values):
        super().set_inputs(values)
        if "air_velocity" in values:
            self.air = self._air_field(values["air_velocity"])
        if "isolated_id" in values:
            self.pending_shed = True

    def do_step(self, t, dt):
        p = self.params
        if dt < 0:
            raise SimulationError(f"{self.name}: negative time step dt={dt} s")
        # B2: isolated particles not yet spent shed their droplets (once per window's input)
        if self.pending_shed:
            self._shed()
            self.pending_shed = False
        # B3, eq 17: drag against u_a (eq 18) and buoyancy-corrected gravity (eq 19); flag removals
        terrain_on_grid = self.solid is not None and p.terrain_test == "grid"
        lifetime = p.lifetime * (1.0 - 1e-9)  # ages are sums of steps: absorb their rounding
        kernels.advance_droplets(self.pos, self.vel, self.age, self.diam, self.n, self.air, self.sdf,
                                 self.sdf_cells, terrain_on_grid, self.lo, self.inv_h, self.drag_k, self.g_eff,
                                 float(dt), lifetime, self.pool_level, self.cell, self.cause)
        if self.solid is not None and p.terrain_test == "exact":
            self._flag_terrain_exact()
        # removal: lifetime, domain, terrain, pool (the survivors keep their order)
        self.n = kernels.compact(self.pos, self.vel, self.age, self.diam, self.cell, self.n, self.cause,
                                 self.removed)
        self._outputs = None

    def get_outputs(self):
        if self._outputs is None:
            self._outputs = self._deposit_and_publish()
        return dict(self._outputs)

    def get_state(self):
        return {"position": self.pos.copy(), "velocity": self.vel.copy(), "age": self.age.copy(),
                "diameter": self.diam.copy(), "spent": self.spent.copy(), "generated": self.generated,
                "removed": self.removed.copy(), "removed_cap": self.removed_cap,
                "rng": self.rng.bit_generator.state}

    def set_state(self, state):
        n = len(state["age"])
        if n > self.params.max_particles:
            raise SimulationError(f"{self.name}: state holds {n} droplets, more than max_particles="
                                  f"{self.params.max_particles}; raise max_particles")
        self.head, self.n = 0, n
        self._pos[:n] = state["position"]
        self._vel[:n] = state["velocity"]
        self._age[:n] = state["age"]
        self._diam[:n] = state["diameter"]
        kernels.cell_index(self.pos, n, self.lo, self.inv_h, *self.grid.shape, self.cell)
        self.spent = np.array(state["spent"], np.int64)
        self.generated = int(state["generated"])
        self.removed = np.array(state["removed"], np.int64)
        self.removed_cap = int(state["removed_cap"])
        self.rng.bit_generator.state = state["rng"]
        self._outputs = None

    def max_dt(self):
        return self.params.max_step  # None: the drag update is unconditionally stable

    def diagnostics(self):
        """Cumulative droplet budget: generated - Σ removed = present."""
        out = {"generated": float(self.generated), "present": float(self.n),
               "removed_cap": float(self.removed_cap), "spent_sources": float(self.spent.size)}
        for code, cause in _CAUSES.items():
            out[f"removed_{cause}"] = float(self.removed[code])
        return out

    # -- B2: generation ----------------------------------------------------------------------------
    def _shed(self):
        ids = np.asarray(self.input_values.get("isolated_id", np.zeros(0, np.int64)), np.int64).ravel()
        if ids.size == 0:
            return
        position = np.asarray(self.input_values["isolated_position"], float).reshape(-1, 3)
        velocity = np.asarray(self.input_values["isolated_velocity"], float).reshape(-1, 3)
        if not (len(position) == len(velocity) == len(ids)):
            raise SimulationError(f"{self.name}: isolated_id, isolated_position and isolated_velocity have "
                                  f"{len(ids)}, {len(position)}, {len(velocity)} rows; they must agree")
        # new sources: ids not spent yet, each once, in id order (independent of the stream's ordering)
        order = np.argsort(ids, kind="stable")
        sorted_ids = ids[order]
        first_of_id = np.ones(ids.size, bool)
        first_of_id[1:] = sorted_ids[1:] != sorted_ids[:-1]
        new_ids, first = sorted_ids[first_of_id], order[first_of_id]
        at = np.searchsorted(self.spent, new_ids)
        seen = at < self.spent.size
        seen[seen] = self.spent[at[seen]] == new_ids[seen]
        new_ids, first, at = new_ids[~seen], first[~seen], at[~seen]
        if new_ids.size == 0:
            return
        self.spent = np.insert(self.spent, at, new_ids)  # stays sorted

        p = self.params
        k = p.droplets_per_particle
        m = new_ids.size * k
        src = np.repeat(first, k)
        new_pos = position[src]
        new_vel = velocity[src] + p.jitter * self.rng.standard_normal((m, 3))
        new_diam = self._draw_diameters(m)
        self.generated += m
        self._insert(new_pos, new_vel, new_diam)

    def _draw_diameters(self, m):
        p = self.params
        if p.diameter_distribution == "fixed":
            return np.full(m, p.diameter)
        d = p.diameter * np.exp(p.diameter_sigma * self.rng.standard_normal(m))
        return np.clip(d, p.diameter_min, p.diameter_max)

    def _insert(self, new_pos, new_vel, new_diam):
        """Append droplets (age 0) after the live ones, applying the cap policy."""
        cap, n, m = self.params.max_particles, self.n, len(new_diam)
        excess = n + m - cap
        if excess > 0:
            self.removed_cap += excess
            if self.params.cap_policy == "skip-new":
                m -= excess
                new_pos, new_vel, new_diam = new_pos[:m], new_vel[:m], new_diam[:m]
            else:  # drop-oldest: the live block is in creation order, the oldest first
                old = min(excess, n)
                self.head += old
                n -= old
                if excess > old:  # more new droplets than the capacity: keep the last ones
                    drop = excess - old
                    new_pos, new_vel, new_diam = new_pos[drop:], new_vel[drop:], new_diam[drop:]
                    m -= drop
        self.n = n
        if self.head + n + m > len(self._age):  # no room behind the block: move it to the front
            for a in (self._pos, self._vel, self._age, self._diam, self._cell):
                a[:n] = a[self.head:self.head + n]  # numpy copies overlapping ranges correctly
            self.head = 0
        end = self.head + n
        self._pos[end:end + m] = new_pos
        self._vel[end:end + m] = new_vel
        self._age[end:end + m] = 0.0
        self._diam[end:end + m] = new_diam
        self.n = n + m

    # -- inputs and terrain ------------------------------------------------------------------------
    def _air_field(self, value):
        shape = (*self.grid.shape, 3)
        arr = np.asarray(value)
        if arr.ndim == 0:
            return self.zero_air if float(arr) == 0.0 else np.full(shape, float(arr), np.float32)
        if arr.shape != shape:
            raise SimulationError(f"{self.name}: air_velocity has shape {arr.shape}, expected {shape} (the "
                                  f"cloud_grid's cells x 3); connect the cloud's air_velocity on the same grid")
        return np.ascontiguousarray(arr, dtype=np.float32)

    def _sdf_at_centres(self):
        g = self.grid
        x, y, z = np.meshgrid(g.centers(0), g.centers(1), g.centers(2), indexing="ij")
        pts = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
        d, _ = self.solid.signed_distance(pts)
        return np.ascontiguousarray(np.asarray(d, np.float32).reshape(g.shape))

    def _flag_terrain_exact(self):
        n = self.n
        if n == 0:
            return
        d, _ = self.solid.signed_distance(self.pos)
        hit = (np.asarray(d) < 0.0) & (self.cause[:n] == kernels.KEEP)
        self.cause[:n][hit] = kernels.TERRAIN

    # -- outputs for the cloud ---------------------------------------------------------------------
    def _deposit_and_publish(self):
        n = self.n
        count = np.zeros(self.grid.shape, np.float32)
        mean_velocity = np.zeros((*self.grid.shape, 3), np.float32)
        inside = kernels.deposit(self.vel, self.cell, n, self._count_acc, self._momentum_acc, count,
                                 mean_velocity)
        if inside != n:
            raise SimulationError(f"{self.name}: {n - inside} of {n} droplets lie outside the cloud grid "
                                  f"after removal; this is a bug in the domain test")
        return {
            "spray_count": readonly(count, copy=False),
            "spray_velocity": readonly(mean_velocity, copy=False),
            "droplet_position": readonly(self.pos.astype(np.float32), copy=False),
            "droplet_velocity": readonly(self.vel.astype(np.float32), copy=False),
            "droplet_age": readonly(self.age.astype(np.float32), copy=False),
            "droplet_diameter": readonly(self.diam.astype(np.float32), copy=False),
        }
