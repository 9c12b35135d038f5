"""The water stream: parcels leave the lip, fall, and vanish into the basin (paper section 4.1, algorithm A).

``stream.sph`` (:class:`SPHStream`) is weakly compressible SPH exactly as the paper writes it: density by
the poly6 kernel (eqs 8, 11), pressure gradient by the spiky kernel with the averaged pressure
(eqs 9, 12), viscosity (eqs 10, 13), the equation of state p = k(ρ − ρ0) clamped at 0 (eq 14), gravity
and the air resistance of a sphere (eqs 15–16). ``stream.ballistic`` (:class:`BallisticStream`) is the
cheap option: parcels under gravity and drag only (eqs 15–16), with the same poly6 density for the
classification. Both share emission, removal, boundaries, neighbour search, density, classification
(eqs 1–3) and time integration through :class:`.base.StreamBase`.

Design choices
- float32 particle state. The parcels are tens of centimetres with r_e of order a metre in a domain of
  a few hundred metres: float32 resolves ~10⁻⁵ m there, far below anything SPH at this resolution
  resolves, while halving the memory traffic of the neighbour loops (the cost of every step). The
  state is structure-of-arrays with room for more parcels (:mod:`.store`): position, velocity,
  acceleration (3 × 12 B), density 4 B, id 8 B, class 1 B, neighbour count 4 B, drag (16 B); the step's
  work arrays (wall terms, sort buffers, 1/ρ and p) and the neighbour search's cell arrays (about
  20 B per parcel) are kept and grown, so a step allocates nothing of the size of the particle set.
- Neighbours (:mod:`.neighbours`): particles sorted by cells of r_e (a counting sort that starts from
  the previous order and moves no data while no parcel changes cell), and both pair passes (eq 11,
  then eqs 12–13) loop each parcel over its cell's block (the 27 cells around it), copied a line of
  cells at a time into a buffer of x-layers padded to whole vectors: vectorised float32 sums in a fixed
  order, the same bits for any thread count.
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
  solid.lo..hi, or a position that is not finite), 'solid' (still inside the solid after three pushes:
  never silently kept inside).
- Particle cap: at max_particles a lip layer that does not fit whole is not emitted (counted as
  'refused'; at_capacity: error stops the run instead).
- Every phase of the step is timed (``timings()``: integrate, emit, boundaries, remove, sort, search,
  density, classify, forces), for ``kegon bench stream``.
"""

from __future__ import annotations

from . import kernels
from .base import StreamBase
from .params import SPHParameters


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
        self.gas_k = 2.0 * self.params.sound_speed**2
        super().setup(context)

    def _accelerations(self, n):
        s = self.store
        # eq 14: pressure from density
        kernels.pressure_terms(s.rho, n, self.gas_k, self.params.rest_density, s.inv_rho, s.pressure)
        # eqs 12–15: pressure (averaged), viscosity, gravity, the wall's push
        kernels.sph_acceleration(
            n,
            s.pos,
            s.vel,
            s.inv_rho,
            s.pressure,
            self.search.lists(),
            self.mass,
            self.re,
            self.c_grad,
            self.params.viscosity,
            self.gravity,
            s.wall_d,
            s.wall_n,
            s.acc,
        )

    def _signal_speed(self, speed):
        return self.params.sound_speed + speed

    def _dt_limit(self, speed):
        limit = super()._dt_limit(speed)
        if self.params.viscosity > 0:
            limit = min(limit, 0.125 * self.re**2 / self.params.viscosity)
        return limit

    def diagnostics(self):
        d = super().diagnostics()
        d["gas_constant"] = float(self.gas_k)
        return d


class BallisticStream(StreamBase):
    """Ballistic parcels: gravity and drag only (eqs 15–16), poly6 density for the classification."""

    impl = "ballistic"

    def _accelerations(self, n):
        # eq 15: gravity (the air resistance of eq 16 is added for every stream)
        kernels.gravity_only(self.gravity, n, self.store.acc)

    def _signal_speed(self, speed):
        return speed
