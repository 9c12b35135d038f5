"""Cloud measures against fields whose measures are known exactly."""

import numpy as np
import pytest

from kegon.components.measures import CloudMeasures
from kegon.framework.core import Grid
from kegon.framework.testing import check_component

GRID = Grid.over_box((0, 0, 0), (100, 40, 80), (50, 4, 40))   # 2 m cells


class Solid:
    lo, hi = np.zeros(3), np.array([100.0, 40.0, 80.0])
    lip, pool_level, floor_level = np.array([0.0, 20.0, 60.0]), 2.0, 0.0
    wall_face_x = 0.0
    rock = {"toe_x": 40.0, "front_top_x": 50.0, "back_x": 90.0, "top_z": 20.0}


def measured(density, velocity=None, dt=1.0, **params):
    comp = CloudMeasures(CloudMeasures.Parameters(**params), "m")
    from kegon.framework.core import Context
    comp.setup(Context("m", np.random.default_rng(0), 1.0, inputs={"cloud_grid": GRID, "solid": Solid()}))
    values = {"cloud_density": density.astype(np.float32)}
    if velocity is not None:
        values["air_velocity"] = velocity.astype(np.float32)
    comp.set_inputs(values)
    comp.do_step(0.0, dt)
    return {k: np.asarray(v) for k, v in comp.get_outputs().items()}


def test_uniform_column_soars_to_the_quantile_and_spreads_by_area():
    d = np.zeros(GRID.shape)
    d[:, :, :20] = 2.0            # a uniform layer 40 m deep over the whole floor
    m = measured(d)
    assert m["cloud_mass"] == pytest.approx(2.0 * 100 * 40 * 40)
    assert m["soaring_height"] == pytest.approx(0.9 * 40.0, rel=1e-9)   # of the cloud at 20 <= x <= 50 m
    assert m["spreading_share"] == pytest.approx(50.0 / 100.0)   # x > crest at 50 m
    assert np.allclose(m["cloud_centroid"], [50.0, 20.0, 20.0])


def test_solid_body_rotation_has_circulation_two_omega_times_area():
    omega = 0.3
    x, z = GRID.centers(0), GRID.centers(2)
    X, Z = np.meshgrid(x, z, indexing="ij")
    u = np.zeros((*GRID.shape, 3))
    u[..., 0] = (omega * (Z - 30.0))[:, None, :]     # u = ω × r with ω along +y
    u[..., 2] = (-omega * (X - 70.0))[:, None, :]
    m = measured(np.ones(GRID.shape), u, lee_length=30.0, lee_height=30.0)
    # the box [50, 80] x [20, 50] holds 15 x 15 cell centres of 2 m: area 30 m x 30 m
    assert m["lee_circulation"] == pytest.approx(2 * omega * 30.0 * 30.0, rel=1e-9)


def test_outflow_share_follows_the_flux_through_each_face():
    d = np.ones(GRID.shape)
    u = np.zeros((*GRID.shape, 3))
    u[..., 0] = 1.0   # everything blows towards +x
    u[..., 2] = 0.5   # and up
    m = measured(d, u)
    flux_x, flux_z = 1.0 * 40 * 80, 0.5 * 100 * 40
    expected = np.array([0, flux_x, 0, 0, 0, flux_z]) / (flux_x + flux_z)
    assert np.allclose(m["outflow_share"], expected)


def test_no_cloud_gives_zero_measures():
    m = measured(np.zeros(GRID.shape))
    assert m["cloud_mass"] == 0 and m["soaring_height"] == 0 and m["spreading_share"] == 0


def test_measures_conform():
    check_component(CloudMeasures, static_inputs={"cloud_grid": GRID, "solid": Solid()},
                    inputs={"cloud_density": np.ones(GRID.shape, np.float32),
                            "air_velocity": np.full((*GRID.shape, 3), 0.5, np.float32)}, window=0.5)


def test_soaring_height_ignores_the_curtain_and_counts_the_cloud_in_front_of_the_rock():
    d = np.zeros(GRID.shape)
    d[2:5, :, 10:30] = 100.0   # a dense curtain at x = 4..10 m, z = 20..60 m: behind front_x = 20 m
    d[12:20, :, :5] = 1.0      # a thin layer at x = 24..40 m, z = 0..10 m, in front of the rock
    m = measured(d)
    assert m["soaring_height"] == pytest.approx(0.9 * 10.0, rel=1e-9)
