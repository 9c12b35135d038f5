"""Splashing spray (paper section 4.2): super-droplets from the stream and the plunge pool, moved by drag.

``drag-particles`` (:class:`DragParticleSpray`) follows the paper's algorithm B2–B3 with the water's mass
and momentum kept:

- B2, generation (``sources``): each isolated stream parcel (a stable id) sheds once, and every parcel
  that reaches the pool this window (port group ``impacts``) throws up splash drops and mist. Droplets
  are super-droplets: each carries the water mass it stands for.
- B3, motion (``kernels``, ``drag``): eq 17 with eq 18's drag, its coefficient a function of the
  Reynolds number, and eq 19's buoyancy-corrected gravity, against the cloud's air (input
  ``air_velocity``, trilinear at the droplet). With ``air_coupling: two-way`` the droplets and the air
  of each voxel are advanced together (point-implicit): the air takes exactly the momentum the
  droplets lose, published as the force per volume ``spray_drag`` for the cloud.
- removal after the lifetime of the droplet's kind, on leaving the cloud grid's box, on entering
  terrain (signed distance < 0), below the pool surface (optional), and by the particle cap; each cause
  is counted, in droplets and in kg.
- for the cloud (section 4.3): eq 20's n(x) per voxel (``spray_count``: the droplets' cross-section in
  units of ``count_cross_section``, so that the cloud does not depend on how many super-droplets carry
  the water), their mean velocity and their water per voxel.
"""

from __future__ import annotations

import numpy as np

from kegon.framework.core import (
    Component,
    Grid,
    ScenarioError,
    SimulationError,
    readonly,
)
from kegon.framework.numerics import as_input, rows_with_bits

from . import kernels, ports, sources
from .drag import LAWS
from .params import SprayParameters

_CAUSES = {kernels.DOMAIN: "domain", kernels.TERRAIN: "terrain", kernels.POOL: "pool", kernels.LIFETIME: "lifetime"}
_KINDS = ports.KINDS
_ARRAYS = ("pos", "vel", "age", "diam", "mass", "kind_of")  # the live droplets (views into the storage)
_GRID_PORTS = frozenset({"spray_count", "spray_velocity", "spray_drag", "droplet_water"})  # per cloud cell


class DragParticleSpray(Component):
    """Spray super-droplets from isolated parcels and plunge-pool impacts, moved by drag against the air.

    Memory per droplet of capacity: position, velocity, age, diameter, mass (9 float64), kind (int8) and
    cell (int64) = 81 B, held for 1.25 x max_particles (slack so that dropping the oldest need not move
    the block every step), plus the step's work arrays (air velocity, rate, δ: 56 B): about 160 B, 42 MB
    for 262,144. Per cloud cell: the exchange and deposit accumulators (13 float64) and the window's δ
    (3 float64): 128 B, 65 MB at 80³.
    """

    kind = "spray"
    impl = "drag-particles"
    Parameters = SprayParameters

    inputs, outputs = ports.INPUTS, ports.OUTPUTS

    # live droplets (views into the storage), oldest first
    pos = property(lambda self: self._pos[self.head : self.head + self.n], doc="positions (n, 3) [m]")
    vel = property(lambda self: self._vel[self.head : self.head + self.n], doc="velocities (n, 3) [m s-1]")
    age = property(lambda self: self._age[self.head : self.head + self.n], doc="ages (n,) [s]")
    diam = property(lambda self: self._diam[self.head : self.head + self.n], doc="diameters D_p (n,) [m]")
    mass = property(lambda self: self._mass[self.head : self.head + self.n], doc="water per super-droplet [kg]")
    kind_of = property(lambda self: self._kind[self.head : self.head + self.n], doc="kinds (n,) int8")
    cell = property(lambda self: self._cell[self.head : self.head + self.n], doc="flat cloud-grid cells (n,)")

    # -- lifecycle ---------------------------------------------------------------------------------
    def setup(self, context):
        super().setup(context)
        p = self.params
        grid = context.inputs.get("cloud_grid")
        if not isinstance(grid, Grid):
            raise ScenarioError(
                f"{self.name}: input 'cloud_grid' must be a core.Grid, got "
                f"{type(grid).__name__}; connect the cloud's cloud_grid output"
            )
        self.grid = grid
        self.shape = np.asarray(grid.shape, np.int64)
        self.lo = np.asarray(grid.lo, float)
        self.inv_h = 1.0 / np.asarray(grid.spacing, float)
        self.rng = context.rng
        self.solid = context.inputs.get("solid")
        self.g_eff = np.array([0.0, 0.0, -p.gravity * (p.particle_density - p.air_density) / p.particle_density])
        self.law = LAWS[p.drag_law]
        self.lifetimes = np.array([p.lifetime, p.lifetime, p.mist_lifetime]) * (1.0 - 1e-9)  # absorb rounding
        self._setup_terrain()

        cap = p.max_particles
        room = cap + max(cap // 4, 1)
        self._pos, self._vel = np.zeros((room, 3)), np.zeros((room, 3))
        self._age, self._diam, self._mass = np.zeros(room), np.zeros(room), np.zeros(room)
        self._kind = np.zeros(room, np.int8)
        self._cell = np.zeros(room, np.int64)  # each droplet's grid cell (derived: not in the state)
        self.cause = np.zeros(cap, np.int8)
        self._ua, self._lam = np.zeros((cap, 3)), np.zeros(cap)
        self.head, self.n = 0, 0
        self.shed = np.zeros(1024, np.uint8)  # 1 at the id of each isolated parcel that has shed (grown)
        self.generated = np.zeros(3, np.int64)  # per kind (shed, splash, mist)
        self.generated_mass = np.zeros(3)
        self.removed = np.zeros(kernels.N_CAUSES, np.int64)
        self.removed_mass = np.zeros(kernels.N_CAUSES)
        self.removed_cap, self.removed_cap_mass = 0, 0.0
        self.splashed = 0.0  # expected splash water of the impacts so far [kg]
        cells = int(np.prod(grid.shape))
        self.m_air = np.full(cells, p.air_density * grid.cell_volume)
        self.rho_air = np.full(cells, p.air_density)
        self.zero_air = as_input(np.zeros((*grid.shape, 3)), np.float32)
        self.air = self.zero_air
        self._sums, self._dcell = np.zeros((cells, 4)), np.zeros((cells, 3))  # exchange: Σβ, Σβ(w + dt g')
        self._acc = np.zeros((cells, 5))  # deposit: cross-section, water, momentum (a row per cell)
        self._seen, self._touched = np.zeros(cells, np.int8), np.zeros(cells, np.int64)
        self.dair = np.zeros((cells, 3))  # the window's air velocity change per cell [m s-1]
        self.window_cells = np.zeros(cells, np.int8)  # the cells where dair may be nonzero
        self.window_list, self.n_window = np.zeros(cells, np.int64), 0  # those cells, listed
        self.window_time = 0.0
        self.pending = False
        self._outputs = None

    def _setup_terrain(self):
        """The terrain's signed distance sampled once at the cloud's cell centres (terrain_test 'grid')."""
        p, g = self.params, self.grid
        self.pool_level = -np.inf
        self.sdf = np.zeros((1, 1, 1), np.float32)
        if self.solid is not None:
            if p.remove_below_pool:
                self.pool_level = float(self.solid.pool_level)
            if p.terrain_test == "grid":
                x, y, z = np.meshgrid(g.centers(0), g.centers(1), g.centers(2), indexing="ij")
                d, _ = self.solid.signed_distance(np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1))
                self.sdf = np.ascontiguousarray(np.asarray(d, np.float32).reshape(g.shape))
        # cells where the sampled distance may be negative (only there is it interpolated)
        self.sdf_cells = (
            kernels.terrain_cells(self.sdf)
            if self.sdf.shape == tuple(g.shape)
            else np.zeros(int(np.prod(g.shape)), np.int8)
        )

    def set_inputs(self, values):
        super().set_inputs(values)
        if "air_velocity" in values:
            self.air = self._air_field(values["air_velocity"])
        if values.get("air_density") is not None:
            rho = np.asarray(values["air_density"], float)
            if rho.shape != tuple(self.grid.shape):
                raise SimulationError(
                    f"{self.name}: air_density has shape {rho.shape}, expected "
                    f"{tuple(self.grid.shape)} (the cloud_grid's cells)"
                )
            self.rho_air[:] = rho.ravel()  # into the component's own array: the kernels' types stay
            np.multiply(self.rho_air, self.grid.cell_volume, out=self.m_air)
        self.pending = True  # this window's isolated parcels and impacts are still to be used
        kernels.clear_window(self.n_window, self.window_list, self.n_window, self.dair, self.window_cells)
        self.n_window = 0
        self.window_time = 0.0
        self._outputs = None

    def do_step(self, t, dt):
        if dt < 0:
            raise SimulationError(f"{self.name}: negative time step dt={dt} s")
        # B2: new droplets from the isolated parcels and the impacts (once per window's input)
        if self.pending:
            self._generate()
            self.pending = False
        # B3, eqs 17-19 with the air of each voxel (point-implicit), then removals
        self._step_droplets(float(dt))
        self.window_time += dt
        self._outputs = None

    def _step_droplets(self, dt):
        """B3: drag rates against the air, the exchange with it, the move, then the removals."""
        p, n = self.params, self.n
        if n == 0:
            return
        self._rates(n, dt)
        if p.air_coupling == "two-way":
            self._exchange(n, dt, p.exchange == "point-implicit")
        self._move(n, dt, self.solid is not None and p.terrain_test == "grid")
        if self.solid is not None and p.terrain_test == "exact":
            d, _ = self.solid.signed_distance(self.pos)
            hit = (np.asarray(d) < 0.0) & (self.cause[:n] == kernels.KEEP)
            self.cause[:n][hit] = kernels.TERRAIN
        self.n = self._compact(n, self.removed, self.removed_mass)

    def _rates(self, n, dt):
        """Eqs 17–19: each droplet's air velocity u_a and relaxation rate λ (into _ua, _lam)."""
        p, ua = self.params, self._ua[:n]
        kernels.air_at_droplets(n, self.pos, self.cell, n, self.air, self.dair, self.lo, self.inv_h, ua)
        args = (self.rho_air, p.air_viscosity, p.particle_density, self.law, p.drag_coefficient, self.g_eff, dt)
        kernels.rates(n, self.vel, self.diam, self.cell, n, ua, *args, self._lam[:n])

    def _exchange(self, n, dt, implicit):
        """The droplets and the air of each voxel advanced together."""
        self.n_window = kernels.exchange(
            self.vel,
            self.mass,
            self.cell,
            n,
            self._ua[:n],
            self._lam[:n],
            self.g_eff,
            dt,
            self.m_air,
            implicit,
            self._sums,
            self._dcell,
            self.dair,
            self._seen,
            self._touched,
            self.window_cells,
            self.window_list,
            self.n_window,
        )

    def _move(self, n, dt, terrain_on_grid):
        """The droplets moved with the air's change of their voxel; aged; each removal cause marked."""
        kernels.move(
            n, self.pos, self.vel, self.age, n, self._ua[:n], self._lam[:n], self._dcell, self.cell, self.g_eff, dt
        )
        kernels.removal_causes(
            n,
            self.pos,
            self.age,
            self.kind_of,
            n,
            self.sdf,
            self.sdf_cells,
            terrain_on_grid,
            self.lo,
            self.inv_h,
            self.shape,
            self.lifetimes,
            self.pool_level,
            self.cell,
            self.cause,
        )

    def _compact(self, n, removed, removed_mass):
        """The kept droplets moved to the front, the removed counted by cause; returns how many are kept."""
        return kernels.compact(
            self.pos,
            self.vel,
            self.age,
            self.diam,
            self.mass,
            self.kind_of,
            self.cell,
            n,
            self.cause,
            removed,
            removed_mass,
        )

    def get_outputs(self, names=None):
        """The grid ports (the deposit: what the cloud reads) always; the droplets' float32 copies
        (``droplet_*``, 3–5 ms at 262,144 droplets) only when asked for (``names`` None or naming one)."""
        if self._outputs is None:
            self._outputs = self._grid_values()
        if "droplet_position" not in self._outputs and (names is None or not _GRID_PORTS.issuperset(names)):
            self._outputs.update(self._droplet_values())
        return dict(self._outputs)

    def get_state(self):
        state = {name: getattr(self, name).copy() for name in _ARRAYS}
        state.update(
            spent=np.flatnonzero(self.shed).astype(np.int64),  # the ids that have shed, ascending
            generated=self.generated.copy(),
            generated_mass=self.generated_mass.copy(),
            removed=self.removed.copy(),
            removed_mass=self.removed_mass.copy(),
            removed_cap=self.removed_cap,
            removed_cap_mass=self.removed_cap_mass,
            splashed=self.splashed,
            dair=self.dair.copy(),
            window_time=self.window_time,
            rng=self.rng.bit_generator.state,
        )
        return state

    def set_state(self, state):
        n = len(state["age"])
        if n > self.params.max_particles:
            raise SimulationError(
                f"{self.name}: state holds {n} droplets, more than max_particles="
                f"{self.params.max_particles}; raise max_particles"
            )
        self.head, self.n = 0, n
        for name in _ARRAYS:
            getattr(self, name)[...] = state[name]
        kernels.cell_index(self.pos, n, self.lo, self.inv_h, *self.grid.shape, self.cell)
        spent = np.array(state["spent"], np.int64)
        self.shed = sources.flag_room(np.zeros(0, np.uint8), spent, self.name)
        self.shed[spent] = 1
        for name in ("generated", "generated_mass", "removed", "removed_mass", "dair"):
            setattr(self, name, np.array(state[name], copy=True))
        listed = rows_with_bits(self.dair)  # the window's cells so far (−0 too), as the run had listed them
        self.window_cells = np.zeros(len(self.dair), np.int8)
        self.window_cells[listed] = 1
        self.window_list[: listed.size], self.n_window = listed, listed.size
        self.removed_cap, self.removed_cap_mass = int(state["removed_cap"]), float(state["removed_cap_mass"])
        self.splashed, self.window_time = float(state["splashed"]), float(state["window_time"])
        self.rng.bit_generator.state = state["rng"]
        self._outputs = None

    def max_dt(self):
        return self.params.max_step  # None: the update is unconditionally stable

    def compile(self):
        """Every kernel a step calls, on no droplets (n = 0) but the component's own arrays, so with the
        real argument types (one build per kernel, for one thread or several)."""
        self._rates(0, 0.0)
        self._move(0, 0.0, False)
        self._exchange(0, 0.0, True)
        kernels.clear_window(0, self.window_list, 0, self.dair, self.window_cells)  # no cells: the window stays
        self._compact(0, np.zeros_like(self.removed), np.zeros_like(self.removed_mass))
        kernels.cell_index(self.pos, 0, self.lo, self.inv_h, *self.grid.shape, self.cell)
        self._grid_values()
        self.diagnostics()

    def diagnostics(self):
        """Cumulative budgets (droplets and kg): generated − Σ removed = present; the window's momentum
        given to the air [kg m s-1]."""
        mass = float(self.mass.sum())
        out = {
            "generated": float(self.generated.sum()),
            "present": float(self.n),
            "generated_mass": float(self.generated_mass.sum()),
            "present_mass": mass,
            "removed_cap": float(self.removed_cap),
            "removed_cap_mass": float(self.removed_cap_mass),
            "spent_sources": float(np.count_nonzero(self.shed)),
            "splashed_mass": self.splashed,
        }
        for code, kind in _KINDS.items():
            out[f"generated_{kind}"] = float(self.generated[code])
            out[f"generated_{kind}_mass"] = float(self.generated_mass[code])
            out[f"present_{kind}"] = float(np.count_nonzero(self.kind_of == code))
        for code, cause in _CAUSES.items():
            out[f"removed_{cause}"] = float(self.removed[code])
            out[f"removed_{cause}_mass"] = float(self.removed_mass[code])
        impulse = kernels.window_impulse(self.dair.size, self.dair, self.m_air, self.window_cells)
        for a, axis in enumerate("xyz"):
            out[f"air_momentum_{axis}"] = float(impulse[a])
        return out

    # -- B2: generation ----------------------------------------------------------------------------
    def _generate(self):
        values = self.input_values
        batches = [self._shed()]
        if values.get("impact_mass") is not None:
            batch, water = sources.splash(
                self.params,
                self.rng,
                np.asarray(values["impact_position"]).reshape(-1, 3),
                np.asarray(values["impact_velocity"]).reshape(-1, 3),
                np.asarray(values["impact_mass"]).ravel(),
            )
            self.splashed += water
            batches.append(batch)
        self._insert(sources.Batch.concat(batches))

    def _shed(self):
        values = self.input_values
        ids = np.asarray(values.get("isolated_id", np.zeros(0, np.int64)), np.int64).ravel()
        if ids.size == 0:
            return sources.Batch.empty()
        position = np.asarray(values["isolated_position"]).reshape(-1, 3)  # cast below: the new rows only
        velocity = np.asarray(values["isolated_velocity"]).reshape(-1, 3)
        mass = values.get("isolated_mass")
        if not (len(position) == len(velocity) == len(ids)) or (mass is not None and len(mass) != len(ids)):
            raise SimulationError(
                f"{self.name}: the isolated group's arrays have {len(ids)}, {len(position)}, "
                f"{len(velocity)} rows (id, position, velocity); they must agree"
            )
        self.shed = sources.flag_room(self.shed, ids, self.name)
        new_ids, first = sources.new_sources(ids, self.shed)
        if new_ids.size == 0:
            return sources.Batch.empty()
        self.shed[new_ids] = 1
        parcel_mass = None if mass is None else np.asarray(mass, float).ravel()[first]
        new_position, new_velocity = position[first].astype(float), velocity[first].astype(float)
        return sources.shed(self.params, self.rng, new_position, new_velocity, parcel_mass)

    def _insert(self, batch):
        """Append droplets (age 0) after the live ones, applying the cap policy; droplets born outside
        the grid are removed at once (cause 'domain')."""
        if not len(batch):
            return
        np.add.at(self.generated, batch.kind, 1)
        np.add.at(self.generated_mass, batch.kind, batch.mass)
        cells = np.empty(len(batch), np.int64)
        kernels.cell_index(batch.position, len(batch), self.lo, self.inv_h, *self.grid.shape, cells)
        outside = cells < 0
        if outside.any():
            self.removed[kernels.DOMAIN] += int(outside.sum())
            self.removed_mass[kernels.DOMAIN] += float(batch.mass[outside].sum())
        keep = ~outside
        arrays = [a[keep] for a in (batch.position, batch.velocity, batch.diameter, batch.mass, batch.kind, cells)]
        cap, n, m = self.params.max_particles, self.n, len(arrays[0])
        excess = n + m - cap
        if excess > 0:
            if self.params.cap_policy == "skip-new":
                self._count_cap(arrays[3][m - excess :])
                arrays = [a[: m - excess] for a in arrays]
                m -= excess
            else:  # drop-oldest: the live block is in creation order, the oldest first
                old = min(excess, n)
                self._count_cap(self.mass[:old])
                self.head += old
                n -= old
                if excess > old:  # more new droplets than the capacity: keep the last ones
                    drop = excess - old
                    self._count_cap(arrays[3][:drop])
                    arrays = [a[drop:] for a in arrays]
                    m -= drop
        self.n = n
        storage = (self._pos, self._vel, self._age, self._diam, self._mass, self._kind, self._cell)
        if self.head + n + m > len(self._age):  # no room behind the block: move it to the front
            for a in storage:
                a[:n] = a[self.head : self.head + n]  # numpy copies overlapping ranges correctly
            self.head = 0
        end = self.head + n
        pos, vel, diam, mass, kind, cell = arrays
        for target, value in zip(storage, (pos, vel, 0.0, diam, mass, kind, cell)):
            target[end : end + m] = value
        self.n = n + m

    def _count_cap(self, masses):
        self.removed_cap += len(masses)
        self.removed_cap_mass += float(np.sum(masses))

    # -- inputs ------------------------------------------------------------------------------------
    def _air_field(self, value):
        shape = (*self.grid.shape, 3)
        arr = np.asarray(value)
        if arr.ndim == 0:
            return self.zero_air if float(arr) == 0.0 else as_input(np.full(shape, float(arr)), np.float32)
        if arr.shape != shape:
            raise SimulationError(
                f"{self.name}: air_velocity has shape {arr.shape}, expected {shape} (the "
                f"cloud_grid's cells x 3); connect the cloud's air_velocity on the same grid"
            )
        return as_input(arr, np.float32)

    # -- outputs for the cloud ---------------------------------------------------------------------
    def _grid_values(self):
        """The deposit on the cloud grid and the window's force: the grid ports."""
        p, n, shape = self.params, self.n, tuple(self.grid.shape)
        count, water = np.zeros(shape, np.float32), np.zeros(shape, np.float32)
        mean_velocity = np.zeros((*shape, 3), np.float32)
        inside = kernels.deposit(
            self.vel,
            self.diam,
            self.mass,
            self.cell,
            n,
            p.particle_density,
            1.0 / p.count_cross_section,
            self._acc,
            self._seen,
            self._touched,
            count,
            mean_velocity,
            water,
        )
        if inside != n:
            raise SimulationError(
                f"{self.name}: {n - inside} of {n} droplets lie outside the cloud grid "
                f"after removal; this is a bug in the domain test"
            )
        water /= np.float32(self.grid.cell_volume)
        # the mean force over the window: the air's momentum change m_air δ over (window · V)
        per = 1.0 / (max(self.window_time, 1e-300) * self.grid.cell_volume)
        drag = np.zeros((*shape, 3), np.float32)
        kernels.window_force(
            self.n_window, self.window_list, self.n_window, self.dair, self.m_air, per, drag.reshape(-1, 3)
        )
        return {
            "spray_count": readonly(count, copy=False),
            "spray_velocity": readonly(mean_velocity, copy=False),
            "spray_drag": readonly(drag, copy=False),
            "droplet_water": readonly(water, copy=False),
        }

    def _droplet_values(self):
        """The live droplets' ports: float32 copies of their state."""
        return {
            "droplet_position": readonly(self.pos.astype(np.float32), copy=False),
            "droplet_velocity": readonly(self.vel.astype(np.float32), copy=False),
            "droplet_age": readonly(self.age.astype(np.float32), copy=False),
            "droplet_diameter": readonly(self.diam.astype(np.float32), copy=False),
            "droplet_mass": readonly(self.mass.astype(np.float32), copy=False),
            "droplet_kind": readonly(self.kind_of.copy(), copy=False),
        }
