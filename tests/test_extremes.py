"""Stability at the extremes: every case runs with bounded, finite results or stops at once with a
clear error naming the parameter and the limit — never a NaN in the output, never a hang.

The run-time guard (scheduler.check_finite) turns any non-finite output into a SimulationError, so a
run that completes has finite outputs; the tests check the measures stay bounded as well.
"""

import math

import numpy as np
import pytest
from conftest import tiny_falls

from kegon.framework import api
from kegon.framework.core import Context, ScenarioError
from kegon.framework.scheduler import Simulation

NOMINAL_WINDOW = 0.04


def run(data):
    setup = api.load(data)
    sim = Simulation(setup.scenario, setup.plan)
    sim.setup()
    sim.run()
    return sim


def bounded(sim):
    for name, outs in sim.published.items():
        for port, value in outs.items():
            if isinstance(value, np.ndarray) and value.dtype.kind == "f":
                assert np.isfinite(value).all(), f"{name}.{port}"
    m = sim.published["measures"]
    assert 0 <= float(m["beyond_crest_share"]) <= 1
    assert -1 <= float(m["soaring_height"]) <= 300
    vel = sim.published["cloud"]["air_velocity"]
    assert np.abs(vel).max() < 200.0, "air faster than the falling water: energy grew"


@pytest.mark.parametrize("factor", [0.1, 1.0, 10.0, 100.0])
def test_window_from_a_tenth_to_a_hundred_times_nominal(factor):
    window = NOMINAL_WINDOW * factor
    sim = run(tiny_falls(end=2 * window if factor > 1 else 0.4, window=window))
    bounded(sim)
    assert sim.k == sim.n_windows


def test_zero_particles():
    data = tiny_falls()
    data["components"]["stream"]["params"]["flow_rate"] = 0.0
    sim = run(data)
    bounded(sim)
    assert sim.published["stream"]["water_id"].size == 0 and float(sim.published["measures"]["cloud_mass"]) == 0


def test_one_particle():
    data = tiny_falls()
    data["components"]["stream"]["params"].update({"max_particles": 1, "lip_width": 1.0, "flow_rate": 2.0})
    sim = run(data)
    bounded(sim)
    assert sim.published["stream"]["water_id"].size == 1


def test_caps_reached():
    data = tiny_falls(end=1.0)
    data["components"]["stream"]["params"].update({"max_particles": 6})
    data["components"]["spray"]["params"].update({"max_particles": 10, "droplets_per_particle": 50})
    sim = run(data)
    bounded(sim)
    assert sim.published["stream"]["water_id"].size <= 6
    assert sim.published["spray"]["droplet_position"].shape[0] <= 10
    assert sim.record.diagnostics["spray"]["removed_cap"] > 0


@pytest.mark.parametrize("diameter", [1e-6, 5e-3])
@pytest.mark.parametrize("factor", [1.0, 10.0])
def test_every_droplet_one_micron_or_five_millimetres(diameter, factor):
    """All droplets (shed, splash, mist) of one size, 1 µm (response time 3 ns) or 5 mm (about 1 s),
    at the nominal window and 10 times it: bounded, and the air no faster than the water."""
    window = NOMINAL_WINDOW * factor
    data = tiny_falls(end=max(0.4, 4 * window), window=window)
    data["components"]["spray"]["params"].update(
        {
            "diameter_distribution": "fixed",
            "diameter": diameter,
            "splash_diameter_mean": diameter,
            "splash_diameter_shape": 100.0,
            "mist_diameter": diameter,
            "mist_diameter_sigma": 0.0,
            "diameter_min": 1e-6,
            "diameter_max": 5e-3,
        }
    )
    sim = run(data)
    bounded(sim)
    drops = sim.published["spray"]["droplet_diameter"]
    assert drops.size > 0 and np.allclose(drops, diameter, rtol=0.5)


@pytest.mark.parametrize("rock", [{"height": 0.0}, {"slope_deg": 90.0}, {"slope_deg": 1.0, "height": 1.0}])
def test_rock_extremes_run(rock):
    data = tiny_falls()
    data["components"]["terrain"]["params"]["rock"].update(rock)
    bounded(run(data))


@pytest.mark.parametrize("rock,limit", [({"height": 195.0}, "domain top"), ({"slope_deg": 1.0}, "rock")])
def test_impossible_rocks_are_refused_naming_the_parameter(rock, limit):
    data = tiny_falls()
    data["components"]["terrain"]["params"]["rock"].update(rock)
    with pytest.raises(ScenarioError) as info:
        api.load(data)
    text = "\n".join(info.value.problems)
    assert "components.terrain.params" in text and limit in text


@pytest.mark.parametrize(
    "params",
    [
        {"surface_temperature": -40.0, "surface_vapor_pressure": 0.0},
        {"surface_temperature": 50.0, "surface_vapor_pressure": 0.0},
        {"surface_temperature": -40.0, "surface_relative_humidity": 1.0, "surface_vapor_pressure": None},
        {"surface_temperature": 50.0, "surface_relative_humidity": 1.0, "surface_vapor_pressure": None},
    ],
)
@pytest.mark.parametrize("model", ["paper", "balanced"])
def test_atmosphere_extremes(params, model):
    data = tiny_falls()
    params = {k: v for k, v in params.items() if v is not None}
    if "surface_relative_humidity" in params:
        params["surface_vapor_pressure"] = None
    data["components"]["atmosphere"]["params"] = {"buoyancy_model": model, **params}
    try:
        sim = run(data)
    except ScenarioError as exc:  # only a clear refusal naming the parameter is acceptable
        assert "surface_vapor_pressure" in str(exc)
        return
    bounded(sim)
    rho = sim.published["atmosphere"]["air_density"]
    assert (rho > 0).all()


def test_impossible_atmosphere_is_refused():
    data = tiny_falls()
    data["components"]["atmosphere"]["params"] = {"surface_pressure": 10.0, "surface_vapor_pressure": 20.0}
    with pytest.raises(ScenarioError, match="surface_vapor_pressure"):
        api.load(data)


def _spray_cloud(positions, velocities, jitter=1.0):
    """Spray fed directly, its deposit fed to the cloud: one window of each."""
    from kegon.components.cloud import StableFluidsCloud
    from kegon.components.spray import DragParticleSpray
    from kegon.components.terrain import BasinRockTerrain

    rng = np.random.default_rng(0)
    solid = BasinRockTerrain(BasinRockTerrain.Parameters(), "terrain")
    solid.setup(Context("terrain", rng, 0.04))
    solid = solid.get_outputs()["solid"]
    cloud = StableFluidsCloud(StableFluidsCloud.Parameters(grid=(16, 12, 14)), "cloud")
    cloud.setup(Context("cloud", rng, 0.04, inputs={"solid": solid}))
    grid = cloud.get_outputs()["cloud_grid"]
    spray = DragParticleSpray(DragParticleSpray.Parameters(droplets_per_particle=2, jitter=jitter), "spray")
    spray.setup(Context("spray", rng, 0.04, inputs={"cloud_grid": grid, "solid": solid}))
    n = len(positions)
    spray.set_inputs(
        {
            "isolated_id": np.arange(n, dtype=np.int64),
            "isolated_position": positions,
            "isolated_velocity": velocities,
            "isolated_mass": np.full(n, 100.0),
        }
    )
    spray.do_step(0.0, 0.04)
    out = spray.get_outputs()
    cloud.set_inputs({name: out[name] for name in ("spray_count", "spray_velocity", "spray_drag")})
    cloud.do_step(0.0, 0.04)
    return spray, cloud, out, cloud.get_outputs(), solid, grid


def test_all_spray_in_one_voxel():
    n = 5000
    pos = np.tile([[67.5, 86.0, 68.0]], (n, 1))  # near the top of a 15 x 13.3 x 14.3 m voxel
    vel = np.tile([[0.0, 0.0, -40.0]], (n, 1))  # 1.6 m down in the 40 ms window: the same voxel
    _spray, _cloud, out, cl, _, _ = _spray_cloud(pos, vel, jitter=0.0)
    assert np.count_nonzero(out["spray_count"]) == 1 and out["droplet_water"].sum() > 0
    # 5 t of water (1 % of 5,000 parcels of 100 kg) in 2,860 m3 of air (3.4 t): the air follows the drops
    assert np.isfinite(cl["air_velocity"]).all() and np.isfinite(cl["cloud_density"]).all()
    assert np.abs(cl["air_velocity"]).max() <= 40.0 * (1 + 1e-6)  # no faster than the spray


def test_spray_source_inside_solid():
    pos = np.array([[150.0, 80.0, 20.0], [10.0, 80.0, 50.0]])  # inside the rock, inside the wall
    vel = np.zeros((2, 3))
    spray, _cloud, out, cl, solid, grid = _spray_cloud(pos, vel)
    assert out["droplet_position"].shape[0] == 0  # every droplet removed as a terrain hit
    assert spray.diagnostics()["removed_terrain"] == 4
    mask = solid.occupancy(grid)
    assert (np.asarray(cl["cloud_density"])[mask] == 0).all()


def test_window_longer_than_a_components_stable_step_is_substepped():
    sim = run(tiny_falls(end=0.4, window=0.4))
    assert sim.record.substeps["stream"] >= 1 and math.isfinite(float(sim.published["measures"]["cloud_mass"]))
