"""Verification of the stream components (stream.sph, stream.ballistic) against analytic answers and
conservation laws, on analytic stand-in solids (components/stream/standin.py), not the terrain."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from pydantic import ValidationError

from kegon.components.stream import ISOLATED, MAIN, SURFACE, BallisticStream, SPHStream
from kegon.components.stream.standin import BoxCavity, WallAndFloor
from kegon.framework.core import Context, ScenarioError, SimulationError
from kegon.framework.testing import check_component, step_window

G = 9.81
IMPLS = [SPHStream, BallisticStream]
F32_EPS = float(np.finfo(np.float32).eps)


def make(cls, solid, window=0.01, **params):
    comp = cls(cls.Parameters(**params), "stream")
    comp.setup(Context("stream", np.random.default_rng(0), window, inputs={"solid": solid}))
    return comp


def run(comp, windows, window=0.01, t0=0.0, each=None):
    t = t0
    for k in range(windows):
        comp.set_inputs({})
        step_window(comp, t, window)
        t = t0 + (k + 1) * window
        if each is not None:
            each(comp, t)
    return t


def tall_air(**kw):
    """A wall at x < 0 and a floor at z = 0, with a large air volume above and beside them."""
    return WallAndFloor(
        height=20.0, length=400.0, width=400.0, depth=5.0, pool_level=-1e6, floor=-10.0, top=kw.get("top", 400.0)
    )


# -- free fall and drag (eqs 15–16) -------------------------------------------------------------------


@pytest.mark.parametrize("cls", IMPLS)
def test_free_fall_is_the_parabola_to_round_off(cls):
    """No drag: x(t) = x0 + u0 t + g t²/2 exactly (velocity Verlet is exact for constant acceleration);
    error ≤ 8 √n float32 ulps of the coordinate after n steps (a random walk of round-off)."""
    comp = make(cls, tall_air(), flow_rate=0.0, drag_coefficient=0.0)
    x0, u0 = np.array([50.0, 3.0, 300.0]), np.array([3.0, 1.0, 4.0])
    comp.add_particles(x0[None], u0[None])
    steps = []

    def check(c, t):
        steps.append(1)
        x = c.get_outputs()["water_position"][0].astype(np.float64)
        u = c.get_outputs()["water_velocity"][0].astype(np.float64)
        exact_x = x0 + u0 * t + 0.5 * np.array([0, 0, -G]) * t * t
        exact_u = u0 + np.array([0, 0, -G]) * t
        tol = 8 * math.sqrt(len(steps) + 1) * F32_EPS * (np.abs(exact_x) + 1.0)
        assert np.all(np.abs(x - exact_x) <= tol), (t, x - exact_x, tol)
        assert np.all(np.abs(u - exact_u) <= 8 * math.sqrt(len(steps) + 1) * F32_EPS * (np.abs(exact_u) + 1))

    run(comp, 200, each=check)
    assert comp.present == 1 and comp.get_outputs()["water_class"][0] == ISOLATED


@pytest.mark.parametrize("cls", IMPLS)
def test_drag_reaches_the_terminal_velocity_of_eq16(cls):
    """Vertical fall from rest with drag: u(t) = −v_t tanh(g t / v_t), v_t = sqrt(4 ρ_p D g / (3 ρ_a C_r))
    (eqs 15–16 for a sphere); |u − exact| ≤ 2e-3 v_t all along and |u(10 s)| = v_t within 1e-4."""
    D, rho_a, cr = 0.01, 1.2, 0.47
    comp = make(cls, tall_air(), flow_rate=0.0, drag_diameter=D, air_density=rho_a, drag_coefficient=cr)
    v_t = math.sqrt(4 * 1000.0 * D * G / (3 * rho_a * cr))
    comp.add_particles(np.array([[50.0, 0.0, 350.0]]))

    def check(c, t):
        uz = float(c.get_outputs()["water_velocity"][0, 2])
        assert abs(uz + v_t * math.tanh(G * t / v_t)) <= 2e-3 * v_t, (t, uz)

    run(comp, 1000, each=check)
    speed = float(np.linalg.norm(comp.get_outputs()["water_velocity"][0]))
    assert speed == pytest.approx(v_t, rel=1e-4)


# -- hydrostatics (eqs 11, 12, 14 with the wall terms) ------------------------------------------------


def test_resting_column_reaches_hydrostatic_balance():
    """An 8 × 8 × 20 column (s = 0.1 m, 2 m tall) released in a tank. Averaged over 1–3 s, the pressure
    gradient (the eq 14 pressure halved: eq 12's average makes the discrete gradient ∇p/2, see
    SPHStream) balances gravity: −dp/dz / (ρ g) lies in [0.97, 1.20] (the spiky gradient on a
    lattice-like packing reads gradients ≈ 5 % low, so balance needs a slightly steeper p). The
    column neither leaks (no parcel below the floor or through the side walls, none removed) nor
    explodes (top stays below its start + s; over the last second the mean speed is below 1 % of
    the free-fall speed sqrt(2 g H))."""
    s, n = 0.1, (8, 8, 20)
    solid = BoxCavity(size=(n[0] * s, n[1] * s, 2 * n[2] * s))
    comp = make(SPHStream, solid, spacing=s, flow_rate=0.0, viscosity=0.5, sound_speed=30.0)
    idx = np.stack(np.meshgrid(*(np.arange(k) for k in n), indexing="ij"), -1).reshape(-1, 3)
    comp.add_particles((idx + 0.5) * s)
    top0 = comp.pos[2].max()
    slopes, speeds = [], []

    def check(c, t):
        z = c.pos[2].astype(np.float64)
        assert z.min() >= 0.0 and c.pos[0].min() >= 0.0 and c.pos[0].max() <= n[0] * s
        assert c.pos[1].min() >= 0.0 and c.pos[1].max() <= n[1] * s
        assert z.max() <= top0 + s
        if t > 1.0:
            p = 0.5 * c.gas_k * np.maximum(c.rho - 1000.0, 0.0)
            inner = (z > 0.3) & (z < 1.5)
            slopes.append(np.polyfit(z[inner], p[inner], 1)[0] / (c.rho[inner].mean() * G))
            speeds.append(np.linalg.norm(c.vel, axis=0).mean())

    run(comp, 300, each=check)
    assert comp.present == n[0] * n[1] * n[2] and comp.counts["removed_solid"] == 0
    ratio = -float(np.mean(slopes))
    assert 0.97 <= ratio <= 1.20, ratio
    free_fall_speed = math.sqrt(2 * G * n[2] * s)
    assert float(np.mean(speeds[-100:])) < 0.01 * free_fall_speed


# -- the waterfall: emission, removal, mass budget, boundaries ----------------------------------------


@pytest.mark.parametrize("cls", IMPLS)
def test_mass_budget_and_no_parcel_inside_solid(cls):
    """A 10 m fall: at every window emitted + added − removed = present, the emitted volume equals
    flow_rate·t to within one lip layer, parcels reach the basin and are removed there, and no parcel
    ends a step inside the solid (signed distance ≥ 0)."""
    solid = WallAndFloor(height=10.0, length=30.0, width=20.0, depth=5.0, pool_level=1.0)
    comp = make(cls, solid)
    q = comp.params.flow_rate

    def check(c, t):
        d = c.diagnostics()
        assert d["emitted"] + d["added"] - d["removed"] == d["present"] == c.present
        assert abs(d["emitted"] * c.parcel_volume - q * t) <= c.layer.shape[0] * c.parcel_volume + 1e-9
        if c.present:
            dist, _ = solid.signed_distance(c.get_outputs()["water_position"].astype(np.float64))
            assert dist.min() >= 0.0

    run(comp, 200, each=check)
    d = comp.diagnostics()
    assert d["removed_basin"] > 0 and d["present"] > 0
    assert comp.get_outputs()["water_position"][:, 2].min() >= comp.removal_level


def test_stable_ids_and_isolated_group():
    """Ids are unique and follow their parcel through the sort; the isolated group is exactly the
    class-2 parcels with their positions and velocities."""
    solid = WallAndFloor(height=10.0, length=30.0, width=20.0, depth=5.0, pool_level=1.0)
    comp = make(SPHStream, solid)
    run(comp, 100)
    out = comp.get_outputs()
    ids = out["water_id"]
    assert len(np.unique(ids)) == len(ids)
    iso = out["water_class"] == ISOLATED
    assert iso.any()
    np.testing.assert_array_equal(out["isolated_id"], ids[iso])
    np.testing.assert_array_equal(out["isolated_position"], out["water_position"][iso])
    np.testing.assert_array_equal(out["isolated_velocity"], out["water_velocity"][iso])
    before = dict(zip(ids.tolist(), out["water_position"].tolist()))
    comp.set_inputs({})
    comp.do_step(1.0, 1e-9)  # a nearly zero step: parcels barely move, order may change
    after = comp.get_outputs()
    for i, p in zip(after["water_id"].tolist()[:50], after["water_position"].tolist()[:50]):
        assert np.allclose(before[i], p, atol=1e-4)


# -- classification (eqs 1–3) -------------------------------------------------------------------------


@pytest.mark.parametrize("cls", IMPLS)
def test_classification_lone_block_interior_and_skin(cls):
    """A lone parcel is isolated; in a 9³ block the interior (2+ layers in) is main and the centres of
    the faces are free surface."""
    comp = make(cls, tall_air(), flow_rate=0.0, spacing=0.5)
    s = comp.params.spacing
    idx = np.stack(np.meshgrid(*(np.arange(9),) * 3, indexing="ij"), -1).reshape(-1, 3)
    block = np.array([100.0, 0.0, 200.0]) + idx * s
    lone = np.array([[150.0, 50.0, 200.0]])
    comp.add_particles(np.concatenate([block, lone]))
    out = comp.get_outputs()
    pos, klass = out["water_position"].astype(np.float64), out["water_class"]
    rel = np.rint((pos - [100.0, 0.0, 200.0]) / s).astype(int)
    is_lone = np.all(np.abs(pos - lone) < 1e-3, axis=1)
    assert klass[is_lone].tolist() == [ISOLATED]
    inside = np.all((rel >= 2) & (rel <= 6), axis=1) & ~is_lone
    assert inside.sum() == 125 and np.all(klass[inside] == MAIN)
    face_centres = [(0, 4, 4), (8, 4, 4), (4, 0, 4), (4, 8, 4), (4, 4, 0), (4, 4, 8)]
    for f in face_centres:
        k = np.all(rel == f, axis=1) & ~is_lone
        assert klass[k].tolist() == [SURFACE], f


# -- time step, capacity, parameters ------------------------------------------------------------------


@pytest.mark.parametrize("cls", IMPLS)
def test_unstable_time_step_is_refused(cls):
    """do_step raises SimulationError above the stable limit; max_dt leaves margin for the window;
    diagnostics report the substeps the scheduler took."""
    solid = WallAndFloor(height=10.0, length=30.0, width=20.0, depth=5.0, pool_level=1.0)
    comp = make(cls, solid, window=0.05)
    run(comp, 10, window=0.05)
    limit = comp.stable_dt()
    assert comp.max_dt() <= limit
    with pytest.raises(SimulationError, match="stable limit"):
        comp.do_step(0.5, 1.01 * limit)
    comp.set_inputs({})
    expected = max(1, math.ceil(0.05 / comp.max_dt() - 1e-9))
    n = step_window(comp, 0.5, 0.05)  # takes ceil(window / max_dt) substeps, each checked
    assert comp.diagnostics()["substeps"] == n == expected


def test_sph_time_step_formula():
    """dt_max = cfl r_e / (c + |u|) and the viscous bound 0.125 r_e² / ν, whichever is smaller."""
    comp = make(SPHStream, tall_air(), flow_rate=0.0, sound_speed=20.0, viscosity=0.0, drag_coefficient=0.0)
    comp.add_particles(np.array([[50.0, 0.0, 100.0]]), np.array([[0.0, 0.0, -10.0]]))
    assert comp.stable_dt() == pytest.approx(0.4 * comp.re / (20.0 + 10.0), rel=1e-6)
    visc = make(SPHStream, tall_air(), flow_rate=0.0, viscosity=50.0)
    assert visc.stable_dt() == pytest.approx(0.125 * visc.re**2 / 50.0, rel=1e-9)


def test_particle_cap_policies():
    """At max_particles: 'refuse-emission' skips whole lip layers (counted as refused, the budget
    still holds), 'error' stops with a SimulationError naming max_particles."""
    solid = WallAndFloor(height=10.0, length=30.0, width=20.0, depth=5.0, pool_level=1.0)
    comp = make(BallisticStream, solid, max_particles=100)
    run(comp, 100)
    d = comp.diagnostics()
    assert d["present"] <= 100 and d["refused"] > 0
    assert d["emitted"] - d["removed"] == d["present"]
    strict = make(BallisticStream, solid, max_particles=100, at_capacity="error")
    with pytest.raises(SimulationError, match="max_particles"):
        run(strict, 100)


def test_scene_checks_at_setup():
    """A lip sheet outside the domain or below the removal level is a ScenarioError at setup."""
    with pytest.raises(ScenarioError, match="outside the terrain's domain"):
        make(SPHStream, WallAndFloor(height=10.0, width=20.0, top=10.5))
    with pytest.raises(ScenarioError, match="removal level"):
        make(BallisticStream, WallAndFloor(height=10.0, width=20.0), removal_level=12.0)


def test_parameter_validation():
    with pytest.raises(ValidationError, match="alpha_iso"):
        SPHStream.Parameters(alpha_sur=0.4, alpha_iso=0.45)
    with pytest.raises(ValidationError):
        SPHStream.Parameters(spacing=-1.0)
    with pytest.raises(ValidationError):
        BallisticStream.Parameters(sound_speed=10.0)  # SPH only
    with pytest.raises(ValidationError):
        SPHStream.Parameters(unknown=1)


# -- the contract ---------------------------------------------------------------------------------


@pytest.mark.parametrize("cls", IMPLS)
def test_check_component(cls):
    solid = WallAndFloor(height=10.0, length=30.0, width=20.0, depth=5.0, pool_level=1.0)
    _comp, outs = check_component(cls, params={"spacing": 0.5}, static_inputs={"solid": solid}, window=0.02, warmup=40)
    assert len(outs["water_id"]) > 0


@pytest.mark.skipif(numba.config.DISABLE_JIT, reason="JIT off: a kernel runs in one chunk, no threads")
def test_results_do_not_depend_on_the_thread_count(monkeypatch):
    """Neighbour sums are gathers in a fixed order: the threaded kernels in 1 and 2 chunks give the
    same bits."""
    from kegon.components.stream import kernels, neighbours

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 numba threads")
    solid = WallAndFloor(height=10.0, length=30.0, width=20.0, depth=5.0, pool_level=1.0)
    outs = []
    before = numba.get_num_threads()
    try:
        for threads in (1, 2):
            numba.set_num_threads(threads)
            for kernel in kernels.THREADED + neighbours.THREADED:  # threads even for this small scene
                monkeypatch.setattr(kernel, "parallel_from", 0)
            comp = make(SPHStream, solid)
            run(comp, 60)
            outs.append(comp.get_outputs())
    finally:
        numba.set_num_threads(before)
    for key in outs[0]:
        np.testing.assert_array_equal(outs[0][key], outs[1][key])


@pytest.mark.slow
def test_density_error_scales_as_one_over_c_squared():
    """Study: the resting column's compression at the bottom, ρ/ρ0 − 1 ≈ g·depth/c², quarters when c
    doubles (ratio 4 within 30 %): the density error a sound speed setting gives."""
    s, n = 0.1, (8, 8, 20)
    compression = {}
    for c in (20.0, 40.0):
        solid = BoxCavity(size=(n[0] * s, n[1] * s, 2 * n[2] * s))
        comp = make(SPHStream, solid, spacing=s, flow_rate=0.0, viscosity=0.5, sound_speed=c)
        idx = np.stack(np.meshgrid(*(np.arange(k) for k in n), indexing="ij"), -1).reshape(-1, 3)
        comp.add_particles((idx + 0.5) * s)
        samples = []

        def record(cm, t, samples=samples):
            if t > 1.0:
                z = cm.pos[2]
                samples.append(cm.rho[(z > 0.3) & (z < 0.6)].mean() / 1000.0 - 1.0)

        run(comp, 250, each=record)
        compression[c] = float(np.mean(samples))
    assert compression[20.0] / compression[40.0] == pytest.approx(4.0, rel=0.3)
    depth = n[2] * s - 0.45
    assert compression[20.0] == pytest.approx(G * depth / 20.0**2, rel=0.3)


def test_prefill_starts_in_steady_state_on_the_parabola():
    from kegon.components.stream import BallisticStream
    from kegon.components.stream.standin import WallAndFloor
    from kegon.framework.core import Context

    solid = WallAndFloor()
    comp = BallisticStream(
        BallisticStream.Parameters(prefill=True, spacing=1.0, flow_rate=8.0, lip_width=4.0, entry_velocity=2.0),
        "stream",
    )
    comp.setup(Context("stream", np.random.default_rng(0), 0.01, inputs={"solid": solid}))
    out = comp.get_outputs()
    pos, vel = np.asarray(out["water_position"], float), np.asarray(out["water_velocity"], float)
    assert len(pos) > 10 and comp.counts["added"] == len(pos)
    tau = (pos[:, 0] - pos[:, 0].min()) / 2.0 + comp.layer_period  # the youngest layer has age one period
    assert np.allclose(vel[:, 2], -9.81 * tau, atol=1e-3 * 9.81 * tau.max())
    assert (pos[:, 2] > comp.removal_level).all()


# -- what the stream hands on: impacts and the push on the air -------------------------------------------


def test_impacts_are_the_parcels_that_reached_the_pool_on_the_removal_level():
    """Every parcel removed by 'basin' in a window is an impact of that window, moved back along its
    velocity onto the removal level, with its velocity and the parcel mass; their total is the mass
    that left by 'basin'."""
    solid = WallAndFloor(height=10.0, length=30.0, width=20.0, depth=5.0, pool_level=1.0)
    comp = make(SPHStream, solid)
    total = 0
    for k in range(150):
        before = comp.diagnostics()["removed_basin"]
        comp.set_inputs({})
        step_window(comp, 0.01 * k, 0.01)
        out = comp.get_outputs()
        n = comp.diagnostics()["removed_basin"] - before
        assert len(out["impact_mass"]) == n
        total += n
        if n:
            assert np.allclose(out["impact_position"][:, 2], comp.removal_level)
            assert np.all(out["impact_velocity"][:, 2] < -10.0)  # a 9 m fall: about 13 m/s
            assert np.allclose(out["impact_mass"], comp.mass)
    assert total > 0
    assert comp.diagnostics()["impact_mass_total"] == pytest.approx(total * comp.mass, rel=1e-12)


def _coupled(cls, air, grid, **params):
    from kegon.framework.core import Grid  # noqa: F401  (grid built by the caller)

    comp = cls(cls.Parameters(flow_rate=0.0, air_coupling="two-way", drag_diameter=0.05, **params), "stream")
    comp.setup(Context("stream", np.random.default_rng(0), 0.01, inputs={"solid": tall_air(), "cloud_grid": grid}))
    return comp


@pytest.mark.parametrize("cls", IMPLS)
def test_the_air_takes_the_momentum_the_parcels_lose_to_drag(cls):
    """Parcels falling through a wind: over each window Σ m Δu − N m g T = −Σ curtain_drag V T (eq 16
    and its reaction), so water plus air gain only gravity; parcels moving with the air feel no drag."""
    from kegon.framework.core import Grid

    grid = Grid.over_box((0.0, -200.0, -10.0), (400.0, 200.0, 400.0), (8, 8, 8))
    wind = np.broadcast_to(np.array([5.0, -2.0, 1.0], np.float32), (*grid.shape, 3)).copy()
    comp = _coupled(cls, wind, grid)
    rng = np.random.default_rng(1)
    comp.add_particles(rng.uniform([100, -50, 150], [300, 50, 350], (40, 3)), rng.normal(0, 10, (40, 3)))
    for k in range(20):
        comp.set_inputs({"air_velocity": wind})
        v0 = comp.get_outputs()["water_velocity"].astype(np.float64)
        step_window(comp, 0.01 * k, 0.01)
        out = comp.get_outputs()
        assert comp.present == 40
        dp = comp.mass * (out["water_velocity"].astype(np.float64) - v0).sum(axis=0)
        gravity = 40 * comp.mass * np.array([0, 0, -G]) * 0.01
        reaction = out["curtain_drag"].astype(np.float64).sum(axis=(0, 1, 2)) * grid.cell_volume * 0.01
        # what the parcels lost to drag (their change minus gravity; the other SPH forces sum to ~0
        # between 40 parcels far apart) is what the air got, to float32 rounding
        np.testing.assert_allclose(dp - gravity, -reaction, rtol=2e-3, atol=1e-3 * np.abs(reaction).sum())
        assert np.all(out["curtain_drag_rate"] >= 0)
    still = _coupled(cls, wind, grid)
    still.add_particles(np.array([[200.0, 0.0, 300.0]]), np.array([[5.0, -2.0, 1.0]]))
    still.set_inputs({"air_velocity": wind})
    still.do_step(0.0, 1e-6)
    assert np.allclose(still.a_drag, 0.0, atol=1e-4)


def test_two_way_coupling_without_a_cloud_grid_is_a_scenario_error():
    comp = SPHStream(SPHStream.Parameters(air_coupling="two-way"), "stream")
    with pytest.raises(ScenarioError, match="cloud_grid"):
        comp.setup(Context("stream", np.random.default_rng(0), 0.01, inputs={"solid": tall_air()}))


# -- what can be known before the run; what compiles before it ------------------------------------------


def test_check_names_parameter_value_and_remedy_and_setup_raises_the_same():
    """check() finds a lip sheet outside the domain or not above the removal level, each problem a
    sentence with the parameter, its value and the remedy; setup raises exactly those as ScenarioError;
    without the terrain (or without flow) there is nothing to check."""
    poking_out = WallAndFloor(height=10.0, width=20.0, top=10.5)
    problems = SPHStream.check(SPHStream.Parameters(), {"solid": poking_out})
    assert len(problems) == 1
    assert "lip_width = 8 m" in problems[0] and "outside the terrain's domain" in problems[0]
    assert "lower lip_width or flow_rate, or enlarge the terrain's domain" in problems[0]
    low = BallisticStream.check(BallisticStream.Parameters(removal_level=12.0), {"solid": WallAndFloor(height=10.0)})
    assert len(low) == 1 and "removal_level = 12 m" in low[0] and "set removal_level below the lip" in low[0]
    assert SPHStream.check(SPHStream.Parameters(), {}) == []
    assert SPHStream.check(SPHStream.Parameters(flow_rate=0.0), {"solid": poking_out}) == []
    with pytest.raises(ScenarioError) as err:
        make(SPHStream, poking_out)
    assert err.value.problems == [f"stream 'stream': {problems[0]}"]


def test_validation_reports_the_lip_sheet_before_any_compute():
    """The scenario check (kegon validate, every load) runs the stream's check against the terrain."""
    from kegon.framework import api

    with pytest.raises(ScenarioError, match="components.stream: the lip sheet .*lip_width = 1000 m"):
        api.load(None, ["components.stream.params.lip_width=1000"])


@pytest.mark.skipif(numba.config.DISABLE_JIT, reason="JIT off: no kernel is compiled or loaded")
def test_compile_loads_every_kernel_a_step_calls():
    """After compile(), steps with few parcels and with more than PARALLEL_FROM (the threaded kernels on
    threads), near the wall and coupled to the air, load no further kernel: nothing compiles mid-run.
    compile() leaves the outputs as they were. Run in a fresh process, so that kernels which other
    tests loaded cannot hide one that compile() misses."""
    import subprocess
    import sys
    import textwrap

    script = textwrap.dedent("""
        import numpy as np
        from kegon.framework import numerics
        from kegon.framework.core import Context, Grid
        from kegon.framework.testing import loaded_kernels, step_window
        from kegon.components.stream import BallisticStream, SPHStream, kernels, neighbours
        from kegon.components.stream.standin import WallAndFloor

        for cls in (SPHStream, BallisticStream):
            solid = WallAndFloor(height=10.0, length=60.0, width=60.0, depth=5.0, pool_level=1.0)
            grid = Grid.over_box(solid.lo, solid.hi, (6, 5, 4))
            comp = cls(cls.Parameters(max_particles=40_000, air_coupling="two-way", prefill=True), "stream")
            comp.setup(Context("stream", np.random.default_rng(0), 0.01,
                               inputs={"solid": solid, "cloud_grid": grid}))
            outputs = comp.get_outputs()
            comp.compile()
            for key, value in comp.get_outputs().items():
                assert np.array_equal(value, outputs[key]), key
            before = loaded_kernels(kernels, neighbours, numerics)
            wind = np.ones((*grid.shape, 3), np.float32)
            for k in range(4):
                if k == 2:  # a block of parcels: the kernels on threads
                    idx = np.stack(np.meshgrid(*(np.arange(28),) * 3, indexing="ij"), -1).reshape(-1, 3)
                    comp.add_particles(np.array([20.0, -7.0, 0.2]) + 0.5 * idx)  # its lowest layers below the pool
                comp.set_inputs({"air_velocity": wind})
                step_window(comp, 0.01 * k, 0.01)
            assert comp.present > numerics.PARALLEL_FROM and comp.counts["removed_basin"] > 0
            after = loaded_kernels(kernels, neighbours, numerics)
            assert after == before, {k: (before.get(k), v) for k, v in after.items() if before.get(k) != v}
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]


def test_the_stand_in_terrains_declare_the_geometry_contract():
    """The stream's stand-in terrains are whole SolidGeometry objects, landmarks (floor, wall face, rock)
    included, as the terrain is: a scene may run them with any consumer of the terrain."""
    from kegon.components.stream.standin import BoxCavity, WallAndFloor
    from kegon.framework.core import SolidGeometry

    for solid in (WallAndFloor(), BoxCavity()):
        assert isinstance(solid, SolidGeometry), type(solid).__name__
        assert solid.rock is None and math.isfinite(solid.floor_level) and math.isfinite(solid.wall_face_x)


def test_the_box_cavity_distance_in_closed_form_matches_central_differences():
    """BoxCavity's closed-form distance and normal (the stream bench's tank) against the generic
    central differences of AnalyticSolid: the distance to 1e-12 m, the normal to 1e-5 away from the
    box's edges (where two walls are equally near and the gradient jumps)."""
    from kegon.components.stream.standin import AnalyticSolid, BoxCavity

    box = BoxCavity(size=(4.0, 3.0, 6.0))
    p = np.random.default_rng(3).uniform(-1.5, 7.5, (20_000, 3))  # inside the cavity and in the solid
    d, normal = box.signed_distance(p)
    d_ref, normal_ref = AnalyticSolid.signed_distance(box, p)
    np.testing.assert_allclose(d, d_ref, rtol=0, atol=1e-12)
    centre = 0.5 * box._cav_hi
    q = np.sort(np.abs(p - centre) - centre, axis=1)
    smooth = (q[:, 2] - q[:, 1] > 1e-3) | (q[:, 2] > 1e-3)
    assert smooth.mean() > 0.99 and (d < 0).any() and (d > 0).any()
    np.testing.assert_allclose(normal[smooth], normal_ref[smooth], rtol=0, atol=1e-5)
