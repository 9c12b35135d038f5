"""atmosphere.vapor-density: eq 30 at hand-computed values, the hydrostatic column, eq 31 and the
balanced buoyancy, extremes and errors."""

from __future__ import annotations

import numpy as np
import pydantic
import pytest

from kegon.components.atmosphere import (
    VaporDensityAtmosphere,
    ambient_column,
    moist_air_density,
    saturation_vapor_pressure,
)
from kegon.framework.core import Context, Grid, SimulationError
from kegon.framework.testing import check_component

Params = VaporDensityAtmosphere.Parameters
R_EQ30 = 101325.0 / (1.293 * 273.15)  # J kg-1 K-1: the gas constant eq 30 implies for dry air
G = 9.81
pytestmark = pytest.mark.jit_off  # formulas and kernels on columns of a few cells: the JIT-off tier


def make(grid, **params):
    comp = VaporDensityAtmosphere(Params(**params))
    comp.setup(Context("atmosphere", np.random.default_rng(0), 0.01, inputs={"cloud_grid": grid}))
    return comp


SMALL = Grid.over_box((0, 0, 0), (40, 30, 200), (4, 3, 20))


def test_eq30_against_hand_values():
    assert moist_air_density(20.0, 1013.25, 0.0) == pytest.approx(1.293 * 273.15 / 293.15, rel=1e-14)
    assert moist_air_density(20.0, 1013.25, 23.4) == pytest.approx(
        1.293 * 273.15 / 293.15 * (1 - 0.378 * 23.4 / 1013.25), rel=1e-14
    )
    assert moist_air_density(0.0, 1013.25, 0.0) == pytest.approx(1.293, rel=1e-14)
    # through the component: the surface values hold at the single cell centre z = 5 m
    one = Grid.over_box((0, 0, 0), (10, 10, 10), (2, 2, 1))
    for model in ("paper", "balanced"):
        comp = make(
            one,
            buoyancy_model=model,
            surface_temperature=20.0,
            surface_pressure=1013.25,
            surface_vapor_pressure=23.4,
            surface_height=5.0,
        )
        rho = comp.get_outputs()["air_density"]
        assert np.allclose(rho, 1.293 * 273.15 / 293.15 * (1 - 0.378 * 23.4 / 1013.25), rtol=1e-7, atol=0)


def test_saturation_vapor_pressure_against_tables():
    # saturation over liquid water (standard tables): 0 degC 6.112 hPa, 20 degC 23.39, 50 degC 123.4
    for t, ref in ((0.0, 6.112), (20.0, 23.39), (50.0, 123.4)):
        assert saturation_vapor_pressure(t) == pytest.approx(ref, rel=5e-3)


@pytest.mark.parametrize("lapse", [0.0, 0.0065, -0.01, 1e-9])
def test_hydrostatic_pressure_profile(lapse):
    z = np.linspace(0.0, 3000.0, 301)
    t_c, p, e, _rho = ambient_column(z, 15.0, 1000.0, 0.0, lapse, 0.0, G)
    t_s = 288.15
    assert np.allclose(t_c, 15.0 - lapse * z, rtol=0, atol=1e-12)
    if lapse == 0.0:
        analytic = 1000.0 * np.exp(-G * z / (R_EQ30 * t_s))  # isothermal
    else:
        analytic = 1000.0 * (1.0 - lapse * z / t_s) ** (G / (R_EQ30 * lapse))  # constant lapse rate
    assert np.allclose(p, analytic, rtol=1e-9 if lapse != 1e-9 else 1e-6, atol=0)
    assert np.all(e == 0.0)
    # hydrostatic balance with eq 30's density: dp/dz = -rho g (centred differences, hPa -> Pa)
    dpdz = np.diff(p) * 100.0 / np.diff(z)
    rho_mid = moist_air_density(0.5 * (t_c[1:] + t_c[:-1]), np.sqrt(p[1:] * p[:-1]), 0.0)
    assert np.allclose(dpdz, -rho_mid * G, rtol=1e-6)


def test_moist_column_keeps_the_mixing_ratio_and_balance():
    z = np.linspace(0.0, 500.0, 51)
    t_c, p, e, _rho = ambient_column(z, 25.0, 1013.25, 20.0, 0.0065, 0.0, G)
    assert np.allclose(e / p, 20.0 / 1013.25, rtol=1e-14)
    dpdz = np.diff(p) * 100.0 / np.diff(z)
    rho_mid = moist_air_density(0.5 * (t_c[1:] + t_c[:-1]), np.sqrt(p[1:] * p[:-1]), np.sqrt(e[1:] * e[:-1]))
    assert np.allclose(dpdz, -rho_mid * G, rtol=1e-6)


def test_balanced_model_gives_no_buoyancy_without_cloud():
    comp = make(SMALL, buoyancy_model="balanced", lapse_rate=0.0065)
    assert np.all(comp.get_outputs()["buoyancy"] == 0.0)
    for cloud in (np.zeros(SMALL.shape, np.float32), np.full(SMALL.shape, -3.0, np.float32)):
        comp.set_inputs({"cloud_density": cloud})
        comp.do_step(0.0, 0.01)
        out = comp.get_outputs()
        assert np.all(out["buoyancy"] == 0.0)
        _, _, _, rho = comp.column()
        assert np.allclose(out["air_density"], rho[None, None, :].astype(np.float32), rtol=0, atol=0)


def test_balanced_model_in_a_cloud():
    comp = make(
        SMALL,
        buoyancy_model="balanced",
        surface_temperature=15.0,
        surface_vapor_pressure=8.0,
        saturation_cloud_density=500.0,
    )
    cloud = np.zeros(SMALL.shape, np.float32)
    cloud[1, 1, 3] = 2000.0  # saturated (fraction clipped to 1)
    cloud[2, 1, 3] = 250.0  # half way
    comp.set_inputs({"cloud_density": cloud})
    comp.do_step(0.0, 0.01)
    out = comp.get_outputs()
    t_c, p, e, rho_a = comp.column()
    k = 3
    e_sat = saturation_vapor_pressure(t_c[k])
    for i, f in ((1, 1.0), (2, 0.5)):
        rho_v = moist_air_density(t_c[k], p[k], e[k] + f * (e_sat - e[k]))
        assert out["air_density"][i, 1, k] == pytest.approx(rho_v, rel=1e-6)
        assert out["buoyancy"][i, 1, k] == pytest.approx(G * (rho_a[k] - rho_v) / rho_v, rel=1e-5)
    assert out["buoyancy"][1, 1, k] > out["buoyancy"][2, 1, k] > 0.0  # moist air is lighter: it rises
    assert np.count_nonzero(out["buoyancy"]) == 2
    # cloud air colder than the ambient sinks
    cold = make(SMALL, buoyancy_model="balanced", cloud_temperature_offset=-2.0)
    cold.set_inputs({"cloud_density": cloud})
    cold.do_step(0.0, 0.01)
    assert cold.get_outputs()["buoyancy"][1, 1, k] < 0.0


def test_liquid_water_weighs_the_air_down():
    """The balanced model with the input liquid_water L [kg m-3]: the voxel weighs ρ + L, so b = −g L / (ρ + L)
    without cloud, and the moist density plus L inside a cloud; the default temperature offset is 0."""
    assert Params().cloud_temperature_offset == 0.0
    comp = make(SMALL, buoyancy_model="balanced", surface_temperature=15.0, surface_vapor_pressure=8.0)
    cloud = np.zeros(SMALL.shape, np.float32)
    cloud[1, 1, 3] = 2000.0
    liquid = np.zeros(SMALL.shape, np.float32)
    liquid[0, 0, 5] = 2e-3  # 2 g m-3, a dense fog, in clear air
    liquid[1, 1, 3] = 5e-3  # and in the saturated voxel
    comp.set_inputs({"cloud_density": cloud, "liquid_water": liquid})
    comp.do_step(0.0, 0.01)
    out = comp.get_outputs()
    t_c, p, _e, rho_a = comp.column()
    rho = rho_a[5] + 2e-3
    assert out["air_density"][0, 0, 5] == pytest.approx(rho, rel=1e-6)
    assert out["buoyancy"][0, 0, 5] == pytest.approx(G * (rho_a[5] - rho) / rho, rel=1e-4)
    rho_v = moist_air_density(t_c[3], p[3], saturation_vapor_pressure(t_c[3])) + 5e-3
    assert out["air_density"][1, 1, 3] == pytest.approx(rho_v, rel=1e-6)
    assert out["buoyancy"][1, 1, 3] < 0.0  # 5 g m-3 of water outweighs the vapour's lift (4.1 g m-3 here)
    with pytest.raises(SimulationError, match="liquid_water"):
        comp.set_inputs({"liquid_water": -liquid})
        comp.do_step(0.0, 0.01)


def test_paper_eq31_between_a_voxel_and_the_one_above():
    comp = make(SMALL, buoyancy_model="paper", lapse_rate=0.0065)
    out = comp.get_outputs()
    rho = out["air_density"].astype(np.float64)
    b = out["buoyancy"].astype(np.float64)
    assert np.all(rho == rho[:1, :1, :])  # horizontally uniform, the cloud does not enter
    _, _, _, rho_col = comp.column()
    expected = G * (rho_col[:-1] - rho_col[1:]) / rho_col[:-1]
    assert np.allclose(b[0, 0, :-1], expected, rtol=1e-5)
    # top layer: the voxel above is the ambient air one cell above the grid
    _, _, _, rho_above = comp.column(np.array([SMALL.centers(2)[-1] + SMALL.spacing[2]]))
    assert b[0, 0, -1] == pytest.approx(G * (rho_col[-1] - rho_above[0]) / rho_col[-1], rel=1e-5)
    # the upward push of a calm, stably stratified column: -d(ln rho)/dz = g / (R_m T) - lapse / T,
    # R_m = R / (1 - 0.378 e / p), so b ~ g dz (g / (R_m T) - lapse / T) > 0
    assert np.all(b > 0)
    r_m = R_EQ30 / (1 - 0.378 * 12.0 / 1013.25)
    t_k = 288.15 - 0.0065 * 10.0
    assert b[0, 0, 0] == pytest.approx(G * SMALL.spacing[2] * (G / (r_m * t_k) - 0.0065 / t_k), rel=2e-3)
    # a cloud changes nothing in the paper model
    comp.set_inputs({"cloud_density": np.full(SMALL.shape, 900.0, np.float32)})
    comp.do_step(0.0, 0.01)
    assert np.array_equal(comp.get_outputs()["buoyancy"], out["buoyancy"])


def test_very_cold_air_stays_finite():
    # far below the Magnus range (its pole at -243.04 degC): saturation is taken as 0, all finite
    assert saturation_vapor_pressure(-250.0) == 0.0
    assert saturation_vapor_pressure(-243.04) == 0.0
    comp = make(
        SMALL, buoyancy_model="balanced", surface_temperature=-250.0, surface_vapor_pressure=0.0, lapse_rate=0.0
    )
    comp.set_inputs({"cloud_density": np.full(SMALL.shape, 1000.0, np.float32)})
    comp.do_step(0.0, 0.01)
    out = comp.get_outputs()
    assert np.all(np.isfinite(out["air_density"])) and np.all(out["air_density"] > 0)
    assert np.all(out["buoyancy"] == 0.0)  # nothing to saturate: the cloud air is the ambient air


@pytest.mark.parametrize("t_c", [-40.0, 50.0])
@pytest.mark.parametrize("humid", ["dry", "saturated"])
@pytest.mark.parametrize("model", ["paper", "balanced"])
def test_extremes_give_finite_positive_densities(t_c, humid, model):
    e = 0.0 if humid == "dry" else float(saturation_vapor_pressure(t_c))
    comp = make(SMALL, buoyancy_model=model, surface_temperature=t_c, surface_vapor_pressure=e)
    comp.set_inputs(
        {"cloud_density": np.linspace(0, 1000, int(np.prod(SMALL.shape))).reshape(SMALL.shape).astype(np.float32)}
    )
    comp.do_step(0.0, 0.01)
    out = comp.get_outputs()
    for name in ("air_density", "buoyancy"):
        assert np.all(np.isfinite(out[name])), name
    assert np.all(out["air_density"] > 0)
    expected = moist_air_density(t_c, 1013.25, e)
    assert out["air_density"][0, 0, 0] == pytest.approx(expected, rel=0.01)  # 5 m above the surface


def test_impossible_parameters_are_rejected_naming_the_field():
    with pytest.raises(pydantic.ValidationError, match="surface_vapor_pressure"):
        Params(surface_vapor_pressure=1100.0)
    with pytest.raises(pydantic.ValidationError, match="surface_pressure"):
        Params(surface_pressure=0.0)
    with pytest.raises(pydantic.ValidationError, match="surface_temperature"):
        Params(surface_temperature=-273.15)
    with pytest.raises(pydantic.ValidationError, match="surface_vapor_pressure"):
        Params(surface_vapor_pressure=-1.0)
    with pytest.raises(pydantic.ValidationError, match="buoyancy_model"):
        Params(buoyancy_model="magic")


@pytest.mark.parametrize(
    "inputs, name",
    [
        ({"surface_vapor_pressure": np.float64(1200.0)}, "surface_vapor_pressure"),
        ({"surface_pressure": np.float64(0.0)}, "surface_pressure"),
        ({"surface_pressure": np.float64(10.0)}, "surface_vapor_pressure"),  # e = 12 hPa > p
        ({"surface_temperature": np.float64(-280.0)}, "surface_temperature"),
        ({"surface_temperature": np.float64(np.nan)}, "surface_temperature"),
        ({"cloud_density": np.zeros((2, 2, 2), np.float32)}, "cloud_density"),
    ],
)
def test_impossible_inputs_raise_a_simulation_error(inputs, name):
    comp = make(SMALL, buoyancy_model="balanced")
    comp.set_inputs(inputs)
    with pytest.raises(SimulationError, match=name):
        comp.do_step(0.0, 0.01)


def test_connected_surface_inputs_override_the_parameters():
    driven = make(SMALL, buoyancy_model="paper")
    driven.set_inputs(
        {
            "surface_temperature": np.float64(30.0),
            "surface_pressure": np.float64(950.0),
            "surface_vapor_pressure": np.float64(20.0),
        }
    )
    driven.do_step(0.0, 0.01)
    fixed = make(
        SMALL, buoyancy_model="paper", surface_temperature=30.0, surface_pressure=950.0, surface_vapor_pressure=20.0
    )
    assert np.array_equal(driven.get_outputs()["air_density"], fixed.get_outputs()["air_density"])
    assert np.array_equal(driven.get_outputs()["buoyancy"], fixed.get_outputs()["buoyancy"])
    assert driven.diagnostics()["surface_temperature"] == 30.0


@pytest.mark.parametrize("model", ["paper", "balanced"])
def test_conformance(model):
    rng = np.random.default_rng(5)
    clouds = [rng.uniform(-10, 800, SMALL.shape).astype(np.float32) for _ in range(4)]

    def inputs(k, t):
        return {
            "cloud_density": clouds[k],
            "surface_temperature": np.float64(15.0 + k),
            "surface_pressure": np.float64(1013.25 - k),
            "surface_vapor_pressure": np.float64(10.0),
        }

    _comp, outs = check_component(
        VaporDensityAtmosphere, {"buoyancy_model": model}, inputs=inputs, static_inputs={"cloud_grid": SMALL}
    )
    assert outs["air_density"].shape == SMALL.shape
    assert outs["buoyancy"].dtype == np.float32


def test_relative_humidity_sets_the_vapor_pressure():
    comp = make(SMALL, surface_relative_humidity=0.5, surface_temperature=20.0)
    assert comp.diagnostics()["surface_vapor_pressure"] == pytest.approx(0.5 * saturation_vapor_pressure(20.0))
    comp.set_inputs({"surface_temperature": np.float64(10.0)})  # humidity held relative when T is driven
    comp.do_step(0.0, 0.01)
    assert comp.diagnostics()["surface_vapor_pressure"] == pytest.approx(0.5 * saturation_vapor_pressure(10.0))
    comp.set_inputs({"surface_vapor_pressure": np.float64(3.0)})  # a connected e wins
    comp.do_step(0.0, 0.01)
    assert comp.diagnostics()["surface_vapor_pressure"] == 3.0
    with pytest.raises(pydantic.ValidationError, match="surface_relative_humidity"):
        Params(surface_relative_humidity=0.5, surface_vapor_pressure=10.0)
    with pytest.raises(pydantic.ValidationError, match="surface_relative_humidity"):
        Params(surface_relative_humidity=1.5)
