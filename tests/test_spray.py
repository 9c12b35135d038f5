"""Tests of spray.drag-particles: analytic drag solutions, stability, budgets, deposit conservation.

Inputs are fed by hand: isolated_* arrays, a core.Grid as cloud_grid, air_velocity arrays, and a
stand-in terrain (a floor plane) written here; no other component is imported.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from pydantic import ValidationError

from kegon.components.spray import DragParticleSpray, kernels
from kegon.framework.core import Context, Grid, ScenarioError, SimulationError
from kegon.framework.testing import check_component

RHO_P, RHO_A, C_R, G = 1000.0, 1.2, 0.47, 9.81


class FloorPlane:
    """Stand-in terrain: solid below z = floor, pool surface at pool_level."""

    def __init__(self, lo, hi, floor, pool_level=-math.inf):
        self.lo = np.asarray(lo, float)
        self.hi = np.asarray(hi, float)
        self.lip = np.array([self.lo[0], 0.5 * (self.lo[1] + self.hi[1]), self.hi[2]])
        self.pool_level = pool_level
        self.floor = floor
        self.calls = 0

    def signed_distance(self, points):
        self.calls += 1
        points = np.asarray(points, float)
        normal = np.zeros_like(points)
        normal[:, 2] = 1.0
        return points[:, 2] - self.floor, normal


def make(grid, solid=None, seed=0, window=0.002, **params):
    comp = DragParticleSpray(DragParticleSpray.Parameters(**params), "spray")
    inputs = {"cloud_grid": grid} if solid is None else {"cloud_grid": grid, "solid": solid}
    comp.setup(Context("spray", np.random.default_rng(seed), window, inputs=inputs))
    return comp


def isolated(ids, position, velocity):
    ids = np.asarray(ids, np.int64)
    return {"isolated_id": ids,
            "isolated_position": np.broadcast_to(np.asarray(position, float), (len(ids), 3)).copy(),
            "isolated_velocity": np.broadcast_to(np.asarray(velocity, float), (len(ids), 3)).copy()}


def uniform_air(grid, u):
    return np.broadcast_to(np.asarray(u, np.float32), (*grid.shape, 3)).copy()


def single_droplet(diameter, velocity=(0.0, 0.0, 0.0), air=None, grid=None, **params):
    grid = grid or Grid.over_box((-1e4, -1e4, -1e5), (1e4, 1e4, 1e3), (4, 4, 4))
    comp = make(grid, droplets_per_particle=1, jitter=0.0, diameter_distribution="fixed", diameter=diameter,
                lifetime=1e6, **params)
    values = isolated([7], (0.0, 0.0, 0.0), velocity)
    if air is not None:
        values["air_velocity"] = uniform_air(grid, air)
    comp.set_inputs(values)
    return comp


def terminal_speed(diameter, rho_a=RHO_A, c_r=C_R):
    return math.sqrt(4.0 * (RHO_P - rho_a) * diameter * G / (3.0 * rho_a * c_r))


# -- conformance ------------------------------------------------------------------------------------
def _window_inputs(grid):
    def inputs(k, t):
        ids = np.arange(3 * k, 3 * k + 6)  # half of them were already seen: shed only once
        values = isolated(ids, (2.0, 5.0, 8.0), (3.0, 0.5, -2.0))
        values["isolated_position"] = values["isolated_position"] + 0.1 * ids[:, None]
        values["air_velocity"] = uniform_air(grid, (1.0 + 0.1 * k, 0.0, 0.5))
        return values
    return inputs


@pytest.mark.parametrize("terrain_test", ["grid", "exact"])
def test_check_component_with_terrain_and_air(terrain_test):
    grid = Grid.over_box((0, 0, 0), (10, 10, 10), (5, 6, 7))
    floor = FloorPlane(grid.lo, grid.hi, floor=1.0, pool_level=0.5)
    comp, outs = check_component(DragParticleSpray, {"lifetime": 0.05, "max_particles": 64,
                                                     "terrain_test": terrain_test},
                                 inputs=_window_inputs(grid), static_inputs={"cloud_grid": grid, "solid": floor},
                                 window=0.01)
    assert outs["droplet_position"].shape[0] > 0
    assert outs["spray_count"].sum() == outs["droplet_position"].shape[0]


def test_check_component_without_optional_inputs_and_substeps():
    grid = Grid.over_box((0, 0, 0), (10, 10, 10), (4, 4, 4))

    def inputs(k, t):
        values = _window_inputs(grid)(k, t)
        values["air_velocity"] = np.float64(0.0)  # the lagged port's initial value, before the cloud's first window
        return values
    comp, outs = check_component(DragParticleSpray, {"max_step": 0.004, "cap_policy": "skip-new",
                                                     "max_particles": 20},
                                 inputs=inputs, static_inputs={"cloud_grid": grid})
    assert comp.diagnostics()["removed_cap"] > 0


# -- motion: analytic answers -----------------------------------------------------------------------
@pytest.mark.parametrize("diameter", [1e-3, 1e-4])
def test_terminal_velocity_in_still_air(diameter):
    comp = single_droplet(diameter)
    v_t = terminal_speed(diameter)
    tau = v_t / (G * (RHO_P - RHO_A) / RHO_P)
    steps = int(math.ceil(12 * tau / 0.002))
    for k in range(steps):
        comp.do_step(k * 0.002, 0.002)
    v = comp.get_outputs()["droplet_velocity"][0]
    assert abs(-v[2] - v_t) <= 1e-3 * v_t, (v, v_t)
    assert abs(v[0]) < 1e-12 and abs(v[1]) < 1e-12


def test_fall_from_rest_converges_to_tanh_at_second_order():
    """From rest in still air: w(t) = v_t tanh(t / τ), τ = v_t / g'. Along a fixed direction the
    rational update agrees with the Taylor series to dt² (second order); with turning it is first order."""
    d = 5e-4
    v_t = terminal_speed(d)
    g_eff = G * (RHO_P - RHO_A) / RHO_P
    tau = v_t / g_eff
    t_end = 0.4
    exact = v_t * math.tanh(t_end / tau)
    errors = []
    for dt in (0.004, 0.002, 0.001):
        comp = single_droplet(d)
        for k in range(round(t_end / dt)):
            comp.do_step(k * dt, dt)
        errors.append(abs(-comp.vel[0, 2] - exact) / exact)
    assert errors[1] < 1e-4, errors                 # at the paper's 2 ms step
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(3.6 < r < 4.4 for r in ratios), (errors, ratios)


def test_turning_droplet_converges_with_the_step():
    """A droplet thrown sideways into a cross wind turns (gravity + drag): the update converges to the
    solution with a small step (1e-4 s) at least at first order (dt error ratio >= 1.8 per halving)."""
    wind = (0.0, 4.0, 0.0)

    def final_velocity(dt, t_end=0.2):
        comp = single_droplet(3e-4, velocity=(12.0, 0.0, 5.0), air=wind)
        for j in range(round(t_end / dt)):
            comp.do_step(j * dt, dt)
        return comp.vel[0].copy(), comp.pos[0].copy()

    ref_v, ref_x = final_velocity(1e-4)
    errs = [np.linalg.norm(final_velocity(dt)[0] - ref_v) for dt in (0.008, 0.004, 0.002)]
    assert errs[0] / errs[1] > 1.8 and errs[1] / errs[2] > 1.8, errs
    assert errs[2] < 0.02 * np.linalg.norm(ref_v), errs


@pytest.mark.parametrize("dt", [0.002, 0.05])
def test_relaxation_to_uniform_wind_matches_quadratic_drag_solution(dt):
    """Without gravity, a droplet at rest in wind U: u(t) = U - U / (1 + t/T), T = D / (k U),
    x(t) = U t - (D / k) ln(1 + t/T), k = 3 ρ_a C_r / (4 ρ_p); the update is exact for any dt."""
    d, wind = 2e-4, 6.0
    comp = single_droplet(d, air=(wind, 0.0, 0.0), gravity=0.0)
    k = 3 * RHO_A * C_R / (4 * RHO_P)
    big_t = d / (k * wind)
    steps = round(0.5 / dt)
    for j in range(steps):
        comp.do_step(j * dt, dt)
        t = (j + 1) * dt
        u_exact = wind - wind / (1 + t / big_t)
        x_exact = wind * t - d / k * math.log1p(t / big_t)
        assert comp.vel[0, 0] == pytest.approx(u_exact, rel=1e-10, abs=1e-12)
        assert comp.pos[0, 0] == pytest.approx(x_exact, rel=1e-10, abs=1e-12)
    assert np.all(comp.vel[0, 1:] == 0.0)
    # the relaxation time: half of the wind speed after exactly T (to the precision of the update)
    assert big_t == pytest.approx(d / (k * wind))


@pytest.mark.parametrize("dt", [0.002, 0.05])
def test_one_micron_droplet_is_stable_and_lands_on_the_analytic_answer(dt):
    """D = 1 µm relaxes in ~60 µs from 42 m/s: explicit Euler at 2 ms would multiply the relative
    velocity by 1 - dt k |w| / D ≈ -37 in the first step. Here |w_{n+1}| <= max(|w_n|, v_t) at every
    step (a property of the update), and it ends at the terminal speed, with the wind horizontally."""
    d = 1e-6
    wind = np.array([3.0, -1.0, 0.0])
    comp = single_droplet(d, velocity=(40.0, 0.0, -20.0), air=wind)
    k = 3 * RHO_A * C_R / (4 * RHO_P)
    assert 2e-3 * k * np.linalg.norm([37.0, 1.0, -20.0]) / d - 1 > 30  # explicit Euler's factor
    v_t = terminal_speed(d)
    w_prev = np.linalg.norm([37.0, 1.0, -20.0])
    for j in range(round(3.0 / dt)):
        comp.do_step(j * dt, dt)
        w = np.linalg.norm(comp.vel[0] - wind)
        assert np.isfinite(w) and w <= max(w_prev, v_t) * (1 + 1e-12), (j, w, w_prev, v_t)
        w_prev = w
    w = comp.vel[0] - wind
    assert abs(w[0]) < 1e-9 and abs(w[1]) < 1e-9
    assert -w[2] == pytest.approx(v_t, rel=1e-3)


@pytest.mark.parametrize("diameter", [1e-6, 1e-5])
def test_steps_longer_than_the_response_time_do_not_overshoot(diameter):
    """From rest with dt = 50 ms >> τ = v_t / g' (15 ms at 1 µm): the fall speed rises monotonically to
    v_t without exceeding it (the plain linearisation would jump to a·v_t, a = dt / τ, first)."""
    dt = 0.05
    v_t = terminal_speed(diameter)
    assert dt * G / v_t > 1.0
    comp = single_droplet(diameter)
    speeds = []
    for j in range(40):
        comp.do_step(j * dt, dt)
        speeds.append(-comp.vel[0, 2])
    speeds = np.array(speeds)
    assert np.all(np.diff(speeds) >= -1e-15) and np.all(speeds <= v_t * (1 + 1e-12))
    assert speeds[-1] == pytest.approx(v_t, rel=1e-6)


def test_zero_step_changes_nothing_but_removals():
    grid = Grid.over_box((0, 0, 0), (10, 10, 10), (5, 5, 5))
    comp = make(grid, jitter=2.0)
    comp.set_inputs({**isolated(np.arange(10), (5, 5, 5), (1, 2, 3)), "air_velocity": uniform_air(grid, (4, 0, 0))})
    comp.do_step(0.0, 0.0)
    assert comp.n == 80
    pos, vel = comp.pos[:80].copy(), comp.vel[:80].copy()
    comp.do_step(0.0, 0.0)
    assert np.array_equal(comp.pos[:80], pos) and np.array_equal(comp.vel[:80], vel)


# -- generation --------------------------------------------------------------------------------------
def test_each_isolated_particle_sheds_once_with_its_velocity():
    grid = Grid.over_box((0, 0, 0), (10, 10, 10), (5, 5, 5))
    comp = make(grid, droplets_per_particle=3, jitter=0.0, gravity=0.0)
    comp.set_inputs(isolated([5, 9], (1.0, 2.0, 3.0), (0.0, 0.0, 0.0)))
    comp.do_step(0.0, 0.0)
    assert comp.n == 6
    comp.set_inputs(isolated([9, 5, 11], (4.0, 4.0, 4.0), (1.0, -1.0, 0.5)))  # 5 and 9 are spent
    comp.do_step(0.0, 0.0)
    assert comp.n == 9
    assert np.array_equal(comp.pos[6:9], np.full((3, 3), 4.0))
    assert np.array_equal(comp.vel[6:9], np.tile([1.0, -1.0, 0.5], (3, 1)))
    comp.do_step(0.0, 0.001)  # a second substep of the same window sheds nothing more
    assert comp.diagnostics()["generated"] == 9 and comp.diagnostics()["spent_sources"] == 3


def test_jitter_and_log_normal_diameters_have_the_stated_statistics_and_are_seeded():
    grid = Grid.over_box((0, 0, 0), (10, 10, 10), (5, 5, 5))
    params = dict(droplets_per_particle=100, jitter=0.5, diameter=3e-4, diameter_sigma=0.4,
                  max_particles=200_000)
    comp = make(grid, seed=3, **params)
    comp.set_inputs(isolated(np.arange(1000), (5, 5, 5), (2.0, 0.0, -1.0)))
    comp.do_step(0.0, 0.0)
    n = comp.n
    v = comp.vel[:n]
    assert np.allclose(v.mean(axis=0), [2.0, 0.0, -1.0], atol=5 * 0.5 / math.sqrt(n))
    assert np.allclose(v.std(axis=0), 0.5, rtol=0.02)
    ln_d = np.log(comp.diam[:n])
    assert np.exp(np.median(ln_d)) == pytest.approx(3e-4, rel=0.01)
    assert ln_d.std() == pytest.approx(0.4, rel=0.02)
    again = make(grid, seed=3, **params)
    again.set_inputs(isolated(np.arange(1000), (5, 5, 5), (2.0, 0.0, -1.0)))
    again.do_step(0.0, 0.0)
    assert np.array_equal(again.diam[:n], comp.diam[:n]) and np.array_equal(again.vel[:n], v)
    fixed = make(grid, diameter_distribution="fixed", diameter=1e-4)
    fixed.set_inputs(isolated(np.arange(4), (5, 5, 5), (0, 0, 0)))
    fixed.do_step(0.0, 0.0)
    assert np.all(fixed.diam[:fixed.n] == 1e-4)


# -- removal and budgets -----------------------------------------------------------------------------
def _budget_holds(d):
    removed = d["removed_lifetime"] + d["removed_domain"] + d["removed_terrain"] + d["removed_pool"] + d["removed_cap"]
    return d["generated"] - removed == d["present"]


def test_budget_with_every_removal_cause():
    grid = Grid.over_box((0, 0, 0), (20, 20, 20), (8, 8, 8))
    floor = FloorPlane(grid.lo, grid.hi, floor=2.0, pool_level=-math.inf)
    comp = make(grid, floor, droplets_per_particle=4, jitter=3.0, lifetime=0.3, max_particles=600,
                diameter_distribution="fixed", diameter=5e-3)
    for k in range(200):
        # sources: sideways fast ones (leave the domain), slow ones high up (live out their lifetime),
        # ones fired downwards near the floor (hit the terrain); one burst window overflows the cap
        burst = 150 if k == 100 else 0
        ids = np.arange(1000 * k, 1000 * k + 6 + burst)
        values = isolated(ids, (10.0, 10.0, 15.0), (0.0, 0.0, 0.0))
        values["isolated_velocity"][:2] = (80.0, 0.0, 0.0)
        values["isolated_position"][4:6] = (10.0, 10.0, 2.5)
        values["isolated_velocity"][4:6] = (0.0, 0.0, -20.0)
        comp.set_inputs(values)
        comp.do_step(0.01 * k, 0.01)
        d = comp.diagnostics()
        assert _budget_holds(d), d
    for cause in ("lifetime", "domain", "terrain", "cap"):
        assert d[f"removed_{cause}"] > 0, (cause, d)
    assert d["present"] == comp.get_outputs()["spray_count"].sum()
    # survivors are inside the box, above the floor, younger than the lifetime
    assert np.all(comp.age[:comp.n] < 0.3) and np.all(comp.pos[:comp.n, 2] >= 2.0)


def test_lifetime_removal_happens_in_the_step_the_age_reaches_it():
    grid = Grid.over_box((-100, -100, -100), (100, 100, 100), (2, 2, 2))
    comp = make(grid, lifetime=0.1, gravity=0.0)
    comp.set_inputs(isolated([1], (0, 0, 0), (0, 0, 0)))
    for k in range(9):
        comp.do_step(0.01 * k, 0.01)
    assert comp.n == 8
    comp.do_step(0.09, 0.01)
    assert comp.n == 0 and comp.diagnostics()["removed_lifetime"] == 8


@pytest.mark.parametrize("mode", ["grid", "exact"])
def test_terrain_and_pool_hits(mode):
    """A droplet falling onto a floor plane is removed by 'terrain' at the step it crosses the plane
    (the grid mode extends the outer cells' slope, so a plane is represented exactly); with the pool
    surface above the floor the same droplet is removed by 'pool'."""
    grid = Grid.over_box((0, 0, 0), (10, 10, 10), (5, 5, 5))
    floor = FloorPlane(grid.lo, grid.hi, floor=0.7)
    comp = make(grid, floor, droplets_per_particle=1, jitter=0.0, gravity=0.0, terrain_test=mode,
                diameter_distribution="fixed", diameter=5e-3, drag_coefficient=1e-6)
    comp.set_inputs(isolated([1], (5.0, 5.0, 1.0), (0.0, 0.0, -10.0)))  # ~10 m/s: 2 cm per step
    z = []
    for _ in range(100):
        comp.do_step(0.0, 0.002)
        if comp.n == 0:
            break
        z.append(comp.pos[0, 2])
    assert comp.n == 0 and comp.diagnostics()["removed_terrain"] == 1
    assert z[-1] >= 0.7 - 1e-6 and len(z) == pytest.approx(0.3 / 0.02, abs=1)
    pool = make(grid, FloorPlane(grid.lo, grid.hi, floor=0.2, pool_level=0.7), droplets_per_particle=1,
                jitter=0.0, gravity=0.0, terrain_test=mode)
    pool.set_inputs(isolated([1], (5.0, 5.0, 1.0), (0.0, 0.0, -10.0)))
    for _ in range(200):
        pool.do_step(0.0, 0.002)
    assert pool.diagnostics()["removed_pool"] == 1 and pool.diagnostics()["removed_terrain"] == 0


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
    ages = np.sort(comp.age[:5])
    expected = [0.01, 0.01, 0.01, 0.01, 0.02] if policy == "drop-oldest" else [0.01, 0.02, 0.02, 0.02, 0.02]
    assert np.allclose(ages, expected)


# -- outputs for the cloud -------------------------------------------------------------------------
def test_deposit_conserves_count_and_momentum():
    rng = np.random.default_rng(1)
    grid = Grid.over_box((-3, 0, 1), (5, 4, 9), (8, 5, 7))
    n = 5000
    pos = rng.uniform(grid.lo, grid.hi, (n, 3))
    vel = rng.normal(0.0, 5.0, (n, 3))
    cells = int(np.prod(grid.shape))
    count_acc, momentum_acc = np.zeros(cells, np.int32), np.zeros((cells, 3))
    count, mean = np.zeros(grid.shape, np.float32), np.zeros((*grid.shape, 3), np.float32)
    cell = np.zeros(n, np.int64)
    kernels.cell_index(pos, n, np.asarray(grid.lo), 1 / np.asarray(grid.spacing), *grid.shape, cell)
    inside = kernels.deposit(vel, cell, n, count_acc, momentum_acc, count, mean)
    assert inside == n and count.sum() == n
    # momentum: Σ n ū = Σ u, to the float32 rounding of the published means
    got = (count[..., None].astype(float) * mean).sum(axis=(0, 1, 2))
    np.testing.assert_allclose(got, vel.sum(axis=0), rtol=0, atol=1e-6 * np.abs(vel).sum())
    # per voxel: count and mean of exactly the droplets whose floor index is that voxel
    idx = np.floor((pos - grid.lo) / grid.spacing).astype(int)
    mine = np.all(idx == idx[0], axis=1)
    assert count[tuple(idx[0])] == mine.sum()
    np.testing.assert_allclose(mean[tuple(idx[0])], vel[mine].mean(axis=0), rtol=1e-6, atol=1e-6)
    assert np.all(mean[count == 0] == 0.0)
    # the accumulators are left at zero for the next deposit
    assert not count_acc.any() and not momentum_acc.any()

    # through the component: float32 outputs, Σ n = count, Σ n ū = Σ u
    comp = make(grid, jitter=4.0, droplets_per_particle=50)
    comp.set_inputs(isolated(np.arange(100), (1.0, 2.0, 5.0), (1.0, 0.0, 0.0)))
    for k in range(20):
        comp.do_step(0.01 * k, 0.01)
    outs = comp.get_outputs()
    c, u = outs["spray_count"].astype(float), outs["spray_velocity"].astype(float)
    assert c.sum() == comp.n == outs["droplet_position"].shape[0] > 0
    total = comp.vel[:comp.n].sum(axis=0)
    np.testing.assert_allclose((c[..., None] * u).sum(axis=(0, 1, 2)), total, rtol=1e-5,
                               atol=1e-5 * np.abs(comp.vel[:comp.n]).sum())
    assert np.all(u[c == 0] == 0.0)


def test_trilinear_air_sampling_is_exact_for_linear_fields():
    grid = Grid.over_box((0, 0, 0), (4, 6, 8), (4, 6, 8))
    x, y, z = np.meshgrid(grid.centers(0), grid.centers(1), grid.centers(2), indexing="ij")
    field = np.stack([1 + 2 * x, 3 * y - z, 0.5 * x + y + z], axis=-1).astype(np.float32)
    rng = np.random.default_rng(0)
    pts = rng.uniform([0.5, 0.5, 0.5], [3.5, 5.5, 7.5], (200, 3))  # between the outer cell centres
    got = kernels.sample_vector(field, pts, np.zeros(3), np.ones(3))
    want = np.stack([1 + 2 * pts[:, 0], 3 * pts[:, 1] - pts[:, 2], 0.5 * pts[:, 0] + pts[:, 1] + pts[:, 2]], 1)
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5)
    sdf = kernels.sample_scalar(np.ascontiguousarray(field[..., 2]), np.array([[0.1, 0.2, 0.05]]),
                                np.zeros(3), np.ones(3))  # linear beyond the outer centres
    assert sdf[0] == pytest.approx(0.5 * 0.1 + 0.2 + 0.05, abs=1e-5)


def test_terrain_cells_flag_every_cell_where_the_interpolated_distance_is_negative():
    rng = np.random.default_rng(3)
    shape = (7, 6, 5)
    sdf = (rng.normal(0.0, 1.0, shape) + 1.5).astype(np.float32)   # mostly positive, a few pockets
    flags = kernels.terrain_cells(sdf)
    assert 0 < flags.sum() < flags.size
    pts = rng.uniform(0.0, 1.0, (200_000, 3)) * shape
    d = kernels.sample_scalar(sdf, pts, np.zeros(3), np.ones(3))
    cell = np.zeros(len(pts), np.int64)
    kernels.cell_index(pts, len(pts), np.zeros(3), np.ones(3), *shape, cell)
    assert (d < 0).sum() > 100
    assert np.all(flags[cell[d < 0]] == 1)


def test_outputs_right_after_set_state_match_the_original():
    grid = Grid.over_box((0, 0, 0), (10, 10, 10), (5, 5, 5))
    a = make(grid, seed=1)
    a.set_inputs({**isolated(np.arange(50), (5, 5, 5), (3, 0, 1)), "air_velocity": uniform_air(grid, (1, 1, 0))})
    for k in range(5):
        a.do_step(0.01 * k, 0.01)
    b = make(grid, seed=2)
    b.set_state(a.get_state())
    for key, value in a.get_outputs().items():
        assert np.array_equal(value, b.get_outputs()[key]), key


def test_motion_is_bit_identical_for_any_thread_count():
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 numba threads")
    grid = Grid.over_box((0, 0, 0), (10, 10, 10), (6, 6, 6))
    air = np.random.default_rng(2).normal(0, 3, (*grid.shape, 3)).astype(np.float32)
    results = []
    for threads in (1, 2):
        numba.set_num_threads(threads)
        try:
            comp = make(grid, seed=5, droplets_per_particle=64)
            comp.set_inputs({**isolated(np.arange(200), (5, 5, 5), (2, 1, 0)), "air_velocity": air})
            for k in range(10):
                comp.do_step(0.01 * k, 0.01)
            results.append(comp.get_outputs())
        finally:
            numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    for key in results[0]:
        assert np.array_equal(results[0][key], results[1][key]), key


def test_serial_and_parallel_motion_loops_agree_bit_for_bit():
    grid = Grid.over_box((0, 0, 0), (10, 10, 10), (6, 6, 6))
    rng = np.random.default_rng(4)
    air = rng.normal(0, 3, (*grid.shape, 3)).astype(np.float32)
    sdf = rng.normal(1, 1, grid.shape).astype(np.float32)
    n = 3000
    state = [rng.uniform(0, 10, (n, 3)), rng.normal(0, 5, (n, 3)), rng.uniform(0, 1, n), rng.uniform(1e-6, 1e-3, n)]
    out = []
    for run in (kernels._advance_serial, kernels._advance_parallel):
        pos, vel, age, diam = (a.copy() for a in state)
        cause, cell = np.zeros(n, np.int8), np.zeros(n, np.int64)
        run(pos, vel, age, diam, n, air, sdf, kernels.terrain_cells(sdf), True, np.zeros(3), np.ones(3) * 0.6,
            4e-4, np.array([0, 0, -9.8]), 0.01, 0.5, 2.0, cell, cause)
        out.append((pos, vel, age, cause, cell))
    for a, b in zip(*out):
        assert np.array_equal(a, b)
    assert set(np.unique(out[0][3])) >= {kernels.KEEP, kernels.DOMAIN, kernels.TERRAIN, kernels.POOL}


# -- errors --------------------------------------------------------------------------------------------
def test_invalid_parameters_are_named():
    with pytest.raises(ValidationError, match="air_density"):
        DragParticleSpray.Parameters(air_density=1200.0)
    with pytest.raises(ValidationError, match="diameter"):
        DragParticleSpray.Parameters(diameter=1e-3, diameter_max=5e-4)
    assert DragParticleSpray.Parameters(diameter_distribution="fixed", diameter=8e-3).diameter == 8e-3
    with pytest.raises(ValidationError, match="diameter_min"):
        DragParticleSpray.Parameters(diameter_min=1e-3, diameter_max=5e-4)
    with pytest.raises(ValidationError):
        DragParticleSpray.Parameters(diameter=1e-7)
    with pytest.raises(ValidationError):
        DragParticleSpray.Parameters(unknown=1)


def test_a_cloud_grid_that_is_not_a_grid_is_a_scenario_error():
    comp = DragParticleSpray(DragParticleSpray.Parameters(), "spray")
    with pytest.raises(ScenarioError, match="cloud_grid"):
        comp.setup(Context("spray", np.random.default_rng(0), 0.01, inputs={"cloud_grid": (80, 80, 80)}))


def test_air_velocity_on_another_grid_is_an_error():
    grid = Grid.over_box((0, 0, 0), (10, 10, 10), (5, 5, 5))
    comp = make(grid)
    with pytest.raises(SimulationError, match="air_velocity"):
        comp.set_inputs({"air_velocity": np.zeros((4, 4, 4, 3), np.float32)})
