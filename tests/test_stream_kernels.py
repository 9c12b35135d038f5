"""Kernel properties of the stream's SPH (eqs 8–13): normalisation, wall integrals, pair antisymmetry,
momentum conservation of the pressure force, and the two-particle forces against their formulas."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from kegon.components.stream import kernels, neighbours

RE = 1.0
C_DENSITY = 315.0 / (64.0 * math.pi * RE**9)  # eq 8
C_GRAD = 45.0 / (math.pi * RE**6)  # eqs 9, 10


def neighbour_lists(pos):
    """Sort (3, n) positions by cells of r_e as the component does (neighbours.CellSearch) and count the
    blocks; returns the sort order, the sorted float32 positions and the search."""
    n = pos.shape[1]
    p32 = np.ascontiguousarray(pos, dtype=np.float32)
    search = neighbours.CellSearch(RE, p32.min(axis=1).astype(np.float64) - 0.5 * RE)
    kept, _ = search.sort(p32, n, np.zeros(n, np.int8))
    assert kept == n
    order = search.order[:n].copy()
    sorted_pos = np.ascontiguousarray(p32[:, order])
    search.find_blocks()
    return order, sorted_pos, search


def lattice(n, h):
    k = np.arange(-n, n + 1, dtype=np.float64) * h
    g = np.stack(np.meshgrid(k, k, k, indexing="ij"), 0).reshape(3, -1)
    return g


def density_of(pos, mass):
    """eq 11 densities and neighbour counts of (3, n) positions, in their original order."""
    n = pos.shape[1]
    order, sorted_pos, search = neighbour_lists(pos)
    rho = np.empty(n, np.float32)
    nn = np.empty(n, np.int32)
    kernels.density(n, sorted_pos, search.lists(), mass, RE, C_DENSITY, 1000.0, np.full(n, RE, np.float32), rho, nn)
    out_rho, out_nn = np.empty_like(rho), np.empty_like(nn)
    out_rho[order], out_nn[order] = rho, nn
    return out_rho, out_nn


def accel_of(pos, vel, rho, gas_k=100.0, rho0=1000.0, nu=0.0, mass=1.0):
    """eqs 12–14 accelerations (no gravity, drag or wall) of (3, n) particles, in their original order."""
    n = pos.shape[1]
    order, sorted_pos, search = neighbour_lists(pos)
    inv_rho = np.empty(n, np.float32)
    pressure = np.empty(n, np.float32)
    kernels.pressure_terms(rho[order].astype(np.float32), n, gas_k, rho0, inv_rho, pressure)
    acc = np.empty((3, n), np.float32)
    kernels.sph_acceleration(
        n,
        sorted_pos,
        np.ascontiguousarray(vel[:, order], dtype=np.float32),
        inv_rho,
        pressure,
        search.lists(),
        mass,
        RE,
        C_GRAD,
        nu,
        np.zeros(3),
        np.full(n, RE, np.float32),
        np.zeros((3, n), np.float32),
        acc,
    )
    out = np.empty((3, n))
    out[:, order] = acc
    return out


def test_density_kernel_integrates_to_one():
    """∫ W_d dV = 1: the eq 11 density at the centre of a fine lattice with m = h³ (tolerance 1e-3)."""
    h = RE / 10.0
    pos = lattice(10, h)
    rho, _ = density_of(pos, mass=h**3)
    centre = np.argmin(np.linalg.norm(pos, axis=0))
    assert rho[centre] == pytest.approx(1.0, abs=1e-3)


@pytest.mark.jit_off
def test_poly6_is_nonnegative_and_vanishes_at_the_support():
    """W_d ≥ 0, and a particle exactly r_e away adds nothing (compact support)."""
    pos = np.array([[0.0, RE, 0.5 * RE], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    rho, nn = density_of(pos[:, :2], mass=1.0)
    assert rho[0] == pytest.approx(C_DENSITY * RE**6, rel=1e-6) and nn[0] == 0 and nn[1] == 0
    rho, nn = density_of(pos[:, [0, 2]], mass=1.0)
    assert rho[0] > C_DENSITY * RE**6 and nn[0] == 1


@pytest.mark.jit_off
@pytest.mark.parametrize("d", [0.0, 0.25, 0.6, 0.95])
def test_wall_integrals_match_quadrature(d):
    """Ψ(d) (share of ∫W_d beyond a plane) and Φ(d) (∫ of the spiky W_p over the plane) against
    midpoint quadrature (tolerance 2e-3)."""
    h = RE / 60.0
    k = (np.arange(-60, 60) + 0.5) * h
    z = k[k < -d * RE]
    X, Y, Z = np.meshgrid(k, k, z, indexing="ij")
    r2 = X**2 + Y**2 + Z**2
    psi = np.sum(C_DENSITY * np.clip(RE**2 - r2, 0, None) ** 3) * h**3
    assert kernels.wall_density_fraction(d * RE, RE) == pytest.approx(psi, abs=2e-3)
    X, Y = np.meshgrid(k, k, indexing="ij")
    r = np.sqrt(X**2 + Y**2 + (d * RE) ** 2)
    phi = np.sum(15.0 / (math.pi * RE**6) * np.clip(RE - r, 0, None) ** 3) * h**2
    assert kernels.wall_pressure_integral(d * RE, RE) == pytest.approx(phi, abs=2e-3 * C_GRAD)
    assert kernels.wall_density_fraction(0.0, RE) == pytest.approx(0.5, abs=1e-12)


@pytest.mark.jit_off
def test_pair_pressure_force_is_antisymmetric_and_matches_eq12():
    """Two particles: m a_i = −m a_j (gradient antisymmetry, eq 12's averaged pressure), and the push
    equals m (p_i + p_j) c q² / (2 ρ_i ρ_j) along r_ij."""
    r = 0.4
    pos = np.array([[r, 0.0], [0.0, 0.0], [0.0, 0.0]])
    rho = np.array([1010.0, 1030.0])
    k, rho0 = 100.0, 1000.0
    acc = accel_of(pos, np.zeros((3, 2)), rho, gas_k=k, rho0=rho0)
    p = k * (rho - rho0)
    expected = (p[0] + p[1]) * C_GRAD * (RE - r) ** 2 / (2 * rho[0] * rho[1])
    assert acc[0, 0] == pytest.approx(expected, rel=1e-5)
    assert acc[0, 0] + acc[0, 1] == pytest.approx(0.0, abs=1e-6 * expected)
    assert np.all(acc[1:] == 0.0)


@pytest.mark.jit_off
def test_pair_viscosity_matches_eq13():
    """Two particles with relative velocity: a_i = ν m (u_j − u_i)/ρ_j ∇²W_v (eq 13 with eq 10)."""
    r, nu = 0.3, 0.7
    pos = np.array([[0.0, r], [0.0, 0.0], [0.0, 0.0]])
    vel = np.array([[0.0, 0.0], [1.0, -1.0], [0.0, 0.0]])
    rho = np.array([990.0, 995.0])  # below ρ0: no pressure
    acc = accel_of(pos, vel, rho, nu=nu)
    assert acc[1, 0] == pytest.approx(nu * (-2.0) / rho[1] * C_GRAD * (RE - r), rel=1e-5)
    assert acc[1, 1] == pytest.approx(nu * (+2.0) / rho[0] * C_GRAD * (RE - r), rel=1e-5)


@pytest.mark.jit_off
def test_pressure_force_conserves_momentum():
    """A random cloud with random densities: Σ_i m a_i = 0 (pressure forces cancel in pairs), to
    float32 round-off relative to Σ |a_i|."""
    rng = np.random.default_rng(3)
    pos = rng.uniform(0.0, 2.0 * RE, size=(3, 300))
    rho = rng.uniform(1000.0, 1100.0, size=300)
    acc = accel_of(pos, np.zeros((3, 300)), rho)
    total = np.abs(acc).sum()
    assert total > 0
    assert np.all(np.abs(acc.sum(axis=1)) <= 2e-5 * total)


@pytest.mark.jit_off
def test_uniform_lattice_interior_feels_no_net_force():
    """Σ_j ∇W_p = 0 in a uniform lattice: with equal pressure everywhere the interior is unforced."""
    h = RE / 2.1
    pos = lattice(4, h)
    rho = np.full(pos.shape[1], 1050.0)
    acc = accel_of(pos, np.zeros_like(pos), rho)
    centre = np.argmin(np.linalg.norm(pos, axis=0))
    pair_scale = 100.0 * 50.0 * C_GRAD / 1050.0**2
    assert np.all(np.abs(acc[:, centre]) < 1e-4 * pair_scale)
    assert np.abs(acc).max() > 1e-2 * pair_scale  # the skin is pushed: the test can fail


@pytest.mark.jit_off
def test_lattice_mass_calibration():
    """The lattice sum used for the parcel mass equals a brute-force sum over the lattice."""
    ratio = 2.1
    g = lattice(3, 1.0)
    r2 = (g**2).sum(axis=0)
    assert kernels.lattice_kernel_sum(ratio) == pytest.approx(np.sum(np.clip(ratio**2 - r2, 0, None) ** 3))


@pytest.mark.jit_off
@pytest.mark.parametrize(
    "threads",
    [
        False,
        pytest.param(
            True,
            marks=pytest.mark.skipif(numba.config.DISABLE_JIT, reason="JIT off: a kernel runs in one chunk"),
        ),
    ],
)
def test_cell_list_sums_equal_brute_force_float64(threads, monkeypatch):
    """Density (eq 11) and acceleration (eqs 12–16) of the component, with its cell list, sorting and
    wall terms, against a float64 brute-force evaluation over all pairs (rel. 1e-4 of the scale)."""
    from kegon.components.stream import SPHStream
    from kegon.components.stream.standin import BoxCavity
    from kegon.framework.core import Context

    rng = np.random.default_rng(5)
    solid = BoxCavity(size=(4.0, 3.0, 6.0))
    comp = SPHStream(SPHStream.Parameters(spacing=0.25, flow_rate=0.0, viscosity=0.3, sound_speed=20.0), "s")
    comp.setup(Context("s", np.random.default_rng(0), 0.01, inputs={"solid": solid}))
    for kernel in kernels.THREADED + neighbours.THREADED:  # every threaded kernel in one chunk, or on threads
        monkeypatch.setattr(kernel, "parallel_from", 0 if threads else 10**9)
    idx = np.stack(np.meshgrid(np.arange(16), np.arange(12), np.arange(12), indexing="ij"), -1).reshape(-1, 3)
    pos = (idx + 0.5) * 0.25 * 0.97 + rng.normal(0.0, 0.02, size=idx.shape)  # compressed, jittered
    comp.add_particles(pos, rng.normal(0.0, 0.5, size=pos.shape))
    x = comp.pos.astype(np.float64)
    u = comp.vel.astype(np.float64)
    re, m = comp.re, comp.mass
    d = x[:, :, None] - x[:, None, :]
    r = np.sqrt((d**2).sum(axis=0))
    inside = r < re
    wd, wn = comp.store.live("wall_d").astype(np.float64), comp.store.live("wall_n").astype(np.float64)
    rho = m * comp.c_density * np.where(inside, re**2 - r**2, 0.0) ** 3
    rho = rho.sum(axis=1) + 1000.0 * np.array([kernels.wall_density_fraction(float(v), re) for v in wd])
    np.testing.assert_allclose(comp.rho, rho, rtol=1e-5)
    rho = comp.rho.astype(np.float64)
    p = comp.gas_k * np.maximum(rho - 1000.0, 0.0)
    pair = inside & (r > 0)
    q = np.where(pair, re - r, 0.0)
    rs = np.where(pair, r, 1.0)
    f = -(p[:, None] + p[None, :]) / (2 * rho[None, :]) * comp.c_grad * q**2 / rs  # ∇p_i pair factor
    grad_p = m * (f[None] * -d).sum(axis=2) * -1.0
    lap = (
        comp.params.viscosity
        * m
        * comp.c_grad
        * ((u[:, None, :] - u[:, :, None]) / rho[None, None, :] * q[None]).sum(axis=2)
    )
    speed = np.linalg.norm(u, axis=0)
    wall = p / rho * np.array([kernels.wall_pressure_integral(float(v), re) for v in wd]) * wn
    acc = -grad_p / rho + lap + comp.gravity[:, None] - comp.drag_k * speed * u + wall
    scale = np.abs(acc).max()
    assert np.abs(comp.acc - acc).max() <= 1e-4 * scale


# -- the neighbour search -----------------------------------------------------------------------------


@pytest.mark.jit_off
def test_every_neighbour_is_in_its_cells_block():
    """A random cloud with a dense clump, cut into lines of cells (as the pair passes do): for every
    particle, each other particle within r_e is in its cell's range of the line's buffer (brute force in
    float64); the range holds each particle of the cell's 27-cell block once (the block count) and
    padding to whole vectors; the widest block is the largest count."""
    rng = np.random.default_rng(7)
    pos = np.concatenate([rng.uniform(0.0, 4.0 * RE, (3, 300)), rng.normal(2.0 * RE, 0.2 * RE, (3, 100))], axis=1)
    _order, sorted_pos, search = neighbour_lists(pos)
    x = sorted_pos.astype(np.float64)
    near = np.sqrt(((x[:, :, None] - x[:, None, :]) ** 2).sum(axis=0)) < RE
    cells, n_occ, cell_start, dims, counts, widest = search.lists()
    runs = np.zeros((9 * neighbours.MAX_LAYERS, 2), np.int64)
    layer_start = np.zeros(neighbours.MAX_LAYERS + 1, np.int64)
    buf = np.full((3, neighbours.MAX_LAYERS * (widest + neighbours.LANES)), -1.0, np.float32)
    index = np.tile(np.arange(pos.shape[1], dtype=np.float32), (3, 1))  # exact in float32 below 2^24
    q, lines = 0, 0
    while q < n_occ:
        end = neighbours.line_end(cells, q, n_occ, dims[0])
        i_lo, layers = neighbours.line_runs(cells[q], cells[end - 1], cell_start, dims, runs)
        neighbours.copy_positions(index, runs, layers, buf, layer_start)
        for r, c in enumerate(cells[q:end], q):
            a, b = neighbours.layer_range(c, i_lo, dims[0], layer_start)
            assert (b - a) % neighbours.LANES == 0
            block = buf[0, a:b]
            own = block[block != neighbours.FAR].astype(np.int64)
            assert len(own) == counts[r] and len(set(own.tolist())) == len(own)
            for i in range(cell_start[c], cell_start[c + 1]):
                assert set(np.flatnonzero(near[i])) <= set(own.tolist()), i
        q, lines = end, lines + 1
    assert 1 < lines < n_occ  # some lines hold several cells
    assert widest == counts[:n_occ].max()
    assert search.pairs_total() == sum(
        (cell_start[c + 1] - cell_start[c]) * counts[q] for q, c in enumerate(cells[:n_occ])
    )


@pytest.mark.jit_off
@pytest.mark.parametrize("m", [0, 1, 7, 8, 13])
def test_the_force_buffer_is_padded_with_particles_whose_terms_are_exact_zeros(m):
    """pad_to_lanes fills the force buffer up to whole vectors of LANES with particles far away and 1/ρ =
    p = 0; eq 12's and eq 13's terms of a particle near the block against them (as the force loop
    computes them, in float32) are exactly 0, and nothing past the padding is written."""
    lanes = neighbours.LANES
    buf = np.full((8, m + lanes + 1), 7.0, np.float32)
    whole = neighbours.pad_to_lanes(buf, m)
    assert whole % lanes == 0 and m <= whole < m + lanes
    pad = buf[:, m:whole]
    assert np.all(pad[:3] == neighbours.FAR) and np.all(pad[3:] == 0.0)
    assert np.all(buf[:, :m] == 7.0) and np.all(buf[:, whole:] == 7.0)
    re, xi, p_i = np.float32(RE), np.float32(3.0), np.float32(2.5e4)
    dx = xi - pad[0]
    r2 = 3 * dx * dx + np.float32(1e-12) * re * re
    assert np.all(np.isfinite(r2))
    r = r2 / np.sqrt(r2)
    q = np.maximum(re - r, np.float32(0.0))
    assert np.all(-(p_i + pad[7]) * pad[6] * q * q / np.sqrt(r2) * dx == 0.0)
    assert np.all(q * pad[6] * (pad[3] - np.float32(1.0)) == 0.0)


@pytest.mark.jit_off
def test_the_sort_moves_nothing_while_no_particle_changes_cell():
    """The counting sort starts from the previous order: sorted particles that keep their cells are not
    moved; a particle that crosses a cell face is; removing the last particles moves nothing."""
    rng = np.random.default_rng(2)
    pos = rng.uniform(0.0, 5.0 * RE, (3, 200)).astype(np.float32)
    search = neighbours.CellSearch(RE, np.zeros(3))
    fate = np.zeros(200, np.int8)
    kept, moved = search.sort(pos, 200, fate)
    assert kept == 200 and moved
    pos = np.ascontiguousarray(pos[:, search.order[:200]])
    assert search.sort(pos, 200, fate) == (200, False)
    nudged = pos.copy()
    nudged[:, 0] += 1e-3 * RE  # stays inside its cell unless it sits at a face
    inside = np.all(np.floor(nudged / RE) == np.floor(pos / RE), axis=0)
    assert inside[0] and search.sort(nudged, 200, fate) == (200, False)
    assert np.any(np.floor(pos[:, 0] / RE) != np.floor(pos[:, -1] / RE))
    pos[:, 0] = pos[:, -1]  # particle 0 moves into the last particle's cell
    assert search.sort(pos, 200, fate)[1]
    fate[-5:] = kernels.BASIN
    assert search.sort(np.ascontiguousarray(pos[:, search.order[:200]]), 200, fate) == (195, False)


@pytest.mark.jit_off
def test_signed_distance_sample_and_its_gradient():
    """numerics.sample_scalar_gradient: the value is sample_scalar's (clamped), and the gradient is the
    derivative of the trilinear interpolant (central differences inside a cell, tolerance 1e-9), that of
    the outer cell beyond the outer centres, and 0 along an axis of one centre."""
    from kegon.framework import numerics

    rng = np.random.default_rng(4)
    field = rng.normal(size=(4, 5, 3))
    lo, inv_h = np.array([1.0, -2.0, 0.5]), np.array([2.0, 1.0, 4.0])
    for p in rng.uniform([1.0, -2.0, 0.5], [3.0, 3.0, 1.25], (20, 3)):
        v, gx, gy, gz = numerics.sample_scalar_gradient(field, *p, lo, inv_h)
        assert v == pytest.approx(numerics.sample_scalar(field, *p, lo, inv_h, True), abs=1e-12)
        s = (p - lo) * inv_h - 0.5
        if np.all((s > 0) & (s < np.array(field.shape) - 1)):  # inside the centres: a smooth polynomial
            for a, g in enumerate((gx, gy, gz)):
                e = np.zeros(3)
                e[a] = 1e-6 / inv_h[a]
                up = numerics.sample_scalar(field, *(p + e), lo, inv_h, True)
                down = numerics.sample_scalar(field, *(p - e), lo, inv_h, True)
                assert g == pytest.approx((up - down) / (2 * e[a]), abs=1e-6 * (1 + abs(g)))
    beyond = numerics.sample_scalar_gradient(field, 0.0, -3.0, 0.0, lo, inv_h)  # below every first centre
    inside = numerics.sample_scalar_gradient(
        field, lo[0] + 0.5 / inv_h[0], lo[1] + 0.5 / inv_h[1], lo[2] + 0.5 / inv_h[2], lo, inv_h
    )
    assert beyond[0] == pytest.approx(field[0, 0, 0]) and beyond[1:] == pytest.approx(inside[1:])
    flat = numerics.sample_scalar_gradient(field[:, :, :1], 2.0, 0.0, 0.7, lo, inv_h)
    assert flat[3] == 0.0 and flat[1] != 0.0


@pytest.mark.jit_off
def test_work_cuts_give_chunks_of_equal_work_within_one_row():
    """neighbours.work_cuts: the chunks cover the rows in order, and each holds the total work over the
    chunk count to within the largest row's work (rows of very unequal work, and rows of none)."""
    rng = np.random.default_rng(3)
    work = rng.pareto(1.5, 500).astype(np.int64) * 10
    work[100:200] = 0
    prefix = np.concatenate([[0], np.cumsum(work)])
    for parts in (1, 2, 3, 7):
        cuts = neighbours.work_cuts(prefix, len(work), parts)
        assert cuts[0] == 0 and cuts[-1] == len(work) and np.all(np.diff(cuts) >= 0)
        chunk = np.diff(prefix[cuts])
        assert chunk.sum() == prefix[-1]
        assert np.all(np.abs(chunk - prefix[-1] / parts) <= work.max()), (parts, chunk)
    assert list(neighbours.work_cuts(np.zeros(5, np.int64), 4, 2)) == [0, 0, 4]  # no work: one chunk takes all


@pytest.mark.jit_off
def test_wall_distance_skips_only_cells_where_the_sampled_distance_exceeds_the_reach():
    """kernels.far_cells flags an interpolation cell when all its corners are ≥ reach; wall_distance then
    stores the reach and a zero normal. Everywhere else it is the full trilinear sample; where it
    skipped, the full sample is indeed ≥ reach (points inside, outside and beyond the grid)."""
    rng = np.random.default_rng(8)
    centres = [np.arange(n) + 0.5 for n in (9, 7, 8)]
    x, y, z = np.meshgrid(*centres, indexing="ij")
    sdf = (np.sqrt((x - 3.0) ** 2 + (y - 4.0) ** 2 + (z - 2.0) ** 2) - 2.0).astype(np.float32)
    lo, inv_h, reach = np.zeros(3), np.ones(3), 1.5
    far = kernels.far_cells(sdf, reach)
    assert far.shape == (8, 6, 7) and 0 < far.sum() < far.size
    pos = rng.uniform(-1.0, 10.0, (3, 2000)).astype(np.float32)
    d, nrm = np.zeros(2000, np.float32), np.zeros((3, 2000), np.float32)
    d_all, nrm_all = d.copy(), nrm.copy()
    kernels.wall_distance(0, pos, 2000, sdf, far, reach, lo, inv_h, d, nrm)
    kernels.wall_distance(0, pos, 2000, sdf, np.zeros_like(far), reach, lo, inv_h, d_all, nrm_all)
    skipped = d == np.float32(reach)
    assert 100 < skipped.sum() < 1900
    assert np.all(d_all[skipped] >= np.float32(reach)) and np.all(nrm[:, skipped] == 0.0)
    np.testing.assert_array_equal(d[~skipped], d_all[~skipped])
    np.testing.assert_array_equal(nrm[:, ~skipped], nrm_all[:, ~skipped])


@pytest.mark.jit_off
def test_the_reaction_deposit_adds_in_parcel_order_as_numpy_does():
    """deposit_reaction keeps a run's sums in registers: the same additions in parcel order as numpy's
    unbuffered ``subtract.at``/``add.at`` (bit for bit), with runs of one cell, cells met again after
    others, and parcels outside the grid skipped."""
    rng = np.random.default_rng(3)
    shape, lo, inv_h = (4, 3, 5), np.zeros(3), np.ones(3)
    cells = np.repeat(rng.integers(0, 60, 40), rng.integers(1, 9, 40))  # runs, and cells met again
    n = cells.size
    i, rest = np.divmod(cells, 15)
    j, k = np.divmod(rest, 5)
    pos = (np.stack([i, j, k]) + rng.uniform(0.05, 0.95, (3, n))).astype(np.float32)
    pos[:, ::11] = -1.0  # outside: skipped
    a_drag = rng.normal(0.0, 3.0, (3, n)).astype(np.float32)
    rate = rng.uniform(0.0, 2.0, n).astype(np.float32)
    weight = 0.37
    momentum, rate_sum = rng.normal(size=(*shape, 3)), rng.normal(size=shape)
    want_m, want_r = momentum.copy().reshape(-1, 3), rate_sum.copy().ravel()
    inside = np.ones(n, bool)
    inside[::11] = False
    for a in range(3):
        np.subtract.at(want_m[:, a], cells[inside], weight * a_drag[a, inside].astype(np.float64))
    np.add.at(want_r, cells[inside], weight * rate[inside].astype(np.float64))
    touched, listed = np.zeros(60, np.int8), np.full(60, -1, np.int64)
    listed[0], touched[7] = 7, 1  # a cell listed by an earlier call of the window
    count = kernels.deposit_reaction(pos, n, a_drag, rate, weight, lo, inv_h, momentum, rate_sum, touched, listed, 1)
    assert momentum.reshape(-1, 3).tobytes() == want_m.tobytes() and rate_sum.ravel().tobytes() == want_r.tobytes()
    met = list(dict.fromkeys([7, *cells[inside].tolist()]))  # each cell once, in the order first met
    assert count == len(met) and listed[:count].tolist() == met
    assert np.flatnonzero(touched).tolist() == sorted(met)


@pytest.mark.jit_off
def test_the_window_sums_are_cleared_and_averaged_in_the_listed_cells_only():
    """clear_cells and cell_means visit the cells deposit_reaction listed: after them the sums are zero
    everywhere and the means are those of numpy's dense multiply (float64 product, rounded once)."""
    rng = np.random.default_rng(5)
    momentum, rate_sum = np.zeros((50, 3)), np.zeros(50)
    listed, touched = np.array([3, 41, 17, 0, 0]), np.zeros(50, np.int8)
    touched[[3, 41, 17]] = 1
    momentum[[3, 41, 17]] = rng.normal(size=(3, 3)) * 1e5
    rate_sum[[3, 41, 17]] = [1.5, -0.0, 2e-7]
    per = 1.0 / 3.0
    want_m = np.multiply(momentum, per, out=np.empty(momentum.shape, np.float32), casting="same_kind")
    want_r = np.multiply(rate_sum, per, out=np.empty(rate_sum.shape, np.float32), casting="same_kind")
    out_m, out_r = np.zeros((50, 3), np.float32), np.zeros((50, 1), np.float32)
    kernels.cell_means(listed, 3, momentum, per, out_m)
    kernels.cell_means(listed, 3, rate_sum.reshape(50, 1), per, out_r)
    assert out_m.tobytes() == want_m.tobytes() and out_r.ravel().tobytes() == want_r.tobytes()  # -0 too
    assert kernels.clear_cells(listed, 3, touched, momentum, rate_sum) == 0
    assert not momentum.any() and not rate_sum.any() and not touched.any()
    assert not np.signbit(rate_sum).any()  # +0, as a fresh array
