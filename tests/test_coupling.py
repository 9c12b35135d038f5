"""Coupling schemes on two linear ODEs split across two components (exact answer: a matrix exponential).

left  --x-->  right      dx/dt = -x + 0.5 y
left <--y--   right      dy/dt = -x - 0.5 y     (order [left, right]: the y edge is lagged)
"""

import numpy as np
import pytest
from conftest import toy_pair

from kegon.framework import api
from kegon.framework.scheduler import Simulation

A = np.array([[-1.0, 0.5], [-1.0, -0.5]])


def exact(t):
    w, v = np.linalg.eig(A * t)
    return (v @ np.diag(np.exp(w)) @ np.linalg.inv(v)).real @ np.array([1.0, 0.0])


def final_error(window, scheme, hold="constant"):
    setup = api.load(toy_pair(window=window, scheme=scheme, hold=hold))
    sim = Simulation(setup.scenario, setup.plan)
    sim.setup()
    sim.run()
    x = np.array([float(sim.published["left"]["x"]), float(sim.published["right"]["x"])])
    return float(np.abs(x - exact(2.0)).max()), sim


WINDOWS = (0.1, 0.05, 0.025)


@pytest.mark.parametrize("scheme", ["gauss-seidel", "jacobi"])
def test_explicit_schemes_converge_at_first_order(scheme):
    errors = [final_error(w, scheme)[0] for w in WINDOWS]
    ratios = [errors[i] / errors[i + 1] for i in range(len(errors) - 1)]
    assert all(1.8 < r < 2.2 for r in ratios), (errors, ratios)  # first order: halving the window halves the error


def test_implicit_with_linear_inputs_converges_at_second_order():
    errors = [final_error(w, "implicit", hold="linear")[0] for w in WINDOWS]
    ratios = [errors[i] / errors[i + 1] for i in range(len(errors) - 1)]
    assert all(3.7 < r < 4.3 for r in ratios), (errors, ratios)


def test_schemes_give_measurably_different_errors():
    gs, jac, imp = (final_error(0.05, s, hold="linear")[0] for s in ("gauss-seidel", "jacobi", "implicit"))
    # measured: jacobi 2.5e-2 > gauss-seidel 3.7e-3 > implicit 1.9e-4
    assert jac > 3 * gs > 3 * 3 * imp


def test_implicit_reports_iterations_and_converged_residual():
    _, sim = final_error(0.05, "implicit")
    assert sim.record.iterations >= 2
    assert sim.record.residual < 1e-12


def test_implicit_with_zero_tolerance_stops_at_max_iterations():
    data = toy_pair(window=0.1, end=0.2, scheme="implicit")
    data["coupling"]["max_iterations"] = 3
    data["coupling"]["tolerance"] = 1e-300
    setup = api.load(data)
    sim = Simulation(setup.scenario, setup.plan)
    sim.setup()
    sim.run()
    assert sim.record.iterations == 3 and sim.record.residual > 0


def test_time_comes_from_an_integer_clock():
    setup = api.load(toy_pair(window=0.1, end=3.0))
    sim = Simulation(setup.scenario, setup.plan)
    sim.setup()
    seen = []
    for _ in range(30):
        sim.step_window()
        seen.append(sim.t)
    assert seen == [k * 0.1 for k in range(1, 31)]  # k * window, never accumulated t += dt
    acc = 0.0
    for _ in range(30):
        acc += 0.1
    assert acc != seen[-1]  # accumulation would have drifted here


def test_substeps_divide_the_window():
    data = toy_pair(window=0.1, end=0.2)
    data["components"]["left"]["params"]["max_step"] = 0.03
    setup = api.load(data)
    sim = Simulation(setup.scenario, setup.plan)
    sim.setup()
    rec = sim.step_window()
    assert rec.substeps == {"left": 4, "right": 1}  # ceil(0.1 / 0.03) = 4 substeps of 0.025 s


def test_substepping_matches_the_exact_solution_of_one_component():
    # left alone with a constant input: exact integration is independent of substeps
    data = toy_pair(window=0.1, end=1.0, scheme="jacobi")
    data["components"]["left"]["params"]["max_step"] = 0.01
    e_fine = final_error_data(data)
    data["components"]["left"]["params"]["max_step"] = None
    e_coarse = final_error_data(data)
    assert e_fine == pytest.approx(e_coarse, rel=1e-9)


def final_error_data(data):
    setup = api.load(data)
    sim = Simulation(setup.scenario, setup.plan)
    sim.setup()
    sim.run()
    return float(sim.published["left"]["x"])
