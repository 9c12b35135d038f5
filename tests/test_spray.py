"""Tests of spray.drag-particles: measured terminal speeds, analytic drag solutions, stability at every
size and step, momentum conservation of the two-way exchange, budgets in droplets and kg, the sources.

Inputs are fed by hand: isolated_* and impact_* arrays, a core.Grid as cloud_grid, air_velocity
arrays, and a stand-in terrain (a floor plane) written here; no other component is imported.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from pydantic import ValidationError

from kegon.components.spray import DragParticleSpray, kernels, sources
from kegon.components.spray.drag import terminal_speed
from kegon.framework import numerics
from kegon.framework.core import Context, Grid, ScenarioError, SimulationError, readonly
from kegon.framework.testing import check_component

RHO_P, RHO_A, C_R, G = 1000.0, 1.2, 0.47, 9.81
MU_20C, RHO_20C = 1.81e-5, 1.204  # air at 20 degC and 1013 hPa, the conditions of Gunn and Kinzer (1949)
BIG = Grid.over_box((-1e4, -1e4, -1e5), (1e4, 1e4, 1e3), (4, 4, 4))


class FloorPlane:
    """Stand-in terrain: solid below z = floor, pool surface at pool_level."""

    def __init__(self, lo, hi, floor, pool_level=-math.inf):
        self.lo = np.asarray(lo, float)
        self.hi = np.asarray(hi, float)
        self.lip = np.array([self.lo[0], 0.5 * (self.lo[1] + self.hi[1]), self.hi[2]])
        self.pool_level = pool_level
        self.floor = floor
        self.floor_level, self.wall_face_x, self.rock = float(floor), float(self.lo[0]), None

    def signed_distance(self, points):
        points = np.asarray(points, float)
        normal = np.zeros_like(points)
        normal[:, 2] = 1.0
        return points[:, 2] - self.floor, normal


def make(grid, solid=None, seed=0, window=0.002, **params):
    comp = DragParticleSpray(DragParticleSpray.Parameters(**params), "spray")
    inputs = {"cloud_grid": grid} if solid is None else {"cloud_grid": grid, "solid": solid}
    comp.setup(Context("spray", np.random.default_rng(seed), window, inputs=inputs))
    return comp


def isolated(ids, position, velocity, mass=None):
    ids = np.asarray(ids, np.int64)
    out = {
        "isolated_id": ids,
        "isolated_position": np.broadcast_to(np.asarray(position, float), (len(ids), 3)).copy(),
        "isolated_velocity": np.broadcast_to(np.asarray(velocity, float), (len(ids), 3)).copy(),
    }
    if mass is not None:
        out["isolated_mass"] = np.full(len(ids), float(mass))
    return out


def impacts(n, position, velocity, mass):
    return {
        "impact_position": np.broadcast_to(np.asarray(position, float), (n, 3)).copy(),
        "impact_velocity": np.broadcast_to(np.asarray(velocity, float), (n, 3)).copy(),
        "impact_mass": np.full(n, float(mass)),
    }


def uniform_air(grid, u):
    return np.broadcast_to(np.asarray(u, np.float32), (*grid.shape, 3)).copy()


def single_droplet(diameter, velocity=(0.0, 0.0, 0.0), air=None, grid=BIG, **params):
    """One real drop (no isolated_mass: a shed droplet is one drop), one-way coupled unless asked."""
    params = {"air_coupling": "one-way", **params}
    comp = make(
        grid,
        droplets_per_particle=1,
        jitter=0.0,
        diameter_distribution="fixed",
        diameter=diameter,
        lifetime=1e6,
        **params,
    )
    values = isolated([7], (0.0, 0.0, 0.0), velocity)
    if air is not None:
        values["air_velocity"] = uniform_air(grid, air)
    comp.set_inputs(values)
    return comp


def quadratic_terminal(diameter):
    """Terminal speed with a constant C_r: sqrt(4 (ρ_p − ρ_a) D g / (3 ρ_a C_r))."""
    return math.sqrt(4.0 * (RHO_P - RHO_A) * diameter * G / (3.0 * RHO_A * C_R))


def run(comp, dt, steps, t0=0.0):
    for k in range(steps):
        comp.do_step(t0 + k * dt, dt)


# -- conformance ------------------------------------------------------------------------------------
def _window_inputs(grid):
    def inputs(k, t):
        ids = np.arange(3 * k, 3 * k + 6)  # half of them were already seen: shed only once
        values = isolated(ids, (2.0, 5.0, 8.0), (3.0, 0.5, -2.0), mass=20.0)
        values["isolated_position"] = values["isolated_position"] + 0.1 * ids[:, None]
        values.update(impacts(2, (5.0, 5.0, 2.0), (0.5, 0.0, -20.0), 10.0))
        values["air_velocity"] = uniform_air(grid, (1.0 + 0.1 * k, 0.0, 0.5))
        return values

    return inputs


@pytest.mark.jit_off
@pytest.mark.parametrize("terrain_test", ["grid", "exact"])
def test_check_component_with_terrain_air_and_impacts(terrain_test):
    grid = Grid.over_box((0, 0, 0), (10, 10, 10), (5, 6, 7))
    floor = FloorPlane(grid.lo, grid.hi, floor=1.0, pool_level=0.5)
    _comp, outs = check_component(
        DragParticleSpray,
        {
            "lifetime": 0.05,
            "max_particles": 256,
            "terrain_test": terrain_test,
            "splash_droplet_mass": 0.05,
            "mist_droplet_mass": 0.01,
        },
        inputs=_window_inputs(grid),
        static_inputs={"cloud_grid": grid, "solid": floor},
        window=0.01,
    )
    assert outs["droplet_position"].shape[0] > 0
    assert set(np.unique(outs["droplet_kind"])) == {sources.SHED, sources.SPLASH, sources.MIST}
    assert np.any(outs["spray_drag"] != 0)


@pytest.mark.jit_off
def test_check_component_without_optional_inputs_and_substeps():
    grid = Grid.over_box((0, 0, 0), (10, 10, 10), (4, 4, 4))

    def inputs(k, t):
        values = isolated(np.arange(3 * k, 3 * k + 6), (5.0, 5.0, 5.0), (1.0, 0.0, 0.0))
        values["air_velocity"] = np.float64(0.0)  # the lagged port's initial value, before the cloud's first window
        return values

    comp, _outs = check_component(
        DragParticleSpray,
        {"max_step": 0.004, "cap_policy": "skip-new", "max_particles": 20},
        inputs=inputs,
        static_inputs={"cloud_grid": grid},
    )
    assert comp.diagnostics()["removed_cap"] > 0


# -- motion: measured and analytic answers --------------------------------------------------------
@pytest.mark.parametrize("diameter, measured", [(1e-4, 0.27), (2e-4, 0.72), (5e-4, 2.06), (1e-3, 4.03), (2e-3, 6.49)])
@pytest.mark.jit_off
def test_terminal_speed_within_5_percent_of_gunn_and_kinzer(diameter, measured):
    """Gunn and Kinzer (1949), still air at 20 degC and 1013 hPa: the component's droplet settles at
    the measured speed within 5 % (the Morrison drag law; drops above 2 mm flatten, not modelled)."""
    comp = single_droplet(diameter, air_density=RHO_20C, air_viscosity=MU_20C)
    run(comp, 0.01, 600)
    speed = -comp.vel[0, 2]
    assert speed == pytest.approx(measured, rel=0.05)
    assert speed == pytest.approx(terminal_speed(diameter, RHO_20C, MU_20C, RHO_P, G), rel=1e-6)


@pytest.mark.jit_off
def test_ten_micron_droplet_settles_at_stokes_speed():
    """Stokes' law v = (ρ_p − ρ_a) g D² / (18 μ): 3.0 mm/s at 10 µm; a step of 20 ms is 70 response times."""
    d = 1e-5
    comp = single_droplet(d, air_density=RHO_20C, air_viscosity=MU_20C)
    run(comp, 0.02, 50)
    stokes = (RHO_P - RHO_20C) * G * d * d / (18 * MU_20C)
    assert -comp.vel[0, 2] == pytest.approx(stokes, rel=0.01)
    assert stokes == pytest.approx(3.0e-3, rel=0.02)


@pytest.mark.jit_off
def test_constant_law_terminal_speed_is_exact():
    d = 1e-3
    comp = single_droplet(d, drag_law="constant")
    run(comp, 0.01, 2000)  # 40 response times
    assert -comp.vel[0, 2] == pytest.approx(quadratic_terminal(d), rel=1e-9)


@pytest.mark.jit_off
def test_fall_from_rest_converges_to_tanh():
    """Constant C_r, from rest: w(t) = v_t tanh(t / τ), τ = v_t / g'. At the paper's 2 ms step the error
    is below 1e-3, and it falls at least as fast as first order, nearly second (ratio per halving > 3)."""
    d = 5e-4
    v_t = quadratic_terminal(d)
    tau = v_t / (G * (RHO_P - RHO_A) / RHO_P)
    t_end = 0.4
    exact = v_t * math.tanh(t_end / tau)
    errors = []
    for dt in (0.004, 0.002, 0.001):
        comp = single_droplet(d, drag_law="constant")
        run(comp, dt, round(t_end / dt))
        errors.append(abs(-comp.vel[0, 2] - exact) / exact)
    assert errors[1] < 1e-3, errors
    assert errors[0] / errors[1] > 3.0 and errors[1] / errors[2] > 3.0, errors


@pytest.mark.jit_off
def test_turning_droplet_converges_with_the_step():
    """A droplet thrown sideways into a cross wind turns (gravity + drag): the update converges to the
    solution with a small step (1e-4 s) at least at first order (error ratio >= 1.8 per halving)."""
    wind = (0.0, 4.0, 0.0)

    def final_velocity(dt, t_end=0.2):
        comp = single_droplet(3e-4, velocity=(12.0, 0.0, 5.0), air=wind)
        run(comp, dt, round(t_end / dt))
        return comp.vel[0].copy()

    ref = final_velocity(1e-4)
    errs = [np.linalg.norm(final_velocity(dt) - ref) for dt in (0.008, 0.004, 0.002)]
    assert errs[0] / errs[1] > 1.8 and errs[1] / errs[2] > 1.8, errs
    assert errs[2] < 0.02 * np.linalg.norm(ref), errs


@pytest.mark.jit_off
@pytest.mark.parametrize("dt", [0.002, 0.05])
def test_relaxation_to_uniform_wind_matches_quadratic_drag_solution(dt):
    """Constant C_r without gravity, a droplet at rest in wind U: u(t) = U − U / (1 + t/T), T = D / (k U),
    x(t) = U t − (D / k) ln(1 + t/T), k = 3 ρ_a C_r / (4 ρ_p); the update is exact for any dt."""
    d, wind = 2e-4, 6.0
    comp = single_droplet(d, air=(wind, 0.0, 0.0), gravity=0.0, drag_law="constant")
    k = 3 * RHO_A * C_R / (4 * RHO_P)
    big_t = d / (k * wind)
    for j in range(round(0.5 / dt)):
        comp.do_step(j * dt, dt)
        t = (j + 1) * dt
        assert comp.vel[0, 0] == pytest.approx(wind - wind / (1 + t / big_t), rel=1e-10, abs=1e-12)
        assert comp.pos[0, 0] == pytest.approx(wind * t - d / k * math.log1p(t / big_t), rel=1e-10, abs=1e-12)
    assert np.all(comp.vel[0, 1:] == 0.0)


@pytest.mark.jit_off
@pytest.mark.parametrize("law", ["morrison", "constant"])
@pytest.mark.parametrize("diameter", [1e-6, 1e-5, 1e-3, 5e-3])
@pytest.mark.parametrize("dt", [1e-4, 0.02, 0.2, 2.0])
def test_stable_for_every_size_and_step(law, diameter, dt):
    """From a violent start (40 m/s into a 3 m/s wind) the relative speed never exceeds the larger of
    its start and the terminal speed by more than 0.1 %, it ends on the terminal speed, and falling
    from rest never passes it by more than 0.1 % (measured at most 0.04 %: 1 mm at 2 s steps):
    1 µm to 5 mm, 0.1 ms to 2 s (explicit Euler at 20 ms multiplies a 1 µm droplet's relative velocity
    by about -10^5)."""
    wind = np.array([3.0, -1.0, 0.0])
    v_t = terminal_speed(diameter, RHO_A, 1.81e-5, RHO_P, G, law=law)
    t_end = max(20.0 * v_t / G, 50 * dt)
    comp = single_droplet(diameter, velocity=(40.0, 0.0, -20.0), air=wind, drag_law=law)
    w_prev = np.linalg.norm([37.0, 1.0, -20.0])
    for j in range(min(round(t_end / dt), 4000)):
        comp.do_step(j * dt, dt)
        w = np.linalg.norm(comp.vel[0] - wind)
        assert np.isfinite(w) and w <= max(w_prev, v_t) * (1 + 1e-3), (j, w, w_prev, v_t)
        w_prev = w
    if round(t_end / dt) <= 4000:
        assert w_prev == pytest.approx(v_t, rel=1e-3)
    rest = single_droplet(diameter, drag_law=law)
    speeds = []
    for j in range(min(round(t_end / dt), 400)):
        rest.do_step(j * dt, dt)
        speeds.append(-rest.vel[0, 2])
    assert max(speeds) <= v_t * (1 + 1e-3), (speeds[:5], v_t)
    assert np.all(np.diff(speeds) >= -1e-3 * v_t), (speeds[:5], v_t)


@pytest.mark.jit_off
def test_zero_step_changes_nothing():
    grid = Grid.over_box((0, 0, 0), (10, 10, 10), (5, 5, 5))
    comp = make(grid, jitter=2.0)
    comp.set_inputs(
        {**isolated(np.arange(10), (5, 5, 5), (1, 2, 3), mass=10.0), "air_velocity": uniform_air(grid, (4, 0, 0))}
    )
    comp.do_step(0.0, 0.0)
    assert comp.n == 80
    pos, vel = comp.pos.copy(), comp.vel.copy()
    comp.do_step(0.0, 0.0)
    assert np.array_equal(comp.pos, pos) and np.array_equal(comp.vel, vel)
    assert not comp.dair.any()


# -- the two-way exchange -----------------------------------------------------------------------------
def _loaded_cells(water_over_air, law="morrison", seed=0, exchange="point-implicit"):
    """2000 droplets of many sizes in 8 cells, each holding 1.2 kg of air (the cells are large, so
    that nothing leaves them in a step, and their air is set to that of 1 m³), in a 3 m/s wind; the
    water in a cell is ``water_over_air`` times its air on average."""
    grid = Grid.over_box((-1e4, -1e4, -1e4), (1e4, 1e4, 1e4), (2, 2, 2))
    comp = make(
        grid,
        seed=seed,
        droplets_per_particle=50,
        jitter=8.0,
        diameter=3e-4,
        diameter_sigma=1.5,
        diameter_min=1e-6,
        diameter_max=5e-3,
        drag_law=law,
        lifetime=1e6,
        max_particles=10_000,
        exchange=exchange,
    )
    comp.m_air[:] = 1.2
    parcel_mass = water_over_air * 1.2 * 8 / (40 * comp.params.shed_mass_fraction)
    comp.set_inputs(
        {
            **isolated(np.arange(40), (0.0, 0.0, 0.0), (0.0, 0.0, -5.0), mass=parcel_mass),
            "air_velocity": uniform_air(grid, (3.0, 0.0, 0.0)),
        }
    )
    comp.do_step(0.0, 0.0)  # sheds the droplets; spread them over the 8 cells
    comp.pos[:] = np.random.default_rng(seed).uniform(-9e3, 9e3, comp.pos.shape)
    kernels.cell_index(comp.pos, comp.n, comp.lo, comp.inv_h, *grid.shape, comp.cell)
    return comp, grid


@pytest.mark.jit_off
@pytest.mark.parametrize("exchange", ["point-implicit", "explicit"])
@pytest.mark.parametrize("water_over_air", [1e-6, 1.0, 1e4])
@pytest.mark.parametrize("dt", [1e-4, 0.02, 5.0])
def test_air_plus_droplets_conserve_momentum_to_round_off(water_over_air, dt, exchange):
    """One step: Σ M (u_new − u) + Σ ρ V δ = Σ M g' dt, for droplets far lighter than the air, as heavy,
    and 10^4 times heavier, at any step; the explicit exchange conserves it too, but its air overshoots."""
    comp, grid = _loaded_cells(water_over_air, exchange=exchange)
    mass, before = comp.mass.copy(), comp.vel.copy()
    comp.do_step(0.0, dt)
    assert comp.n == len(mass)  # nothing removed in one step inside the box
    droplets = (mass[:, None] * (comp.vel - before)).sum(axis=0)
    air = (comp.dair * comp.m_air[:, None]).sum(axis=0)
    gravity = mass.sum() * comp.g_eff * dt
    scale = (mass[:, None] * np.abs(before)).sum() + np.abs(gravity).sum() + 1e-300
    np.testing.assert_allclose(droplets + air, gravity, rtol=0, atol=1e-12 * scale)
    reported = [comp.diagnostics()[f"air_momentum_{axis}"] for axis in "xyz"]  # the window's, in kg m/s
    np.testing.assert_allclose(reported, air, rtol=1e-12, atol=1e-12 * scale)
    # point-implicit, the air never overtakes the droplets: its new velocity lies within the range of
    # the air and the droplets (a 3 m/s wind, droplets up to about 40 m/s); explicit, it does once the
    # water outweighs the air (the mist responds within any step here)
    fast = np.abs(comp.dair).max() > 100.0
    assert np.all(np.isfinite(comp.dair))
    assert fast == (exchange == "explicit" and water_over_air > 1), np.abs(comp.dair).max()
    # spray_drag is that momentum per volume and time
    drag = comp.get_outputs()["spray_drag"].reshape(-1, 3).astype(float) * grid.cell_volume * dt
    np.testing.assert_allclose(drag.sum(axis=0), air, rtol=1e-5, atol=1e-6 * np.abs(air).sum())


@pytest.mark.jit_off
def test_heavy_loading_moves_the_air_with_the_droplets_and_light_loading_not():
    """20 µm droplets (response time 1.2 ms) and the air of their cell after 0.1 s (10 steps): they share one
    velocity, the mass-weighted mean of both plus what gravity gave the water, and the droplets fall
    through the air just fast enough for their drag to carry the air along, v_t m_air / (m_air + m_water).
    Water 10^4 times the air: the air moves with the water; 10^-6 times: the air keeps its 3 m/s and the
    droplets fall through it at v_t."""
    for ratio in (1e4, 1e-6):
        comp, grid = _loaded_cells(ratio)
        comp.diam[:] = 2e-5
        comp.pos[:] = -5e3  # all in cell 0
        kernels.cell_index(comp.pos, comp.n, comp.lo, comp.inv_h, *grid.shape, comp.cell)
        m_water, m_air, t = comp.mass.sum(), 1.2, 0.1
        common = ((comp.mass[:, None] * comp.vel).sum(axis=0) + m_air * np.array([3.0, 0, 0])) / (m_water + m_air)
        common += comp.g_eff * t * m_water / (m_water + m_air)
        run(comp, t / 10, 10)
        air = np.array([3.0, 0.0, 0.0]) + comp.dair[0]
        np.testing.assert_allclose(air, common, atol=0.02 * max(np.linalg.norm(common - [3, 0, 0]), 1e-3) + 1e-9)
        # the drag that accelerates the air with the water: relative speed v_t m_air / (m_air + m_water)
        v_rel = terminal_speed(2e-5, RHO_A, 1.81e-5, RHO_P, G) * m_air / (m_air + m_water)
        np.testing.assert_allclose(comp.vel - air, np.tile([0, 0, -v_rel], (comp.n, 1)), atol=0.02 * v_rel)
        if ratio < 1:
            np.testing.assert_allclose(air, [3.0, 0.0, 0.0], atol=1e-4)


@pytest.mark.jit_off
def test_droplets_at_terminal_speed_hand_their_weight_to_the_air():
    """The liquid-water loading: mist settling at its terminal speed pushes the air down with its
    weight (less the buoyancy of eq 19), spray_drag_z · V = −M g'; here in air so heavy that it does
    not move."""
    grid = Grid.over_box((0, 0, 0), (3, 3, 3), (1, 1, 1))
    comp = make(grid, droplets_per_particle=100, jitter=0.0, diameter_distribution="fixed", diameter=2e-5, lifetime=1e6)
    comp.m_air[:] = 1e12
    comp.set_inputs(isolated(np.arange(10), (1.5, 1.5, 2.9), (0.0, 0.0, 0.0), mass=0.1))
    run(comp, 0.01, 10)  # 80 response times: at the terminal speed
    comp.set_inputs({})  # a new window
    run(comp, 0.01, 1)
    drag = comp.get_outputs()["spray_drag"][0, 0, 0].astype(float) * grid.cell_volume
    np.testing.assert_allclose(drag, comp.mass.sum() * comp.g_eff, rtol=1e-6, atol=1e-12)


# -- generation --------------------------------------------------------------------------------------
@pytest.mark.jit_off
def test_each_isolated_parcel_sheds_once_with_its_velocity_and_mass_share():
    grid = Grid.over_box((0, 0, 0), (10, 10, 10), (5, 5, 5))
    comp = make(grid, droplets_per_particle=3, jitter=0.0, gravity=0.0, shed_mass_fraction=0.03)
    comp.set_inputs(isolated([5, 9], (1.0, 2.0, 3.0), (0.0, 0.0, 0.0), mass=100.0))
    comp.do_step(0.0, 0.0)
    assert comp.n == 6 and comp.mass.sum() == pytest.approx(2 * 3.0)
    comp.set_inputs(isolated([9, 5, 11], (4.0, 4.0, 4.0), (1.0, -1.0, 0.5), mass=100.0))  # 5 and 9 are spent
    comp.do_step(0.0, 0.0)
    assert comp.n == 9
    assert np.array_equal(comp.pos[6:9], np.full((3, 3), 4.0))
    assert np.array_equal(comp.vel[6:9], np.tile([1.0, -1.0, 0.5], (3, 1)))
    comp.do_step(0.0, 0.001)  # a second substep of the same window sheds nothing more
    d = comp.diagnostics()
    assert d["generated"] == 9 and d["spent_sources"] == 3 and d["generated_shed_mass"] == pytest.approx(9.0)
    state = comp.get_state()
    assert list(state["spent"]) == [5, 9, 11]  # the state lists the ids that have shed, ascending
    again = make(grid, droplets_per_particle=3, jitter=0.0, gravity=0.0, shed_mass_fraction=0.03)
    again.set_state(state)
    again.set_inputs(isolated([11, 5000, 9], (4.0, 4.0, 4.0), (0.0, 0.0, 0.0), mass=100.0))  # only 5000 is new
    again.do_step(0.0, 0.0)
    assert again.n == 12 and again.diagnostics()["spent_sources"] == 4
    for bad in (-1, 2**40):
        again.set_inputs(isolated([bad], (4.0, 4.0, 4.0), (0.0, 0.0, 0.0), mass=100.0))
        with pytest.raises(SimulationError, match=r"isolated_id holds .*must lie in \[0, 1073741824\)"):
            again.do_step(0.0, 0.0)


def test_jitter_and_log_normal_diameters_have_the_stated_statistics_and_are_seeded():
    grid = Grid.over_box((0, 0, 0), (10, 10, 10), (5, 5, 5))
    params = dict(droplets_per_particle=100, jitter=0.5, diameter=3e-4, diameter_sigma=0.4, max_particles=200_000)
    comp = make(grid, seed=3, **params)
    comp.set_inputs(isolated(np.arange(1000), (5, 5, 5), (2.0, 0.0, -1.0)))
    comp.do_step(0.0, 0.0)
    n = comp.n
    v = comp.vel
    assert np.allclose(v.mean(axis=0), [2.0, 0.0, -1.0], atol=5 * 0.5 / math.sqrt(n))
    assert np.allclose(v.std(axis=0), 0.5, rtol=0.02)
    ln_d = np.log(comp.diam)
    assert np.exp(np.median(ln_d)) == pytest.approx(3e-4, rel=0.01)
    assert ln_d.std() == pytest.approx(0.4, rel=0.02)
    # without isolated_mass each super-droplet is one real drop
    np.testing.assert_allclose(comp.mass, RHO_P * math.pi / 6 * comp.diam**3)
    again = make(grid, seed=3, **params)
    again.set_inputs(isolated(np.arange(1000), (5, 5, 5), (2.0, 0.0, -1.0)))
    again.do_step(0.0, 0.0)
    assert np.array_equal(again.diam, comp.diam) and np.array_equal(again.vel, v)


@pytest.mark.jit_off
def test_splash_throws_up_the_stated_mass_sizes_and_launch():
    """10,000 impacts at 40 m/s of 100 kg: splash water 0.05 · M · (1 − (3/40)²) in expectation, split 95/5
    into splash drops (gamma, mean 1.5 mm) and mist (log-normal, median 20 µm); launch speeds within
    [0.1, 0.5] of the impact speed, elevations within [20°, 80°], the drops from the impact point, the
    mist from where the sheet breaks up."""
    p = DragParticleSpray.Parameters(splash_droplet_mass=0.25, mist_droplet_mass=0.01)
    rng = np.random.default_rng(0)
    n, m, u = 10_000, 100.0, 40.0
    batch, expected = sources.splash(
        p, rng, np.tile([3.0, 4.0, 5.0], (n, 1)), np.tile([0.0, 0.0, -u], (n, 1)), np.full(n, m)
    )
    water = 0.05 * m * (1 - (3.0 / u) ** 2) * n
    assert expected == pytest.approx(water)
    splash, mist = batch.kind == sources.SPLASH, batch.kind == sources.MIST
    assert batch.mass[splash].sum() == pytest.approx(0.95 * water, rel=0.01)
    assert batch.mass[mist].sum() == pytest.approx(0.05 * water, rel=0.02)
    assert batch.diameter[splash].mean() == pytest.approx(1.5e-3, rel=0.02)
    assert np.exp(np.median(np.log(batch.diameter[mist]))) == pytest.approx(2e-5, rel=0.03)
    drops = batch.velocity[splash]
    speed = np.linalg.norm(drops, axis=1)
    assert speed.min() >= 0.1 * u - 1e-9 and speed.max() <= 0.5 * u + 1e-9
    elevation = np.degrees(np.arcsin(drops[:, 2] / speed))
    assert elevation.min() >= 20 - 1e-9 and elevation.max() <= 80 + 1e-9
    assert np.all(batch.position[splash] == [3.0, 4.0, 5.0])
    # the mist starts on the free-flight path of such a drop after mist_release_time, with its velocity
    t, g = p.mist_release_time, np.array([0.0, 0.0, -G])
    launch = batch.velocity[mist] - g * t
    expected = np.array([3.0, 4.0, 5.0]) + launch * t + 0.5 * g * t * t
    expected[:, 2] = np.maximum(expected[:, 2], 5.01)
    np.testing.assert_allclose(batch.position[mist], expected, rtol=1e-12, atol=1e-12)
    assert np.linalg.norm(launch, axis=1).min() >= 0.1 * u - 1e-9
    slow, _ = sources.splash(p, rng, np.zeros((100, 3)), np.tile([0.0, 0.0, -2.9], (100, 1)), np.full(100, m))
    assert len(slow) == 0  # below the threshold speed nothing splashes


# -- removal and budgets -----------------------------------------------------------------------------
def _budget_holds(d):
    causes = ("lifetime", "domain", "terrain", "pool", "cap")
    removed = sum(d[f"removed_{c}"] for c in causes)
    removed_mass = sum(d[f"removed_{c}_mass"] for c in causes)
    return d["generated"] - removed == d["present"] and d["generated_mass"] - removed_mass == pytest.approx(
        d["present_mass"], rel=1e-9, abs=1e-9
    )


@pytest.mark.jit_off
def test_budget_in_droplets_and_kg_with_every_removal_cause():
    grid = Grid.over_box((0, 0, 0), (20, 20, 20), (8, 8, 8))
    floor = FloorPlane(grid.lo, grid.hi, floor=2.0, pool_level=2.5)
    comp = make(
        grid,
        floor,
        droplets_per_particle=4,
        jitter=3.0,
        lifetime=0.3,
        mist_lifetime=0.5,
        max_particles=900,
        diameter_distribution="fixed",
        diameter=5e-3,
        splash_droplet_mass=2.0,
        mist_droplet_mass=0.5,
    )
    for k in range(100):  # 1 s: twice the longest lifetime
        # sources: sideways fast ones (leave the domain), slow ones high up (live out their lifetime),
        # ones fired downwards near the floor (hit the terrain), impacts on the pool that splash;
        # one burst window overflows the cap
        burst = 150 if k == 60 else 0
        ids = np.arange(1000 * k, 1000 * k + 6 + burst)
        values = isolated(ids, (10.0, 10.0, 15.0), (0.0, 0.0, 0.0), mass=50.0)
        values["isolated_velocity"][:2] = (80.0, 0.0, 0.0)
        values["isolated_position"][4:6] = (10.0, 10.0, 2.6)
        values["isolated_velocity"][4:6] = (0.0, 0.0, -20.0)
        values.update(impacts(3, (10.0, 10.0, 2.5), (0.0, 0.0, -30.0), 100.0))
        comp.set_inputs(values)
        comp.do_step(0.01 * k, 0.01)
        d = comp.diagnostics()
        assert _budget_holds(d), d
    for cause in ("lifetime", "domain", "pool", "cap"):
        assert d[f"removed_{cause}"] > 0, (cause, d)
    assert d["generated_splash"] > 0 and d["generated_mist"] > 0
    # survivors are inside the box, above the pool, younger than their lifetime
    assert np.all(comp.age < 0.5) and np.all(comp.pos[:, 2] >= 2.5)


@pytest.mark.jit_off
def test_terrain_hits_are_counted():
    grid = Grid.over_box((0, 0, 0), (10, 10, 10), (5, 5, 5))
    comp = make(grid, FloorPlane(grid.lo, grid.hi, floor=0.7), droplets_per_particle=1, jitter=0.0)
    comp.set_inputs(isolated([1], (5.0, 5.0, 1.0), (0.0, 0.0, -10.0)))
    run(comp, 0.002, 100)
    assert comp.n == 0 and comp.diagnostics()["removed_terrain"] == 1


@pytest.mark.jit_off
@pytest.mark.parametrize("kind_lifetime", [("lifetime", 0.1, sources.SHED), ("mist_lifetime", 0.1, sources.MIST)])
def test_lifetime_removal_happens_in_the_step_the_age_reaches_it(kind_lifetime):
    name, lifetime, kind = kind_lifetime
    grid = Grid.over_box((-100, -100, -100), (100, 100, 100), (2, 2, 2))
    other = "mist_lifetime" if name == "lifetime" else "lifetime"
    comp = make(
        grid,
        gravity=0.0,
        mist_droplet_mass=1.0,
        splash_mass_fraction=1.0,
        mist_mass_fraction=1.0,
        **{name: lifetime, other: 100.0},
    )
    if kind == sources.SHED:
        comp.set_inputs(isolated([1], (0, 0, 0), (0, 0, 0)))
    else:
        comp.set_inputs(impacts(1, (0, 0, 0), (0, 0, -10.0), 8.0))
    run(comp, 0.01, 9)
    assert comp.n == 8 and np.all(comp.kind_of == kind)
    comp.do_step(0.09, 0.01)
    assert comp.n == 0 and comp.diagnostics()["removed_lifetime"] == 8


@pytest.mark.jit_off
@pytest.mark.parametrize("policy", ["drop-oldest", "skip-new"])
def test_cap_policies(policy):
    grid = Grid.over_box((0, 0, 0), (10, 10, 10), (2, 2, 2))
    comp = make(grid, droplets_per_particle=2, max_particles=5, cap_policy=policy, gravity=0.0, jitter=0.0)
    comp.set_inputs(isolated([1, 2], (5, 5, 5), (0, 0, 0)))
    comp.do_step(0.0, 0.01)
    comp.set_inputs(isolated([3, 4], (5, 5, 5), (0, 0, 0)))
    comp.do_step(0.01, 0.01)
    d = comp.diagnostics()
    assert comp.n == 5 and d["removed_cap"] == 3 and _budget_holds(d)
    expected = [0.01, 0.01, 0.01, 0.01, 0.02] if policy == "drop-oldest" else [0.01, 0.02, 0.02, 0.02, 0.02]
    assert np.allclose(np.sort(comp.age), expected)


# -- outputs for the cloud -------------------------------------------------------------------------
@pytest.mark.jit_off
def test_deposit_conserves_cross_section_water_and_momentum():
    rng = np.random.default_rng(1)
    grid = Grid.over_box((-3, 0, 1), (5, 4, 9), (8, 5, 7))
    n = 5000
    pos = rng.uniform(grid.lo, grid.hi, (n, 3))
    vel = rng.normal(0.0, 5.0, (n, 3))
    diam = rng.uniform(1e-5, 1e-3, n)
    mass = rng.uniform(0.01, 1.0, n)
    cells = int(np.prod(grid.shape))
    acc = np.zeros((cells, 5))
    seen, touched = np.zeros(cells, np.int8), np.zeros(cells, np.int64)
    count, water = np.zeros(grid.shape, np.float32), np.zeros(grid.shape, np.float32)
    mean = np.zeros((*grid.shape, 3), np.float32)
    cell = np.zeros(n, np.int64)
    kernels.cell_index(pos, n, np.asarray(grid.lo), 1 / np.asarray(grid.spacing), *grid.shape, cell)
    unit = 0.25
    inside = kernels.deposit(vel, diam, mass, cell, n, RHO_P, 1 / unit, acc, seen, touched, count, mean, water)
    assert inside == n
    cross = 1.5 * mass / (RHO_P * diam)  # Σ over real drops of π D² / 4
    assert count.sum() == pytest.approx(cross.sum() / unit, rel=1e-5)
    assert water.sum() == pytest.approx(mass.sum(), rel=1e-5)
    got = (water[..., None].astype(float) * mean).sum(axis=(0, 1, 2))
    np.testing.assert_allclose(
        got, (mass[:, None] * vel).sum(axis=0), rtol=0, atol=1e-5 * (mass[:, None] * np.abs(vel)).sum()
    )
    assert not acc.any() and not seen.any()  # the accumulators are zero again
    assert np.all(mean[count == 0] == 0.0)


@pytest.mark.jit_off
def test_spray_count_does_not_depend_on_how_many_super_droplets_carry_the_mist():
    """The same mist water in 8x more, 8x lighter super-droplets gives the same eq 20 count per voxel
    (in expectation: the Monte Carlo spread shrinks as 1/sqrt(count))."""
    grid = Grid.over_box((0, 0, 0), (40, 40, 40), (2, 2, 2))
    totals = []
    for nominal in (0.08, 0.01):
        comp = make(
            grid, mist_droplet_mass=nominal, splash_mass_fraction=1.0, mist_mass_fraction=1.0, mist_diameter_sigma=0.3
        )
        comp.set_inputs(impacts(200, (20.0, 20.0, 1.0), (0.0, 0.0, -20.0), 1.0))
        comp.do_step(0.0, 0.0)
        totals.append(comp.get_outputs()["spray_count"].sum())
    assert totals[1] == pytest.approx(totals[0], rel=0.1)


@pytest.mark.jit_off
def test_sampling_is_exact_for_linear_fields():
    grid = Grid.over_box((0, 0, 0), (4, 6, 8), (4, 6, 8))
    x, y, z = np.meshgrid(grid.centers(0), grid.centers(1), grid.centers(2), indexing="ij")
    field = np.stack([1 + 2 * x, 3 * y - z, 0.5 * x + y + z], axis=-1).astype(np.float32)
    pts = np.random.default_rng(0).uniform([0.5, 0.5, 0.5], [3.5, 5.5, 7.5], (200, 3))  # between the outer centres
    got = kernels.sample_velocity(field, pts, np.zeros(3), np.ones(3))
    want = np.stack([1 + 2 * pts[:, 0], 3 * pts[:, 1] - pts[:, 2], 0.5 * pts[:, 0] + pts[:, 1] + pts[:, 2]], 1)
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5)


@pytest.mark.jit_off
def test_terrain_cells_flag_every_cell_where_the_interpolated_distance_is_negative():
    from numba import njit

    from kegon.framework.numerics import sample_scalar

    @njit
    def sample_all(field, pts):
        out = np.empty(pts.shape[0])
        for i in range(pts.shape[0]):
            out[i] = sample_scalar(field, pts[i, 0], pts[i, 1], pts[i, 2], np.zeros(3), np.ones(3), False)
        return out

    rng = np.random.default_rng(3)
    shape = (7, 6, 5)
    sdf = (rng.normal(0.0, 1.0, shape) + 1.5).astype(np.float32)  # mostly positive, a few pockets
    flags = kernels.terrain_cells(sdf)
    assert 0 < flags.sum() < flags.size
    pts = rng.uniform(0.0, 1.0, (20_000 if numba.config.DISABLE_JIT else 200_000, 3)) * shape  # plain Python: fewer
    d = sample_all(sdf, pts)
    cell = np.zeros(len(pts), np.int64)
    kernels.cell_index(pts, len(pts), np.zeros(3), np.ones(3), *shape, cell)
    assert (d < 0).sum() > 100
    assert np.all(flags[cell[d < 0]] == 1)


@pytest.mark.jit_off
def test_outputs_right_after_set_state_match_the_original():
    grid = Grid.over_box((0, 0, 0), (10, 10, 10), (5, 5, 5))
    a = make(grid, seed=1)
    a.set_inputs(
        {**isolated(np.arange(50), (5, 5, 5), (3, 0, 1), mass=10.0), "air_velocity": uniform_air(grid, (1, 1, 0))}
    )
    run(a, 0.01, 5)
    b = make(grid, seed=2)
    b.set_state(a.get_state())
    for key, value in a.get_outputs().items():
        assert np.array_equal(value, b.get_outputs()[key]), key


@pytest.mark.skipif(numba.config.DISABLE_JIT, reason="JIT off: a kernel runs in one chunk, no threads")
def test_motion_is_bit_identical_for_any_thread_count():
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 numba threads")
    grid = Grid.over_box((0, 0, 0), (10, 10, 10), (6, 6, 6))
    air = np.random.default_rng(2).normal(0, 3, (*grid.shape, 3)).astype(np.float32)
    results = []
    for threads in (1, 2):
        numba.set_num_threads(threads)
        try:
            comp = make(grid, seed=5, droplets_per_particle=64)  # 12,800 droplets: the kernels on threads
            comp.set_inputs({**isolated(np.arange(200), (5, 5, 5), (2, 1, 0), mass=30.0), "air_velocity": air})
            run(comp, 0.01, 10)
            results.append(comp.get_outputs())
        finally:
            numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    for key in results[0]:
        assert np.array_equal(results[0][key], results[1][key]), key


@pytest.mark.skipif(numba.config.DISABLE_JIT, reason="JIT off: a kernel runs in one chunk, no threads")
def test_one_chunk_and_threads_agree_bit_for_bit():
    grid = Grid.over_box((0, 0, 0), (10, 10, 10), (6, 6, 6))
    rng = np.random.default_rng(4)
    air = rng.normal(0, 3, (*grid.shape, 3)).astype(np.float32)
    sdf = rng.normal(1, 1, grid.shape).astype(np.float32)
    n, cells = 3000, 216
    lo, inv_h, shape = np.zeros(3), np.ones(3) * 0.6, np.array(grid.shape)
    pos0, vel0 = rng.uniform(0, 10, (n, 3)), rng.normal(0, 5, (n, 3))
    diam, kind = rng.uniform(1e-6, 1e-3, n), rng.integers(0, 3, n).astype(np.int8)
    delta0 = rng.normal(0, 1, (cells, 3))
    out = []
    if numba.get_num_threads() < 2:
        pytest.skip("needs 2 numba threads")
    for work in (0, numerics.PARALLEL_FROM):  # one chunk, then one chunk per thread
        pos, vel, age = pos0.copy(), vel0.copy(), np.full(n, 0.3)
        cell = np.zeros(n, np.int64)
        kernels.cell_index(pos, n, lo, inv_h, *shape, cell)
        ua, lam, delta = np.zeros((n, 3)), np.zeros(n), delta0.copy()  # the air's change per cell
        kernels.air_at_droplets(work, pos, cell, n, air, np.zeros((cells, 3)), lo, inv_h, ua)
        drag = (np.full(cells, 1.2), 1.8e-5, 1000.0, 0, 0.47, np.array([0, 0, -9.8]), 0.01)
        kernels.rates(work, vel, diam, cell, n, ua, *drag, lam)
        cause = np.zeros(n, np.int8)
        kernels.move(work, pos, vel, age, n, ua, lam, delta, cell, np.array([0, 0, -9.8]), 0.01)
        lifetimes, terrain = np.array([0.5, 0.5, 0.5]), (sdf, kernels.terrain_cells(sdf), True, lo, inv_h, shape)
        kernels.removal_causes(work, pos, age, kind, n, *terrain, lifetimes, 2.0, cell, cause)
        out.append((pos, vel, age, cause, cell, lam))
    for a, b in zip(*out):
        assert np.array_equal(a, b)
    assert set(np.unique(out[0][3])) >= {kernels.KEEP, kernels.DOMAIN, kernels.TERRAIN, kernels.POOL}


@pytest.mark.jit_off
@pytest.mark.parametrize("exchange", ["point-implicit", "explicit"])
def test_the_air_change_of_cells_without_droplets_is_never_read(exchange):
    """The exchange writes the air's change δ only in the cells holding droplets, and leaves its work
    arrays zero; the move reads δ only there: stale values elsewhere (NaN here) change nothing."""
    grid = Grid.over_box((0, 0, 0), (10, 10, 10), (6, 6, 6))
    air = np.random.default_rng(2).normal(0, 3, (*grid.shape, 3)).astype(np.float32)
    outputs = []
    for stale in (0.0, np.nan):
        comp = make(grid, seed=5, droplets_per_particle=8, exchange=exchange)
        comp.set_inputs({**isolated(np.arange(50), (5, 5, 5), (2, 1, 0), mass=30.0), "air_velocity": air})
        comp.do_step(0.0, 0.01)
        comp._dcell[:] = stale
        run(comp, 0.01, 5)
        assert not comp._sums.any() and not comp._seen.any()
        outputs.append(comp.get_outputs())
    assert comp.n > 100 and np.isnan(comp._dcell).any()  # the cells left behind kept the stale value
    for key in outputs[0]:
        assert np.array_equal(outputs[0][key], outputs[1][key]), key


# -- errors --------------------------------------------------------------------------------------------
@pytest.mark.jit_off
def test_invalid_parameters_are_named():
    with pytest.raises(ValidationError, match="air_density"):
        DragParticleSpray.Parameters(air_density=1200.0)
    with pytest.raises(ValidationError, match="diameter"):
        DragParticleSpray.Parameters(diameter=1e-3, diameter_max=5e-4)
    with pytest.raises(ValidationError, match="diameter_min"):
        DragParticleSpray.Parameters(diameter_min=1e-3, diameter_max=5e-4)
    with pytest.raises(ValidationError, match="launch_speed_min"):
        DragParticleSpray.Parameters(launch_speed_min=0.6, launch_speed_max=0.5)
    with pytest.raises(ValidationError):
        DragParticleSpray.Parameters(diameter=1e-7)
    with pytest.raises(ValidationError):
        DragParticleSpray.Parameters(unknown=1)


@pytest.mark.jit_off
def test_a_cloud_grid_that_is_not_a_grid_is_a_scenario_error():
    comp = DragParticleSpray(DragParticleSpray.Parameters(), "spray")
    with pytest.raises(ScenarioError, match="cloud_grid"):
        comp.setup(Context("spray", np.random.default_rng(0), 0.01, inputs={"cloud_grid": (80, 80, 80)}))


@pytest.mark.jit_off
def test_air_velocity_on_another_grid_is_an_error():
    grid = Grid.over_box((0, 0, 0), (10, 10, 10), (5, 5, 5))
    comp = make(grid)
    with pytest.raises(SimulationError, match="air_velocity"):
        comp.set_inputs({"air_velocity": np.zeros((4, 4, 4, 3), np.float32)})


@pytest.mark.skipif(numba.config.DISABLE_JIT, reason="JIT off: no kernel is compiled or loaded")
def test_compile_loads_every_kernel_a_step_calls():
    """After compile(), steps with few droplets and with many (the kernels on threads), with splash
    and two-way exchange, load no further kernel: nothing compiles mid-run."""
    from kegon.components.spray import drag
    from kegon.framework.testing import loaded_kernels

    grid = Grid.over_box((0, 0, 0), (100, 100, 100), (6, 6, 6))
    comp = make(grid, FloorPlane(grid.lo, grid.hi, floor=1.0, pool_level=2.0), max_particles=20_000)
    comp.compile()
    before = loaded_kernels(kernels, drag, numerics)
    for k, count in enumerate((10, 3000)):  # 80 droplets, then 24,080 (over PARALLEL_FROM)
        values = {
            **isolated(np.arange(1000 * k, 1000 * k + count), (50, 50, 50), (1, 0, 0), mass=5.0),
            **impacts(3, (50.0, 50.0, 2.0), (0.0, 0.0, -20.0), 10.0),
            "air_velocity": uniform_air(grid, (1, 0, 0)),
            "air_density": np.full(grid.shape, 1.2, np.float32),
        }
        # read-only, as the scheduler hands them (to numba a read-only array is another type)
        comp.set_inputs({name: readonly(value) for name, value in values.items()})
        run(comp, 0.01, 2)
        comp.get_outputs()
    assert comp.n > numerics.PARALLEL_FROM
    assert loaded_kernels(kernels, drag, numerics) == before


@pytest.mark.jit_off
def test_the_tabulated_drag_law_is_the_morrison_formula():
    """The kernels interpolate φ = C_r Re / 24 linearly in Re between table points 256 an octave (indexed
    by Re's bits): within 1e-6 of the formula from Re = 1e-3 to 1e4 (a 5 mm drop at 30 m/s), 2e-5 up to
    1e6 (around the drag crisis, where no droplet goes), Stokes (φ = 1 to 1e-5) below, held above; at
    the points themselves the formula's own values; a NaN reads inside the table."""
    from numba import njit

    from kegon.components.spray.drag import RE_MAX, TABLE, drag_factor, morrison_factor

    @njit
    def table(re):
        out = np.empty_like(re)
        for i in range(re.shape[0]):
            out[i] = drag_factor(re[i], 0, 0.47)
        return out

    for hi, tol in ((1e4, 1e-6), (1e6, 2e-5)):
        re = np.exp(np.random.default_rng(0).uniform(np.log(1e-3), np.log(hi), 20_000))
        np.testing.assert_allclose(table(re), morrison_factor(re), rtol=tol)
    small = np.geomspace(1e-9, 1e-3, 50)
    np.testing.assert_allclose(table(small), morrison_factor(small), rtol=1e-5)
    assert table(np.array([0.0]))[0] == 1.0
    np.testing.assert_array_equal(table(np.array([1e7, 1e12, np.inf])), table(np.array([RE_MAX] * 3)))
    points = np.array([2.0**-9, 1.0, 3.0, 2.0**10 * 1.5])  # table points: few mantissa bits
    np.testing.assert_allclose(table(points), morrison_factor(points), rtol=1e-15)
    assert TABLE.min() <= table(np.array([np.nan]))[0] <= TABLE.max()
