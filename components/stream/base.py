"""The machinery both stream implementations share (:class:`StreamBase`): emission at the lip, boundaries,
removal, the neighbour search, the eq 11 density, the eqs 1–3 classification and velocity Verlet.
Subclasses provide the accelerations (``_accelerations``) and the signal speed of the CFL condition."""

from __future__ import annotations

import math

import numpy as np

from kegon.framework.core import GRAVITY, Component, Grid, PhaseTimer, ScenarioError, SimulationError

from . import emission, kernels, ports
from .neighbours import CellSearch
from .params import ISOLATED, MAIN, SURFACE, StreamParameters
from .reaction import WindowReaction
from .store import FIELDS, ParcelStore

_F32 = np.float32


def _live(name):
    return property(lambda self: self.store.live(name), doc=f"the live particles' {name} (a view)")


class StreamBase(Component):
    """Shared machinery: emission at the lip, boundaries, removal, neighbour search, eq 11 density,
    eqs 1–3 classification, velocity Verlet. Subclasses provide the accelerations."""

    kind = "stream"
    Parameters = StreamParameters
    inputs, outputs = ports.INPUTS, ports.OUTPUTS
    coupling_inputs, coupling_outputs = ports.COUPLING_INPUTS, ports.COUPLING_OUTPUTS

    pos, vel, acc, rho, cls, ids = (_live(f) for f in ("pos", "vel", "acc", "rho", "cls", "ids"))
    n_neighbours, a_drag, drag_rate = (_live(f) for f in ("n_neighbours", "a_drag", "drag_rate"))

    @classmethod
    def ports(cls, params):
        if params.air_coupling == "two-way":
            return cls.inputs + cls.coupling_inputs, cls.outputs + cls.coupling_outputs
        return tuple(cls.inputs), tuple(cls.outputs)

    @classmethod
    def check(cls, params, static_inputs):
        """The lip sheet must start inside the terrain's domain and above the removal level."""
        solid = static_inputs.get("solid")
        return [] if solid is None else emission.scene_problems(params, solid)

    # -- setup -------------------------------------------------------------------------------------
    def setup(self, context):
        super().setup(context)
        p = self.params
        self.solid = context.inputs["solid"]
        problems = type(self).check(p, {"solid": self.solid})
        if problems:
            raise ScenarioError([f"stream '{self.name}': {m}" for m in problems])
        self.domain_lo = np.asarray(self.solid.lo, np.float64)
        self.domain_hi = np.asarray(self.solid.hi, np.float64)
        self.removal_level = emission.removal_level(p, self.solid)
        self.gravity = np.asarray(GRAVITY, np.float64)
        # kernels (eqs 8–10) and the parcel: mass so that a cubic lattice of `spacing` has density ρ0
        self.re, self.c_density, self.c_grad, self.mass = emission.kernel_constants(p)
        self.parcel_volume = self.mass / p.rest_density
        diameter = p.drag_diameter or (6.0 * self.parcel_volume / math.pi) ** (1.0 / 3.0)
        # eq 15–16 with ρ_p V_p = ρ0 π D³/6: F_air/(ρ_p V_p) = −(3 ρ_a C_r / (4 ρ0 D)) |u| u
        self.drag_k = 3.0 * p.air_density * p.drag_coefficient / (4.0 * p.rest_density * diameter)
        self.drag_diameter = diameter
        self.d_min = p.wall_distance * p.spacing
        self.layer, self.layer_period = emission.lip_layer(p, self.solid.lip)
        self._setup_boundary_grid()
        self._setup_air(context.inputs.get("cloud_grid"))
        self.store = ParcelStore(0, p.max_particles)
        self.search = CellSearch(self.re, self.domain_lo)
        self.timer = PhaseTimer()
        self._reset_window()
        self.next_id = 0
        self.layers_emitted = 0
        self.counts = {
            "emitted": 0,
            "added": 0,
            "refused": 0,
            "removed_basin": 0,
            "removed_domain": 0,
            "removed_solid": 0,
        }
        self.impact_total = 0.0  # kg that reached the pool (cumulative)
        self.vmax = 0.0
        self.amax = 0.0
        self.window_substeps = 0
        self.t_start = float(context.t_start)
        if p.prefill:
            self._prefill()

    def _prefill(self):
        g = -float(self.gravity[2])
        filled = emission.prefill_layers(
            self.params, self.layer, self.layer_period, self.removal_level, g, self.params.max_particles
        )
        if filled is not None:
            self.add_particles(*filled)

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
        # beyond this sampled distance a parcel feels no wall (r_e) and needs no exact query; a float32
        # (the parcels' wall_d) rounded up, so that a parcel given it stays beyond both
        reach = max(self.re, self.d_min + self.sdf_error)
        self.wall_reach = float(np.nextafter(_F32(reach), _F32(np.inf)) if _F32(reach) < reach else _F32(reach))
        self.sdf_far = kernels.far_cells(self.sdf_grid, self.wall_reach)

    def _setup_air(self, grid):
        """The air the parcels drag (eq 16): the cloud's grid when coupled two-way, else still air."""
        self.coupled = self.params.air_coupling == "two-way"
        if self.coupled and not isinstance(grid, Grid):
            raise ScenarioError(
                f"stream '{self.name}': air_coupling 'two-way' needs the static input cloud_grid "
                f"(a core.Grid; got {type(grid).__name__}): connect a cloud component's cloud_grid"
            )
        self.air_grid = grid if self.coupled else Grid((1, 1, 1), (0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
        self.air_lo = np.asarray(self.air_grid.lo, np.float64)
        self.air_inv_h = 1.0 / np.asarray(self.air_grid.spacing, np.float64)
        self.air = np.zeros((*self.air_grid.shape, 3), _F32)  # still air until the cloud's arrives
        self.reaction = WindowReaction(tuple(self.air_grid.shape) if self.coupled else (1, 1, 1))

    def _reset_window(self):
        """Start the accumulators of a coupling window: the curtain's push on the air and the impacts."""
        self.reaction.reset()
        self.window_time = 0.0
        self.impacts = {"position": np.zeros((0, 3), _F32), "velocity": np.zeros((0, 3), _F32)}

    # -- the step (algorithm A) --------------------------------------------------------------------
    def set_inputs(self, values):
        super().set_inputs(values)
        self.window_substeps = 0  # a new coupling window begins
        self._reset_window()
        air = values.get("air_velocity")
        if self.coupled and air is not None:
            air = np.asarray(air)
            if air.ndim == 0:
                air = np.full(self.air.shape, float(air), _F32)
            if air.shape != self.air.shape:
                raise SimulationError(
                    f"stream '{self.name}': air_velocity has shape {air.shape}, expected "
                    f"{self.air.shape} (the cloud_grid's cells x 3); connect the cloud's "
                    "air_velocity"
                )
            np.copyto(self.air, air, casting="same_kind")

    def do_step(self, t, dt):
        self._check_time_step(dt)
        s, n = self.store, self.store.n
        with self.timer("integrate"):
            self._push_air(0.5 * dt)  # eq 16's reaction over the half kick ...
            kernels.kick(s.vel, s.acc, n, 0.5 * dt)  # ... velocity Verlet: u += a(t) dt/2
            kernels.drift(s.pos, s.vel, n, dt)  # x += u dt
        with self.timer("emit"):
            self._emit_at_lip(t + dt)  # A2: add water parcels at the lip
        self._update_particles()  # A2–A5: boundaries, removal, ρ, classes, a(t + dt)
        with self.timer("integrate"):
            n = s.n
            kernels.kick(s.vel, s.acc, n, 0.5 * dt)  # u += a(t + dt) dt/2
            self._push_air(0.5 * dt)
            self.vmax, self.amax = kernels.max_norms(s.vel, s.acc, n)
        self.window_substeps += 1
        self.window_time += dt

    def _push_air(self, dt):
        """The reaction of eq 16 over a half kick, onto the cells of the cloud grid."""
        s = self.store
        if self.coupled:
            self.reaction.deposit(s.pos, s.n, s.a_drag, s.drag_rate, self.mass * dt, self.air_lo, self.air_inv_h)

    def _update_particles(self):
        """A2–A5 at the new positions: the solid and the basin, the neighbours, eq 11, eqs 1–3, eqs 12–16."""
        timer = self.timer
        with timer("boundaries"):
            stuck = self._enforce_boundaries()  # the solid: wall distances, no parcel inside
        with timer("remove"):
            self._mark_removals(stuck)  # A2: the basin takes parcels, the domain ends
        with timer("sort"):
            self._sort_by_cell()  # particles by cell, removed ones dropped
        s, n = self.store, self.store.n
        with timer("search"):
            self.search.find_blocks()  # each occupied cell and its block of neighbours, for both passes
        with timer("density"):  # eq 11 (+ the wall's share of the kernel)
            self._density(work=n)
        with timer("classify"):  # A3, eqs 1–3: main, free surface, isolated
            kernels.classify(s.rho, n, self.params.rest_density, self.params.alpha_sur, self.params.alpha_iso, s.cls)
        with timer("forces"):  # A4: accelerations; eq 16 against the air
            self._accelerations(n)
            self._air_drag(n)

    def _accelerations(self, n):
        raise NotImplementedError

    def _density(self, work):
        """Eq 11 (and the neighbour counts) over the search's cells; ``work``: the parcels (threads from
        ``PARALLEL_FROM``)."""
        s = self.store
        kernels.density(
            work,
            s.pos,
            self.search.lists(),
            self.mass,
            self.re,
            self.c_density,
            self.params.rest_density,
            s.wall_d,
            s.rho,
            s.n_neighbours,
        )

    def _air_drag(self, n):
        """Eq 16 against the air for the first n parcels: added to acc, kept in a_drag with its rate."""
        s = self.store
        kernels.air_drag(
            n, s.pos, s.vel, n, self.air, self.air_lo, self.air_inv_h, self.drag_k, s.acc, s.a_drag, s.drag_rate
        )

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
                        "at_capacity: refuse-emission"
                    )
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
        self.store.append(pos, vel, self.next_id, self.gravity, self.params.rest_density)
        self.next_id += len(pos)

    def add_particles(self, positions, velocities=None):
        """Place parcels directly (initial conditions, tests): positions (n,3) [m], velocities [m s-1].
        Their densities, classes and accelerations are evaluated at once."""
        pos = np.asarray(positions, np.float64).reshape(-1, 3)
        vel = np.zeros_like(pos) if velocities is None else np.asarray(velocities, np.float64).reshape(-1, 3)
        if self.present + len(pos) > self.params.max_particles:
            raise SimulationError(
                f"stream '{self.name}': adding {len(pos)} parcels exceeds max_particles = "
                f"{self.params.max_particles}; raise max_particles"
            )
        self._append(pos, vel)
        self.counts["added"] += len(pos)
        self._update_particles()
        self.vmax, self.amax = kernels.max_norms(self.store.vel, self.store.acc, self.store.n)

    # -- boundaries and removal --------------------------------------------------------------------
    def _sdf_args(self):
        return self.sdf_grid, self.sdf_far, self.wall_reach, self.sdf_lo, self.sdf_inv_h

    def _enforce_boundaries(self):
        """No parcel ends a step inside the solid. The sampled signed distance gives every parcel its
        wall distance and normal (for the wall terms of eqs 11–12); parcels that may touch the solid
        (sampled distance < wall_distance + the sampling error) are queried exactly and pushed out
        along the terrain's normal (up to three times, for corners). Returns the parcels still inside
        after that (removed with cause 'solid')."""
        s, n = self.store, self.store.n
        kernels.wall_distance(n, s.pos, n, *self._sdf_args(), s.wall_d, s.wall_n)
        k = kernels.near_wall(s.wall_d, n, self.d_min + self.sdf_error, self.re, s.band)
        idx = s.band[:k]
        for _ in range(3):
            if idx.size == 0:
                break
            d, normal = self._exact_distance(idx)
            kernels.push_out(s.pos, s.vel, idx, d, normal, self.d_min, self.params.restitution, s.wall_d, s.wall_n)
            idx = idx[d < 0.999 * self.d_min]
        if idx.size == 0:
            return idx
        d, _ = self._exact_distance(idx)
        return idx[d < 0.0]

    def _exact_distance(self, idx):
        """The terrain's signed distance [m] and normal at the particles ``idx`` (float64)."""
        points = self.store.points[: idx.size]
        kernels.gather_points(self.store.pos, idx, idx.size, points)
        d, normal = self.solid.signed_distance(points)
        return np.asarray(d, np.float64), np.ascontiguousarray(normal, np.float64)

    def _mark_removals(self, stuck):
        """A2: parcels below the removal level join the basin (impacts); parcels outside the domain leave."""
        s, n = self.store, self.store.n
        fate = s.fate[:n]
        fate[:] = kernels.KEEP
        fate[stuck] = kernels.SOLID
        basin, domain = kernels.mark_removals(s.pos, n, self.removal_level, self.domain_lo, self.domain_hi, s.fate)
        self.counts["removed_solid"] += int(stuck.size)
        self.counts["removed_basin"] += basin
        self.counts["removed_domain"] += domain
        if basin:
            self._record_impacts(np.flatnonzero(fate == kernels.BASIN))

    def _record_impacts(self, idx):
        """Parcels that reached the pool: moved back along their velocity onto the removal level."""
        pos = self.pos[:, idx].T.astype(np.float64)
        vel = self.vel[:, idx].T.astype(np.float64)
        below = self.removal_level - pos[:, 2]  # ≥ 0
        vz = np.minimum(vel[:, 2], -1e-9)  # they came down
        pos -= vel * (below / -vz)[:, None]
        pos[:, 2] = self.removal_level
        for key, value in (("position", pos), ("velocity", vel)):
            self.impacts[key] = np.concatenate([self.impacts[key], value.astype(_F32)])
        self.impact_total += float(idx.size * self.mass)

    def _sort_by_cell(self):
        """Particles (and this step's wall terms) in cell order, removed ones dropped (module neighbours)."""
        s = self.store
        kept, moved = self.search.sort(s.pos, s.n, s.fate, self.name)
        if moved:
            s.reorder(self.search.order, kept)
        s.n = kept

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
                "take n = ceil(window / max_dt()) substeps, or lower cfl / enlarge spacing"
            )

    # -- compilation -------------------------------------------------------------------------------
    def compile(self):
        """Every kernel a step calls, on no particles but the component's own arrays (so with the real
        argument types): one build per kernel, whether the step runs it on one thread or several."""
        s, z = self.store, 0
        idx, d, normal = s.band[:0], np.zeros(0), np.zeros((0, 3))
        kernels.wall_distance(z, s.pos, z, *self._sdf_args(), s.wall_d, s.wall_n)
        kernels.reorder(z, self.search.order, z, *s.sort_buffers())
        self.search.compile(s.pos)
        self._density(z)
        self._air_drag(z)
        self._accelerations(z)
        kernels.near_wall(s.wall_d, z, 0.0, self.re, s.band)
        kernels.gather_points(s.pos, idx, z, s.points)
        kernels.push_out(s.pos, s.vel, idx, d, normal, self.d_min, self.params.restitution, s.wall_d, s.wall_n)
        kernels.mark_removals(s.pos, z, self.removal_level, self.domain_lo, self.domain_hi, s.fate)
        kernels.classify(s.rho, z, self.params.rest_density, self.params.alpha_sur, self.params.alpha_iso, s.cls)
        kernels.kick(s.vel, s.acc, z, 0.0)
        kernels.drift(s.pos, s.vel, z, 0.0)
        kernels.max_norms(s.vel, s.acc, z)
        kernels.gather_class(s.pos, s.vel, s.ids, s.cls, z, ISOLATED, *ports.class_buffers(0))
        self.reaction.compile(s.pos, s.a_drag, s.drag_rate, self.air_lo, self.air_inv_h)

    # -- outputs, state, diagnostics ---------------------------------------------------------------
    def get_outputs(self, names=None):
        return ports.values(self, names)

    def get_state(self):
        state = self.store.state()
        state.update(
            next_id=self.next_id,
            layers_emitted=self.layers_emitted,
            counts=dict(self.counts),
            vmax=self.vmax,
            amax=self.amax,
            rng=self.context.rng.bit_generator.state,
            impact_total=self.impact_total,
            window_time=self.window_time,
            **self.reaction.state(),
            impacts={k: v.copy() for k, v in self.impacts.items()},
            air=self.air.copy(),
        )
        return state

    def set_state(self, state):
        self.store.restore({name: state[name] for name in FIELDS})
        self.next_id = int(state["next_id"])
        self.layers_emitted = int(state["layers_emitted"])
        self.counts = dict(state["counts"])
        self.vmax, self.amax = float(state["vmax"]), float(state["amax"])
        self.context.rng.bit_generator.state = state["rng"]
        self.impact_total = float(state["impact_total"])
        self.window_time = float(state["window_time"])
        self.reaction.restore(state)
        self.impacts = {k: np.array(v, copy=True) for k, v in state["impacts"].items()}
        np.copyto(self.air, state["air"])

    @property
    def present(self) -> int:
        """Parcels in the stream now."""
        return self.store.n

    def timings(self) -> dict[str, float]:
        """Wall seconds spent in each phase of the step since setup (integrate, emit, boundaries, remove,
        sort, search, density, classify, forces)."""
        return dict(self.timer.seconds)

    def diagnostics(self):
        """Counts (cumulative: emitted, added, refused, removed by cause; now: present and per class),
        substeps of the last window, the density error |ρ/ρ0 − 1| of main parcels (max, mean; up to
        1 − α_sur from parcels near a surface), the largest compression ρ/ρ0 − 1 of any parcel (what
        the sound speed controls), mean neighbours, |u|max and the stable dt."""
        c = self.counts
        main = self.cls == MAIN
        err = np.abs(self.rho[main].astype(np.float64) / self.params.rest_density - 1.0)
        return {
            "emitted": float(c["emitted"]),
            "added": float(c["added"]),
            "refused": float(c["refused"]),
            "removed": float(c["removed_basin"] + c["removed_domain"] + c["removed_solid"]),
            "removed_basin": float(c["removed_basin"]),
            "removed_domain": float(c["removed_domain"]),
            "removed_solid": float(c["removed_solid"]),
            "present": float(self.present),
            "substeps": float(self.window_substeps),
            "isolated": float(np.count_nonzero(self.cls == ISOLATED)),
            "surface": float(np.count_nonzero(self.cls == SURFACE)),
            "main": float(main.sum()),
            "density_error_max": float(err.max()) if err.size else 0.0,
            "density_error_mean": float(err.mean()) if err.size else 0.0,
            "compression_max": float(max(self.rho.max() / self.params.rest_density - 1.0, 0.0))
            if self.present
            else 0.0,
            "mean_neighbours": float(self.n_neighbours.mean()) if self.present else 0.0,
            "max_speed": float(self.vmax),
            "stable_dt": float(self.stable_dt()),
            "parcel_mass": float(self.mass),
            "impact_mass_total": float(self.impact_total),
            "impacts": float(len(self.impacts["position"])),
        }
