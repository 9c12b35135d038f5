"""Cloud measures against fields whose measures are known exactly.

The stand-in terrain: floor at z = 0, wall face at x = 0, a rock with its toe at x = 40 m, its crest
(front top edge) at x = 50 m and its top at z = 20 m (a face rising 20 m over 10 m); 2 m cells.
"""

import numpy as np
import pytest

from kegon.components.measures import CloudMeasures
from kegon.framework.core import Context, Grid, Rock
from kegon.framework.testing import check_component

GRID = Grid.over_box((0, 0, 0), (100, 40, 80), (50, 4, 40))  # 2 m cells
VISIBLE = 500.0


class Solid:
    lo, hi = np.zeros(3), np.array([100.0, 40.0, 80.0])
    lip, pool_level, floor_level = np.array([0.0, 20.0, 60.0]), 2.0, 0.0
    wall_face_x = 0.0
    rock = Rock(toe_x=40.0, crest_x=50.0, back_x=90.0, top_z=20.0, slope_deg=63.4)


def make(**params):
    comp = CloudMeasures(CloudMeasures.Parameters(**params), "m")
    comp.setup(Context("m", np.random.default_rng(0), 1.0, inputs={"cloud_grid": GRID, "solid": Solid()}))
    return comp


def measured(density, velocity=None, dt=1.0, comp=None, **params):
    comp = comp or make(**params)
    values = {"cloud_density": np.asarray(density, np.float32)}
    if velocity is not None:
        values["air_velocity"] = np.asarray(velocity, np.float32)
    comp.set_inputs(values)
    comp.do_step(0.0, dt)
    return {k: np.asarray(v) for k, v in comp.get_outputs().items()}


def test_only_visible_cloud_outside_the_source_counts():
    """A layer 40 m deep at 2 β over the floor, a numerical tail of 1e-3 β everywhere else, and a dense
    curtain in the source region (x < 20 m, halfway from the wall to the toe)."""
    d = np.full(GRID.shape, 1e-3 * VISIBLE)
    d[:, :, :20] = 2.0 * VISIBLE
    d[:10, :, 20:] = 100.0 * VISIBLE  # x < 20 m: the source region
    m = measured(d)
    layer_outside = 2.0 * VISIBLE * 80 * 40 * 40  # x from 20 to 100 m, 40 m deep, 40 m wide
    assert m["visible_mass"] == pytest.approx(layer_outside)
    assert m["beyond_crest_share"] == pytest.approx(50.0 / 80.0)  # x > 50 m of x >= 20 m
    assert m["cloud_mass"] == pytest.approx(d.sum() * GRID.cell_volume)


def test_soaring_height_is_the_quantile_of_the_visible_cloud_in_front_of_the_face():
    """Cloud in the 10 m band in front of the sloped face up to z = 30 m (above the rock top the band
    stands in front of the crest): 90 % of it lies below 27 m; cloud elsewhere (behind the band, on
    the rock top, below visibility) does not count."""
    d = np.zeros(GRID.shape)
    x, z = GRID.centers(0), GRID.centers(2)
    face = 40.0 + np.clip(z, 0, 20) / 20.0 * 10.0
    band = (x[:, None] <= face[None, :]) & (x[:, None] >= face[None, :] - 10.0) & (z[None, :] < 30.0)
    d[band[:, None, :].repeat(GRID.shape[1], axis=1)] = VISIBLE
    d[5:8, :, 30:38] = 10 * VISIBLE  # x = 10..16 m (far in front, the source), z 60-76 m
    d[30:40, :, 12:30] = 10 * VISIBLE  # on top of the rock, x = 60..80 m
    d[18:20, :, 30:39] = 0.5 * VISIBLE  # in the band above 60 m, but not visible
    m = measured(d)
    assert m["soaring_height"] == pytest.approx(0.9 * 30.0, rel=1e-9)


def test_crest_flux_counts_visible_cloud_crossing_above_the_rock_top():
    """Visible cloud 3 β deep from z = 20 to 40 m at u = 2 m/s: flux 3 β · 2 m/s · 20 m · 40 m, and its
    time integral over 3 windows; the same flow below visibility carries nothing; and below the
    rock top (z < 20 m: inside the rock at the crest plane) nothing counts."""
    d = np.zeros(GRID.shape)
    d[:, :, 10:20] = 3 * VISIBLE
    d[:, :, :10] = 5 * VISIBLE
    u = np.zeros((*GRID.shape, 3))
    u[..., 0] = 2.0
    comp = make()
    for _ in range(3):
        m = measured(d, u, dt=0.5, comp=comp)
    flux = 3 * VISIBLE * 2.0 * 20.0 * 40.0
    assert m["crest_flux"] == pytest.approx(flux)
    assert m["crest_transport"] == pytest.approx(1.5 * flux)
    faint = measured(np.full(GRID.shape, 0.9 * VISIBLE), u)
    assert faint["crest_flux"] == 0.0 and faint["crest_transport"] == 0.0
    back = measured(d, -u)
    assert back["crest_flux"] == pytest.approx(-flux)


def test_solid_body_rotation_has_circulation_two_omega_times_area():
    omega = 0.3
    x, z = GRID.centers(0), GRID.centers(2)
    X, Z = np.meshgrid(x, z, indexing="ij")
    u = np.zeros((*GRID.shape, 3))
    u[..., 0] = (omega * (Z - 30.0))[:, None, :]  # u = ω × r with ω along +y
    u[..., 2] = (-omega * (X - 70.0))[:, None, :]
    m = measured(np.ones(GRID.shape), u, lee_length=30.0, lee_height=30.0)
    # the box [50, 80] x [20, 50] holds 15 x 15 cell centres of 2 m: area 30 m x 30 m
    assert m["lee_circulation"] == pytest.approx(2 * omega * 30.0 * 30.0, rel=1e-9)


def test_outflow_share_follows_the_flux_through_each_face():
    d = np.ones(GRID.shape)
    u = np.zeros((*GRID.shape, 3))
    u[..., 0] = 1.0  # everything blows towards +x
    u[..., 2] = 0.5  # and up
    m = measured(d, u)
    flux_x, flux_z = 1.0 * 40 * 80, 0.5 * 100 * 40
    expected = np.array([0, flux_x, 0, 0, 0, flux_z]) / (flux_x + flux_z)
    assert np.allclose(m["outflow_share"], expected)


def test_no_cloud_gives_zero_measures():
    m = measured(np.zeros(GRID.shape))
    for key in ("cloud_mass", "visible_mass", "soaring_height", "beyond_crest_share", "crest_flux"):
        assert m[key] == 0, key


def test_measures_conform():
    check_component(
        CloudMeasures,
        static_inputs={"cloud_grid": GRID, "solid": Solid()},
        inputs={
            "cloud_density": np.full(GRID.shape, 2 * VISIBLE, np.float32),
            "air_velocity": np.full((*GRID.shape, 3), 0.5, np.float32),
        },
        window=0.5,
    )
