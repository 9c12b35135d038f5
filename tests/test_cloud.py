"""Tests of cloud.stable-fluids: projection, solids, stability, advection order, budget, solvers.

The terrain is a stand-in (a floor slab plus a box obstacle, built on the stream's analytic solids);
spray and buoyancy arrays are fed directly. Sizes are small so that the default run stays well under a minute.
"""

from __future__ import annotations

import itertools
import math

import numba
import numpy as np
import pydantic
import pytest

from kegon.components.cloud import StableFluidsCloud
from kegon.components.cloud import kernels as K
from kegon.components.cloud.operators import CELL, Advector, MacGrid, Projector, diffuse
from kegon.components.cloud.pressure import PoissonProblem
from kegon.components.stream.standin import AnalyticSolid, box_mesh, box_sdf
from kegon.framework.core import Context, Grid
from kegon.framework.testing import check_component

# ------------------------------------------------------------------------------------------------
# stand-in terrain


class SlabAndBox(AnalyticSolid):
    """A floor slab (z < floor) and a box obstacle standing on it, in the box lo..hi [m]."""

    def __init__(
        self, lo=(0.0, 0.0, 0.0), hi=(40.0, 20.0, 20.0), floor=3.0, box=((20.0, 6.0, 0.0), (28.0, 14.0, 10.0))
    ):
        self.lo = np.asarray(lo, float)
        self.hi = np.asarray(hi, float)
        self.floor = floor
        self.box = (np.asarray(box[0], float), np.asarray(box[1], float))
        self.lip = np.array([1.0, 0.5 * (self.lo[1] + self.hi[1]), self.hi[2] - 2.0])
        self.pool_level = floor
        self.slab = (self.lo - 10.0, np.array([self.hi[0] + 10, self.hi[1] + 10, self.floor]))

    def _sdf(self, p):
        return np.minimum(box_sdf(p, *self.slab), box_sdf(p, *self.box))

    def mesh(self):
        return box_mesh(*self.box)


SHAPE = (20, 10, 10)  # 2 m voxels over 40 x 20 x 20 m


def _make(params=None, solid=None, seed=0):
    solid = solid or SlabAndBox()
    comp = StableFluidsCloud(StableFluidsCloud.Parameters(**{"grid": SHAPE, **(params or {})}), "cloud")
    comp.setup(Context(name="cloud", rng=np.random.default_rng(seed), window=0.1, inputs={"solid": solid}))
    return comp


def _spray_inputs(shape=SHAPE, up=2.0):
    """Spray in a column near the wall (x small) rising and pushing the air forward and up
    (spray_drag: 20 and 5·up m s-2 on air of 1.2 kg m-3), plus a uniform upward buoyancy."""
    count = np.zeros(shape, np.float32)
    velocity = np.zeros((*shape, 3), np.float32)
    drag = np.zeros((*shape, 3), np.float32)
    count[2:4, 4:6, 2:5] = 3.0
    velocity[2:4, 4:6, 2:5] = (4.0, 0.0, up)
    drag[2:4, 4:6, 2:5] = (24.0, 0.0, 6.0 * up)
    buoyancy = np.full(shape, 0.05, np.float32)
    return {"spray_count": count, "spray_velocity": velocity, "spray_drag": drag, "buoyancy": buoyancy}


# ------------------------------------------------------------------------------------------------


@pytest.mark.jit_off
def test_check_component():
    def inputs(k, t):
        values = _spray_inputs()
        values["spray_count"] = values["spray_count"] * (1 + k)
        return values

    _comp, outs = check_component(
        StableFluidsCloud,
        {"grid": SHAPE, "advection": "maccormack"},
        inputs=inputs,
        static_inputs={"solid": SlabAndBox()},
        window=0.1,
    )
    grid = outs["cloud_grid"]
    assert isinstance(grid, Grid) and grid.shape == SHAPE
    np.testing.assert_allclose(grid.hi, [40.0, 20.0, 20.0])
    assert outs["cloud_density"].max() > 0
    assert np.abs(outs["air_velocity"]).max() > 0


def test_parameters_rejected():
    P = StableFluidsCloud.Parameters
    with pytest.raises(pydantic.ValidationError, match="grid"):
        P(grid=(2, 80, 80))
    with pytest.raises(pydantic.ValidationError):
        P(sor_omega=2.5)
    with pytest.raises(pydantic.ValidationError):
        P(pressure_solver="multigrid")
    with pytest.raises(pydantic.ValidationError, match="pressure_max_iterations"):
        P(pressure_solver="jacobi", pressure_max_iterations=5)


def _random_faces(grid, rng):
    faces = [rng.standard_normal(o.shape) * o for o in grid.open]
    return faces


def _fluid_next_to_solid(fluid):
    solid = ~fluid
    near = np.zeros_like(fluid)
    for a in range(3):
        near |= np.roll(solid, 1, a) | np.roll(solid, -1, a)
    return near & fluid


@pytest.mark.jit_off
@pytest.mark.parametrize("method", ["mgpcg", "cg", "sor"])
def test_projection_divergence_below_tolerance_also_next_to_solids(method):
    solid = SlabAndBox()
    grid = Grid.over_box(solid.lo, solid.hi, SHAPE)
    fluid = K.connected_to_boundary(~solid.occupancy(grid))
    mac = MacGrid.from_fluid(fluid, grid.spacing)
    proj = Projector(mac)
    faces = _random_faces(mac, np.random.default_rng(1))
    b = proj.divergence_rhs(faces).copy()
    bnorm = np.linalg.norm(b)
    tol = 1e-6
    result = proj(faces, method, tol, 5000, warm_start=False)
    assert result.converged and result.residual <= tol
    div = -proj.divergence_rhs(faces)[1:-1, 1:-1, 1:-1]
    # ‖∇·u‖₂ = ‖b - Aφ‖₂ ≤ tol ‖b‖₂ bounds every cell, those next to the solid included
    near = _fluid_next_to_solid(fluid)
    assert near.sum() > 50
    assert np.abs(div[near]).max() <= tol * bnorm * (1 + 1e-9)
    assert np.linalg.norm(div) <= tol * bnorm * (1 + 1e-6)
    # no flow through a solid face
    for q, o in zip(faces, mac.open):
        assert np.all(q[o == 0] == 0)


@pytest.mark.jit_off
def test_pressure_solvers_agree_on_the_same_rhs():
    n = 12
    fluid = np.ones((n, n, n), bool)
    fluid[:, :, :2] = False
    fluid[4:8, 3:9, :6] = False
    poisson = PoissonProblem(fluid, (1.0, 1.5, 1.0))
    rng = np.random.default_rng(3)
    b = np.zeros_like(poisson.levels[0].diag)
    b[1:-1, 1:-1, 1:-1] = rng.standard_normal(fluid.shape) * fluid
    tol = 1e-8
    solutions = {}
    for method in ("jacobi", "sor", "cg", "mgpcg"):
        x = np.zeros_like(b)
        res = poisson.solve(method, b, x, tol, 20000)
        assert res.converged and res.residual <= tol, (method, res)
        solutions[method] = x
    ref = solutions["mgpcg"]
    # φ error ≤ ‖A⁻¹‖ ‖r‖; on this 12³ box ‖A⁻¹‖ ‖b‖/‖φ‖ is below ~100
    for method, x in solutions.items():
        assert np.linalg.norm(x - ref) <= 100 * tol * np.linalg.norm(ref), method
    # mgpcg needs far fewer iterations than cg
    x = np.zeros_like(b)
    it_mg = poisson.solve("mgpcg", b, x, 1e-6, 1000).iterations
    x = np.zeros_like(b)
    it_cg = poisson.solve("cg", b, x, 1e-6, 1000).iterations
    assert it_mg <= 12 and it_mg * 3 < it_cg


def test_boundary_sweeps_keep_the_preconditioner_symmetric_and_save_iterations():
    """The multigrid V-cycle with Gauss–Seidel sweeps on the band next to solids is still a symmetric
    positive operator (CG's requirement: <M a, b> = <a, M b> to float32 round-off, <M a, a> > 0), and on
    a grid cut by a slab and a box it needs fewer mgpcg iterations than without the sweeps."""
    solid = SlabAndBox()
    grid = Grid.over_box(solid.lo, solid.hi, SHAPE)
    fluid = K.connected_to_boundary(~solid.occupancy(grid))
    with_sweeps, without = PoissonProblem(fluid, grid.spacing), PoissonProblem(fluid, grid.spacing, boundary_sweeps=0)
    assert len(with_sweeps.levels[0].band) > 50
    rng = np.random.default_rng(4)
    a, b = (np.zeros_like(with_sweeps.levels[0].diag) for _ in range(2))
    a[1:-1, 1:-1, 1:-1] = rng.standard_normal(fluid.shape) * fluid
    b[1:-1, 1:-1, 1:-1] = rng.standard_normal(fluid.shape) * fluid
    ma = with_sweeps.precondition(a)[0].astype(np.float64)
    mb = with_sweeps.precondition(b)[0].astype(np.float64)
    scale = np.linalg.norm(ma) * np.linalg.norm(b)
    assert abs(np.vdot(ma, b) - np.vdot(a, mb)) <= 1e-5 * scale
    assert np.vdot(ma, a) > 0.0
    its = []
    for poisson in (with_sweeps, without):
        x = np.zeros_like(a)
        result = poisson.solve("mgpcg", a, x, 1e-6, 200)
        assert result.converged
        its.append(result.iterations)
    assert its[0] < its[1], its


@pytest.mark.jit_off
def test_the_spray_box_is_that_of_the_counted_cells_where_there_is_air():
    """set_inputs' one pass (count *= fluid, the box of count > 0) against numpy's nonzero."""
    rng = np.random.default_rng(0)
    for _ in range(10):
        count = np.where(rng.random((20, 17, 13)) < 0.02, rng.random((20, 17, 13)), 0.0)
        fluid = (rng.random(count.shape) > 0.2).astype(float)
        want, lo, hi = count * fluid, np.zeros(3, np.int64), np.zeros(3, np.int64)
        where = np.nonzero(want > 0)
        assert K.mask_and_box(count, fluid, lo, hi) == where[0].size and where[0].size > 0
        np.testing.assert_array_equal(count, want)
        assert list(lo) == [w.min() for w in where] and list(hi) == [w.max() + 1 for w in where]


@pytest.mark.jit_off
def test_no_flow_into_solids_and_no_cloud_inside():
    comp = _make({"advection": "maccormack"})
    values = _spray_inputs()
    occupied = comp.context.inputs["solid"].occupancy(comp.grid)
    values["spray_count"][occupied] = 7.0  # spray reported inside the rock is ignored
    values["spray_drag"][..., 0] += 30.0  # blow towards the box obstacle
    for k in range(6):
        comp.set_inputs(values)
        comp.do_step(k * 0.1, 0.1)
    outs = comp.get_outputs()
    solid = comp.mac.fluid == 0
    assert solid.sum() > 200
    assert np.all(outs["cloud_density"][solid] == 0)
    assert np.all(outs["air_velocity"][solid] == 0)
    for q, o in zip(comp.faces, comp.mac.open):
        assert np.all(q[o == 0] == 0)
    # and the flow did reach the obstacle's faces (the assertion above is not vacuous)
    near = _fluid_next_to_solid(comp.mac.fluid > 0)
    assert np.abs(outs["air_velocity"][near]).max() > 0.1
    assert outs["cloud_density"][near].max() > 0
    d = comp.diagnostics()
    assert d["pressure_converged"] == 1.0 and d["max_divergence"] < 1e-3 * d["max_divergence_before_projection"]


@pytest.mark.jit_off
@pytest.mark.parametrize("advection", ["semi-lagrangian", "maccormack"])
def test_unconditionally_stable_at_100_cfl(advection):
    comp = _make({"advection": advection, "cloud_lifetime": None})
    rng = np.random.default_rng(5)
    state = comp.get_state()
    state["faces"] = [rng.uniform(-5, 5, o.shape) * o for o in comp.mac.open]
    comp.set_state(state)
    comp.set_inputs({})
    comp.do_step(0.0, 1e-9)  # project the random field (advection is the identity at dt ≈ 0)
    energy0 = sum(float((q**2).sum()) for q in comp.faces)
    speed0 = max(float(np.abs(q).max()) for q in comp.faces)
    dt = 100 * min(comp.grid.spacing) / speed0
    for k in range(3 if numba.config.DISABLE_JIT else 10):  # plain Python: fewer steps (35 of the tier's 140 s)
        comp.set_inputs({})
        comp.do_step(k * dt, dt)
        assert comp.diagnostics()["cfl"] > 10 or k > 0
        energy = sum(float((q**2).sum()) for q in comp.faces)
        assert math.isfinite(energy)
        assert energy <= energy0 * (1 + 1e-9)
        assert max(float(np.abs(q).max()) for q in comp.faces) <= 2 * speed0
    assert comp.max_dt() is None


# ------------------------------------------------------------------------------------------------
# advection accuracy: a blob in solid-body rotation, one revolution


def _rotation_error(n, scheme, revolutions=1.0, cfl=1.5):
    shape = (n, n, 3)
    h = 1.0 / n
    fluid = np.ones(shape, bool)
    mac = MacGrid.from_fluid(fluid, (h, h, h))
    omega = 2 * math.pi
    xs = lambda off, m: (np.arange(m) + off) * h  # noqa: E731
    u = np.zeros(mac.open[0].shape)
    v = np.zeros(mac.open[1].shape)
    w = np.zeros(mac.open[2].shape)
    u[...] = -omega * (xs(0.5, n)[None, :, None] - 0.5)  # u at (i h, (j+.5) h)
    v[...] = omega * (xs(0.5, n)[:, None, None] - 0.5)  # v at ((i+.5) h, j h)
    x, y = np.meshgrid(xs(0.5, n), xs(0.5, n), indexing="ij")

    def blob(cx, cy):
        r2 = (x - cx) ** 2 + (y - cy) ** 2
        return np.repeat(np.exp(-r2 / (2 * 0.1**2))[:, :, None], 3, axis=2)

    q = blob(0.5, 0.75)
    steps = math.ceil(revolutions * omega * 0.5 / (cfl * h))
    dt = revolutions / steps
    adv = Advector(scheme, True, mac.spacing)
    out = np.zeros_like(q)
    for _ in range(steps):
        adv(q, CELL, (u, v, w), dt, out, outside_zero=True)
        q, out = out, q
    return float(np.sqrt(np.mean((q - blob(0.5, 0.75)) ** 2)))


def _staggered(shape, rng):
    """Random smooth face velocities (u, v, w) on a MAC grid of ``shape`` cells."""
    out = []
    for axis in range(3):
        s = list(shape)
        s[axis] += 1
        x, y, z = np.meshgrid(*(np.linspace(0.0, 3.0, m) for m in s), indexing="ij")
        out.append(np.sin(x + 2 * y + rng.uniform()) * np.cos(z - y) + rng.normal(0.0, 0.1, s))
    return out


@pytest.mark.jit_off
@pytest.mark.parametrize("dt", [0.3, -0.3, 2.0, -2.0])
def test_advection_near_rows_agree_with_the_general_trace(dt):
    """The vectorised sample of rows whose nodes move at most one cell (``advect``'s near rows) against
    the general trace (which the limiter's bounds force), on every staggering, with and without clean
    air entering; at |dt| = 2 most rows move farther (the general trace for both); a linear field moved
    by a uniform flow is reproduced exactly (trilinear interpolation is exact for it)."""
    from kegon.components.cloud import advection_kernels as A

    rng = np.random.default_rng(3)
    shape, h = (9, 8, 7), (1.5, 1.0, 0.8)
    u, v, w = _staggered(shape, rng)
    staggering = ((0.0, 0.5, 0.5), (0.5, 0.0, 0.5), (0.5, 0.5, 0.0), CELL)
    for q, offsets in zip((u, v, w, rng.uniform(0.0, 1.0, shape)), staggering):
        mask = (rng.uniform(size=q.shape) > 0.1).astype(float)
        for outside_zero in (False, True):
            near, far, lo, hi = (np.full_like(q, np.nan) for _ in range(4))
            A.advect(q.size, q, *offsets, u, v, w, *h, dt, outside_zero, mask, near, lo, hi, False)
            A.advect(q.size, q, *offsets, u, v, w, *h, dt, outside_zero, mask, far, lo, hi, True)
            np.testing.assert_allclose(near, far, rtol=1e-12, atol=1e-12 * np.abs(far).max())
    # a linear field in a uniform flow of 0.4 cells per unit dt along each axis
    flow = [np.full(a.shape, 0.4 * hk) for a, hk in zip((u, v, w), h)]
    i, j, k = np.meshgrid(*(np.arange(m) + 0.5 for m in shape), indexing="ij")
    linear = lambda x, y, z: 1.0 + 2.0 * x - y + 0.5 * z  # noqa: E731
    q = linear(i * h[0], j * h[1], k * h[2])
    out, scratch = np.empty_like(q), np.empty_like(q)
    A.advect(q.size, q, *CELL, *flow, *h, dt, False, np.ones_like(q), out, scratch, scratch, False)
    moved = linear((i - 0.4 * dt) * h[0], (j - 0.4 * dt) * h[1], (k - 0.4 * dt) * h[2])
    inner = (slice(2, -2),) * 3  # departure points inside the grid (no clamp at the walls)
    np.testing.assert_allclose(out[inner], moved[inner], rtol=1e-12)


@pytest.mark.jit_off
def test_midpoint_backtrace_finds_the_departure_point_of_a_rotation_to_third_order():
    """One step of a solid-body rotation (ω dt = 0.2) carrying the field q = x: trilinear interpolation is
    exact for both (linear) fields inside the grid, so the only error is the departure point's: the Euler
    trace's is ω² dt² r / 2 (radial), the midpoint rule's (``backtrace: rk2``) ω³ dt³ r / 6 (along the
    circle): for the 1/6 the midpoint velocity must be sampled where the rule says, half a step back."""
    from kegon.components.cloud import advection_kernels as A

    n, h, omega, dt = 24, 1.0, 1.0, 0.2
    c = n * h / 2
    u = np.zeros((n + 1, n, 5))
    v = np.zeros((n, n + 1, 5))
    w = np.zeros((n, n, 6))
    u[...] = -omega * ((np.arange(n) + 0.5) * h - c)[None, :, None]  # u = -ω (y - c) at (i h, (j+.5) h)
    v[...] = omega * ((np.arange(n) + 0.5) * h - c)[:, None, None]  # v = ω (x - c)
    x, y = np.meshgrid((np.arange(n) + 0.5) * h, (np.arange(n) + 0.5) * h, indexing="ij")
    q = np.repeat(x[:, :, None], 5, axis=2)
    exact = c + np.cos(omega * dt) * (x - c) + np.sin(omega * dt) * (y - c)  # x of the point rotated back
    inner = (np.hypot(x - c, y - c) < 0.4 * n * h) & (np.hypot(x - c, y - c) > 2 * h)
    errors = {}
    for name, kernel in (("euler", A.advect), ("midpoint", A.advect_midpoint)):
        out, scratch = np.empty_like(q), np.empty_like(q)
        kernel(q.size, q, *CELL, u, v, w, h, h, h, dt, False, np.ones_like(q), out, scratch, scratch, False)
        r = np.hypot(x - c, y - c)[inner]
        errors[name] = np.abs(out[:, :, 2][inner] - exact[inner]) / r
    assert np.allclose(errors["euler"].max(), (omega * dt) ** 2 / 2, rtol=0.05), errors["euler"].max()
    assert np.allclose(errors["midpoint"].max(), (omega * dt) ** 3 / 6, rtol=0.1), errors["midpoint"].max()


def test_advection_rotation_maccormack_more_accurate_and_orders():
    errors = {s: [_rotation_error(n, s) for n in (32, 64)] for s in ("semi-lagrangian", "maccormack")}
    sl, mc = errors["semi-lagrangian"], errors["maccormack"]
    assert mc[0] < 0.5 * sl[0] and mc[1] < 0.5 * sl[1]
    order_sl = math.log2(sl[0] / sl[1])
    order_mc = math.log2(mc[0] / mc[1])
    # at a fixed CFL, semi-Lagrangian's interpolation error per step O(h²) over O(1/h) steps: order 1
    # (measured 0.61 from 32 to 64, 0.75 from 64 to 128); MacCormack's is second order (1.73, 1.93)
    assert 0.4 < order_sl < 1.3, order_sl
    assert order_mc > 1.5, order_mc


@pytest.mark.slow
def test_advection_rotation_convergence_study():
    ns = (32, 64, 128)
    for scheme, lo in (("semi-lagrangian", 0.65), ("maccormack", 1.8)):
        errs = [_rotation_error(n, scheme) for n in ns]
        orders = [math.log2(errs[i] / errs[i + 1]) for i in range(len(ns) - 1)]
        assert orders[-1] > lo and orders[-1] >= orders[0] - 0.05, (scheme, errs, orders)


# ------------------------------------------------------------------------------------------------
# budget


@pytest.mark.parametrize("conserve", [True, False])
def test_cloud_budget_per_window(conserve):
    comp = _make({"cloud_lifetime": 2.0, "conserve_mass": conserve})
    values = _spray_inputs(up=6.0)
    values["spray_drag"] *= 0.25  # a gentle push (5 m s-2 forward, 7.5 up)
    values["buoyancy"][...] = 0.5
    total_out = 0.0
    for k in range(25):
        if k == 15:
            values["spray_count"][...] = 0.0  # the spray stops: the cloud drifts out and decays
        comp.set_inputs(values)
        comp.do_step(k * 0.5, 0.5)
        d = comp.diagnostics()
        expected = d["cloud_source"] - d["cloud_outflow"] - d["cloud_decay"] + d["cloud_advection_error"]
        scale = max(d["cloud_mass"], d["cloud_source"], 1e-30)
        assert abs(d["cloud_mass_change"] - expected) <= 1e-10 * scale, (k, d)
        assert d["cloud_source"] >= 0 and d["cloud_outflow"] >= 0 and d["cloud_decay"] >= 0
        total_out += d["cloud_outflow"]
        if conserve:
            assert d["cloud_advection_error"] == 0.0
            # semi-Lagrangian's own mass error at this sharp-edged source: measured up to 8.5 % a step
            assert abs(d["advection_mass_correction"]) < 0.15
    assert total_out > 0.0  # the rising cloud did leave through the top


@pytest.mark.parametrize("advection, tol", [("semi-lagrangian", 0.01), ("maccormack", 0.08)])
def test_outflow_matches_the_mass_carried_out(advection, tol):
    """A blob in a uniform wind through an empty box leaves entirely: Σ outflow = initial mass.

    Without the mass fix, what advection itself creates or destroys is reported apart (measured: 0.01 %
    semi-Lagrangian, 5 % MacCormack, whose limiter is not conservative)."""

    class Empty(SlabAndBox):
        def occupancy(self, grid):
            return np.zeros(grid.shape, bool)

    comp = _make({"cloud_lifetime": None, "conserve_mass": False, "advection": advection}, solid=Empty())
    state = comp.get_state()
    state["faces"][0][...] = 3.0
    x = comp.grid.centers(0)[:, None, None]
    y = comp.grid.centers(1)[None, :, None]
    z = comp.grid.centers(2)[None, None, :]
    state["density"][...] = np.exp(-((x - 25) ** 2 + (y - 10) ** 2 + (z - 10) ** 2) / (2 * 3.0**2))
    comp.set_state(state)
    mass0 = comp.mass()
    out, err = 0.0, 0.0
    for k in range(24):
        comp.set_inputs({})
        comp.do_step(k * 0.5, 0.5)
        d = comp.diagnostics()
        out += d["cloud_outflow"]
        err += d["cloud_advection_error"]
    assert comp.mass() < 1e-3 * mass0
    assert abs(out - mass0) < tol * mass0
    assert abs(err) < tol * mass0


# ------------------------------------------------------------------------------------------------
# viscosity


@pytest.mark.jit_off
def test_implicit_viscosity_spreads_like_the_heat_kernel_and_conserves_momentum():
    n = 64
    h = 1.0
    mac = MacGrid.from_fluid(np.ones((4, n, 4), bool), (h, h, h))
    faces = mac.zeros_faces()
    y = (np.arange(n) + 0.5) * h - n / 2
    s0 = 3.0
    faces[0][...] = np.exp(-(y**2) / (2 * s0**2))[None, :, None]
    nu, dt, steps = 1.0, 0.25, 16
    mom0 = faces[0].sum()
    for _ in range(steps):
        res = diffuse(mac, faces, nu, dt, skip_below=1e-4, tol=1e-10, max_iterations=500)
        assert not res.skipped and res.residual <= 1e-10
    assert abs(faces[0].sum() - mom0) < 1e-8 * mom0
    s2 = s0**2 + 2 * nu * dt * steps
    exact = s0 / math.sqrt(s2) * np.exp(-(y**2) / (2 * s2))
    assert np.abs(faces[0][1, :, 1] - exact).max() < 0.02
    # a negligible ν dt / h² skips the step cleanly and leaves the field alone
    before = [q.copy() for q in faces]
    res = diffuse(mac, faces, 1.5e-5, 0.01, skip_below=1e-4, tol=1e-10, max_iterations=500)
    assert res.skipped and all(np.array_equal(a, b) for a, b in zip(before, faces))


@pytest.mark.jit_off
def test_component_diagnostics_and_zero_input():
    comp = _make()
    comp.set_inputs({})
    comp.do_step(0.0, 0.1)
    d = comp.diagnostics()
    for key in (
        "cloud_mass",
        "max_divergence",
        "pressure_iterations",
        "pressure_residual",
        "cloud_outflow",
        "cloud_decay",
        "cloud_source",
    ):
        assert key in d
    assert d["cloud_mass"] == 0.0 and d["viscosity_skipped"] == 1.0
    outs = comp.get_outputs()
    assert outs["air_velocity"].dtype == np.float32 and not outs["air_velocity"].flags.writeable
    assert np.all(outs["air_velocity"] == 0)


@pytest.mark.jit_off
def test_sealed_air_pocket_is_treated_as_solid():
    """A hollow rock encloses air with no pressure reference: it joins the solid, the rest still solves."""

    class HollowRock(SlabAndBox):
        def occupancy(self, grid):
            occ = super().occupancy(grid)
            occ[10:16, 2:8, 3:9] = True
            occ[11:15, 3:7, 4:8] = False  # the sealed pocket: 4 x 4 x 4 cells
            return occ

    comp = _make({"pressure_tolerance": 1e-6}, solid=HollowRock())
    assert comp.diagnostics()["sealed_cells"] == 64
    assert np.all(comp.mac.fluid[11:15, 3:7, 4:8] == 0)
    values = _spray_inputs()
    values["spray_count"][11:15, 3:7, 4:8] = 5.0
    comp.set_inputs(values)
    comp.do_step(0.0, 0.2)
    d = comp.diagnostics()
    assert d["pressure_converged"] == 1.0 and d["pressure_residual"] <= 1e-6
    assert np.all(comp.get_outputs()["cloud_density"][11:15, 3:7, 4:8] == 0)


@pytest.mark.jit_off
def test_unconverged_pressure_is_reported_or_raised():
    from kegon.framework.core import SimulationError

    params = {"pressure_solver": "jacobi", "pressure_max_iterations": 10}
    comp = _make(params)
    comp.set_inputs(_spray_inputs())
    comp.do_step(0.0, 0.1)
    d = comp.diagnostics()
    assert d["pressure_converged"] == 0.0 and d["pressure_iterations"] == 10
    assert d["pressure_residual"] > comp.params.pressure_tolerance
    comp = _make({**params, "require_convergence": True})
    comp.set_inputs(_spray_inputs())
    with pytest.raises(SimulationError, match="pressure_max_iterations"):
        comp.do_step(0.0, 0.1)


# ------------------------------------------------------------------------------------------------
# the water's push on the air (step 1)


@pytest.mark.jit_off
def test_the_push_of_the_water_gives_the_air_exactly_its_momentum():
    """Step 1 alone: a force field f in cells away from solids and the box raises the air's momentum
    (ρ V Σ over faces) by Σ f V dt exactly, spray_drag explicitly and curtain_drag through
    Δu = f dt / (ρ + K dt), which for any K dt keeps the air's change below f dt / ρ."""
    comp = _make()
    g = comp.mac
    rng = np.random.default_rng(2)
    force = np.zeros((*SHAPE, 3))
    force[3:8, 2:8, 4:8] = rng.normal(0.0, 3.0, (5, 6, 4, 3))  # clear of the slab, box and faces
    rho, dt, vol = 1.2, 0.05, comp.grid.cell_volume
    for name, rate in (("spray_drag", 0.0), ("curtain_drag", 0.0), ("curtain_drag", 50.0)):
        comp.faces = comp.mac.zeros_faces()
        comp.set_inputs({name: force.astype(np.float32), "curtain_drag_rate": np.full(SHAPE, rate, np.float32)})
        comp._push(comp.faces, dt)
        air = np.array([rho * vol * q.sum() for q in comp.faces])
        want = force.astype(np.float32).astype(float).sum(axis=(0, 1, 2)) * vol * dt / (1.0 + rate * dt / rho)
        np.testing.assert_allclose(air, want, rtol=1e-10, atol=1e-10 * np.abs(want).sum())
        comp.forces.clear()
    assert g.open[0].min() == 0.0  # there are closed faces elsewhere


@pytest.mark.jit_off
def test_spray_velocity_rate_is_the_same_relaxation_for_any_window():
    """The paper's rule as a rate r: a spray voxel's faces approach the spray velocity by
    1 − exp(−r t) after time t, whether in one step or ten."""
    shape = SHAPE
    count = np.zeros(shape, np.float32)
    count[6:8, 4:6, 6:8] = 1.0
    velocity = np.zeros((*shape, 3), np.float32)
    velocity[6:8, 4:6, 6:8] = (0.0, 0.0, 2.0)
    values = []
    for steps in (1, 10):
        comp = _make({"spray_velocity_rate": 3.0, "pressure_solver": "cg"})
        comp.set_inputs({"spray_count": count, "spray_velocity": velocity})
        w = comp.faces[2]
        for _ in range(steps):
            K.blend_spray_velocity(
                w.size, w, 2, comp.count, comp.spray, -math.expm1(-3.0 * 0.2 / steps), comp.mac.open[2], *comp.spray_box
            )
        values.append(w[7, 5, 7])
    assert values[0] == pytest.approx(2.0 * (1 - math.exp(-0.6)), rel=1e-12)
    assert values[1] == pytest.approx(values[0], rel=1e-12)


def test_compile_loads_every_kernel_a_step_calls_and_leaves_the_state():
    """After compile(), steps with spray, buoyancy and both drags load no further kernel (nothing
    compiles mid-run), and compile() leaves the state as it was. 32³ runs the parallel builds on the
    fine grid and the serial ones on the multigrid's coarse levels. In a fresh process, so that
    kernels other tests loaded cannot hide one that compile() misses."""
    import subprocess
    import sys
    import textwrap

    script = textwrap.dedent("""
        import numpy as np
        from kegon.framework import numerics
        from kegon.framework.testing import loaded_kernels
        from kegon.components.cloud import advection_kernels, kernels, pressure_kernels
        from kegon.components.cloud.bench import make, scene_inputs

        for advection in ("semi-lagrangian", "maccormack"):
            comp = make(32, advection=advection)
            state = comp.get_state()
            comp.compile()
            after = comp.get_state()
            assert all(np.array_equal(a, b) for a, b in zip(state["faces"], after["faces"]))
            assert np.array_equal(state["density"], after["density"]) and comp.timings() == {}
            modules = (advection_kernels, kernels, pressure_kernels, numerics)
            before = loaded_kernels(*modules)
            values = scene_inputs(comp.grid)
            push = np.zeros((*comp.grid.shape, 3))
            push[10:20, 10:20, 5:25, 2] = -1.0      # N m-3, downward, where the curtain falls
            values.update(spray_drag=0.1 * push, curtain_drag=push, curtain_drag_rate=np.full(comp.grid.shape, 0.5))
            for k in range(3):
                comp.set_inputs(values)
                comp.do_step(0.05 * k, 0.05)
            assert comp.diagnostics()["pressure_iterations"] > 0
            loaded = loaded_kernels(*modules)
            assert loaded == before, {k: (before.get(k), v) for k, v in loaded.items() if before.get(k) != v}
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]


@pytest.mark.jit_off
def test_restriction_is_the_transpose_of_the_prolongation_on_every_level():
    """<R r, c> (fx fy fz) = <r, P c> between each multigrid level and the next, on fluid cells, for odd and
    even sizes and for axes coarsened or not (an anisotropic spacing semi-coarsens), to float32 round-off:
    the V-cycle's symmetry rests on it."""
    from kegon.components.cloud import pressure_kernels as PK

    rng = np.random.default_rng(5)
    fluid = rng.random((13, 10, 11)) > 0.15
    poisson = PoissonProblem(fluid, (1.0, 1.0, 2.5))  # z twice as coarse: the first level keeps it
    pairs = list(zip(poisson.levels[:-1], poisson.levels[1:]))
    assert {lv.factors[2] for lv, _ in pairs} == {1, 2} and len(pairs) >= 2
    for lv, coarse in pairs:
        r = np.where(lv.mdiag > 0, rng.standard_normal(lv.mdiag.shape), 0.0).astype(lv.mdiag.dtype)
        c = np.where(coarse.mdiag > 0, rng.standard_normal(coarse.mdiag.shape), 0.0).astype(lv.mdiag.dtype)
        rc, pc = np.zeros_like(c), np.zeros_like(r)
        PK.restrict(0, r, rc, coarse.mdiag, *lv.factors)
        PK.prolong_add(0, c, pc, lv.mdiag, *lv.factors)
        left = np.vdot(rc.astype(np.float64), c) * np.prod(lv.factors)
        right = np.vdot(r.astype(np.float64), pc)
        assert abs(left - right) <= 1e-5 * np.linalg.norm(r) * np.linalg.norm(pc), (lv.factors, left, right)


@pytest.mark.jit_off
@pytest.mark.parametrize("cuts", [[0, 9], [0, 4, 9], [0, 1, 2, 9], [0, 3, 4, 6, 9]])
def test_the_fused_pair_of_half_sweeps_equals_the_two_half_sweeps_for_any_chunks(cuts):
    """redblack_pair over chunks, run in either order, then sweep_planes on their edge planes: the same
    bits as a half sweep of one colour over every plane and then one of the other (chunks of one plane
    leave it whole to the edges)."""
    from kegon.components.cloud import pressure_kernels as PK

    rng = np.random.default_rng(6)
    fluid = rng.random((9, 7, 6)) > 0.2
    lv = PoissonProblem(fluid, (1.0, 1.0, 1.0)).levels[0]
    b = rng.standard_normal(lv.mdiag.shape).astype(lv.mdiag.dtype) * (lv.mdiag > 0)
    x0 = rng.standard_normal(lv.mdiag.shape).astype(lv.mdiag.dtype) * (lv.mdiag > 0)
    one = lv.mdiag.dtype.type(1.0)
    for first in (0, 1):
        expected = x0.copy()
        PK.redblack_sweep(0, expected, b, lv.minv, *lv.mc, first, one)
        PK.redblack_sweep(0, expected, b, lv.minv, *lv.mc, 1 - first, one)
        for order in (1, -1):  # a chunk may run before or after its neighbours
            x = x0.copy()
            for r0, r1 in list(itertools.pairwise(cuts))[::order]:
                PK.redblack_pair.build(r0, r1, x, b, lv.minv, *lv.mc, first, one)
            PK.sweep_planes(x, b, lv.minv, *lv.mc, 1 - first, one, PK.pair_edges(tuple(cuts)))
            assert np.array_equal(x, expected), (first, order)
    assert not np.array_equal(expected, x0)
