"""terrain.basin-rock: the solid is a true signed distance of the Fig. 3 scene.

The scene is invariant along y, so its exact distance is the 2-D distance in (x, z) to the surface
profile (wall top, wall face, basin floor, rock front, top, back, floor again): the tests build that
profile from the parameters independently of the component and compare.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pydantic
import pytest

from kegon.components.terrain import BasinRockTerrain
from kegon.framework.core import Context, Grid, SolidGeometry
from kegon.framework.testing import check_component

Params = BasinRockTerrain.Parameters


def make_solid(**kw):
    comp = BasinRockTerrain(Params(**kw))
    comp.setup(Context("terrain", np.random.default_rng(0), 0.01))
    return comp.get_outputs()["solid"]


def surface_profile(params: Params) -> np.ndarray:
    """The solid's surface in (x, z) as a polyline, from far behind the wall to far beyond the domain."""
    _lx, _, _lz = params.domain_size
    far = 10.0 * max(params.domain_size)
    floor = params.floor_height
    lip = floor + params.lip_height
    w = params.wall_thickness
    pts = [(-far, lip), (w, lip), (w, floor)]
    rock = params.rock
    if rock.height > 0:
        run = 0.0 if rock.slope_deg == 90 else rock.height / math.tan(math.radians(rock.slope_deg))
        top = floor + rock.height
        pts += [
            (rock.toe_x, floor),
            (rock.toe_x + run, top),
            (rock.toe_x + run + rock.width, top),
            (rock.toe_x + run + rock.width, floor),
        ]
    pts.append((far, floor))
    return np.array(pts)


def profile_distance(profile: np.ndarray, x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Unsigned 2-D distance of points (x, z) to a polyline, brute force."""
    best = np.full(x.shape, np.inf)
    for a, b in itertools.pairwise(profile):
        e = b - a
        t = np.clip(((x - a[0]) * e[0] + (z - a[1]) * e[1]) / (e @ e), 0.0, 1.0)
        best = np.minimum(best, np.hypot(x - a[0] - t * e[0], z - a[1] - t * e[1]))
    return best


def inside_reference(params: Params, x, z) -> np.ndarray:
    """Membership of (x, z) in the solid, straight from the scene's definition."""
    floor = params.floor_height
    inside = (z < floor) | ((x < params.wall_thickness) & (z < floor + params.lip_height))
    rock = params.rock
    if rock.height > 0:
        top = floor + rock.height
        run = 0.0 if rock.slope_deg == 90 else rock.height / math.tan(math.radians(rock.slope_deg))
        back = rock.toe_x + run + rock.width
        below_front = (
            (x - rock.toe_x) * math.tan(math.radians(rock.slope_deg)) > (z - floor)
            if rock.slope_deg < 90
            else x > rock.toe_x
        )
        inside |= (z < top) & (x < back) & below_front
    return inside


def random_points(solid, n, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(solid.lo + 0.5, solid.hi - 0.5, size=(n, 3))


@pytest.mark.jit_off
def test_conformance_and_protocol():
    _comp, outs = check_component(BasinRockTerrain)
    solid = outs["solid"]
    assert isinstance(solid, SolidGeometry)
    assert np.allclose(solid.lo, 0) and np.allclose(solid.hi, (240, 160, 200))
    assert np.allclose(solid.lip, (20.0, 80.0, 105.0))  # wall face, mid-span, floor 5 m + fall 100 m
    assert solid.pool_level == pytest.approx(8.0)
    assert solid.floor_level < solid.pool_level < solid.lip[2]


@pytest.mark.jit_off
def test_distances_at_known_points():
    solid = make_solid()  # floor 5, lip 105 at x = 20, rock toe 70, slope 60, height 40, width 110
    s60, c60 = math.sin(math.radians(60)), math.cos(math.radians(60))
    front_top = 70 + 40 / math.tan(math.radians(60))
    cases = [  # point, distance, normal
        ((150.0, 80.0, 52.0), 7.0, (0, 0, 1)),  # above the rock top
        ((45.0, 30.0, 9.0), 4.0, (0, 0, 1)),  # above the basin floor
        ((25.0, 80.0, 60.0), 5.0, (1, 0, 0)),  # in front of the wall face
        ((10.0, 80.0, 111.0), 6.0, (0, 0, 1)),  # above the river bed behind the lip
        ((26.0, 80.0, 113.0), 10.0, (0.6, 0, 0.8)),  # diagonally off the lip edge
        ((front_top + 3.0, 80.0, 45.0 - 1.0), -1.0, (0, 0, 1)),  # just under the rock top
        ((230.0, 80.0, 40.0), 230.0 - (front_top + 110), (1, 0, 0)),  # behind the back face
        ((10.0, 80.0, 50.0), -10.0, (1, 0, 0)),  # inside the wall
    ]
    # on the sloped face's outward normal (-sin 60, 0, cos 60), 4 m out from its midpoint
    mid = np.array([70 + 20 / math.tan(math.radians(60)), 80.0, 25.0])
    n_face = np.array([-s60, 0.0, c60])
    cases.append((tuple(mid + 4 * n_face), 4.0, tuple(n_face)))
    pts = np.array([c[0] for c in cases])
    d, n = solid.signed_distance(pts)
    for (p, d_ref, n_ref), di, ni in zip(cases, d, n):
        assert di == pytest.approx(d_ref, abs=1e-9), p
        assert np.allclose(ni, n_ref, atol=1e-9), (p, ni)
    # exactly on the lip edge, on the rock's top corner and on the floor: distance 0, unit normal
    on = np.array([[20.0, 80.0, 105.0], [front_top, 10.0, 45.0], [50.0, 80.0, 5.0]])
    d, n = solid.signed_distance(on)
    assert np.allclose(d, 0.0, atol=1e-12) and np.allclose(np.linalg.norm(n, axis=1), 1.0)
    # beyond the end face of the (extended) floor slab along y: the extrusion's end-face branch
    pad = 2 * 240.0
    d, n = solid.signed_distance(np.array([[120.0, -pad - 3.0, 4.0]]))
    assert d[0] == pytest.approx(3.0) and np.allclose(n[0], (0, -1, 0))


@pytest.mark.jit_off
@pytest.mark.parametrize(
    "rock", [dict(), dict(height=80.0, slope_deg=30.0, width=40.0, toe_x=60.0), dict(slope_deg=90.0), dict(height=0.0)]
)
def test_exact_against_the_surface_profile(rock):
    """Outside: exact distance (1e-9 m). Inside: a bound on the depth, exact above the basin floor."""
    params = Params(rock=rock)
    solid = make_solid(rock=rock)
    pts = random_points(solid, 40000, seed=1)
    d, n = solid.signed_distance(pts)  # large query: the kernel on threads
    d_small, n_small = solid.signed_distance(pts[:500])  # small query: one chunk
    assert np.array_equal(d_small, d[:500]) and np.array_equal(n_small, n[:500])
    truth = profile_distance(surface_profile(params), pts[:, 0], pts[:, 2])
    inside = inside_reference(params, pts[:, 0], pts[:, 2])
    assert np.array_equal(d < 0, inside)
    out = ~inside
    assert np.max(np.abs(d[out] - truth[out])) < 1e-9
    assert np.all(-d[inside] <= truth[inside] + 1e-9)  # never deeper than the truth
    upper = inside & (pts[:, 2] > params.floor_height)
    assert np.max(np.abs(-d[upper] - truth[upper])) < 1e-9  # exact in the wall and rock


@pytest.mark.jit_off
def test_gradient_has_unit_length_and_equals_the_normal():
    solid = make_solid()
    pts = random_points(solid, 4000, seed=2)
    d, n = solid.signed_distance(pts)
    h = 1e-5
    grad = np.empty_like(pts)
    for axis in range(3):
        step = np.zeros(3)
        step[axis] = h
        grad[:, axis] = (solid.signed_distance(pts + step)[0] - solid.signed_distance(pts - step)[0]) / (2 * h)
    norm = np.linalg.norm(grad, axis=1)
    smooth = np.abs(norm - 1.0) < 1e-6
    # the gradient is a unit vector except on the medial axis / at edges, a set of measure zero:
    # only points within h of it may fail
    assert smooth.mean() > 0.995
    assert np.allclose(grad[smooth], n[smooth], atol=1e-5)
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)
    # preallocated outputs give the same numbers, float32 points are accepted
    buffers = (np.empty(len(pts)), np.empty((len(pts), 3)))
    d2, n2 = solid.signed_distance(pts, out=buffers)
    assert d2 is buffers[0] and np.array_equal(d2, d) and np.array_equal(n2, n)
    d32, _ = solid.signed_distance(pts.astype(np.float32))
    assert np.allclose(d32, d, atol=1e-4)


@pytest.mark.jit_off
def test_normals_point_out_of_the_solid():
    solid = make_solid()
    pts = random_points(solid, 5000, seed=3)
    d, n = solid.signed_distance(pts)
    eps = 1e-3
    d_out, _ = solid.signed_distance(pts + eps * n)
    assert np.all(d_out > d)
    # outside, stepping back by d along the normal lands on the surface
    out = d > 0
    d_foot, _ = solid.signed_distance(pts[out] - d[out, None] * n[out])
    assert np.max(np.abs(d_foot)) < 1e-9
    # mesh triangles face out: just behind every face is solid; just in front of the faces on the
    # surface is air (faces between pieces or on the domain box have solid on both sides)
    verts, tris = solid.mesh()
    a, b, c = verts[tris[:, 0]], verts[tris[:, 1]], verts[tris[:, 2]]
    fn = np.cross(b - a, c - a)
    area = np.linalg.norm(fn, axis=1)
    assert np.all(area > 0)
    fn /= area[:, None]
    centre = (a + b + c) / 3
    assert np.all(solid.signed_distance(centre - 1e-3 * fn)[0] < 0)
    facing_air = solid.signed_distance(centre + 1e-3 * fn)[0] > 0
    assert facing_air.sum() >= 8  # wall top and face, rock front, top and back, floor pieces


@pytest.mark.jit_off
def test_mask_agrees_with_sign_and_with_the_scene():
    params = Params()
    solid = make_solid()
    grid = Grid.over_box((0, 0, 0), (240, 160, 200), (48, 8, 40))
    sdf = solid.sdf_on(grid)
    mask = solid.occupancy(grid)
    assert mask.dtype == bool and mask.shape == grid.shape
    assert np.array_equal(mask, sdf < 0)
    x, y, z = np.meshgrid(*[grid.centers(a) for a in range(3)], indexing="ij")
    pts = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    assert np.array_equal(solid.signed_distance(pts)[0].reshape(grid.shape), sdf)
    assert np.array_equal(mask, inside_reference(params, x, z))


def test_rock_volume_from_the_mask_converges():
    """Cells in the rock (mask of the scene minus the scene without rock) -> analytic volume."""
    solid = make_solid()
    bare = make_solid(rock=dict(height=0.0))
    run = 40 / math.tan(math.radians(60))
    exact = 40 * (110 + 0.5 * run) * 160
    assert solid.rock_volume == pytest.approx(exact)
    perimeter = 2 * 110 + 40 + 40 / math.sin(math.radians(60)) + run  # of the side profile
    errors = []
    for n in (12, 24, 48, 96, 192, 384, 768):
        # slightly offset box so that no face lines up with cell centres
        grid = Grid.over_box((-0.37, 0.0, -0.21), (240.37, 160.0, 200.21), (n, 2, n))
        cells = np.count_nonzero(solid.occupancy(grid) & ~bare.occupancy(grid))
        err = abs(cells * grid.cell_volume - exact)
        h = max(grid.spacing[0], grid.spacing[2])
        assert err <= perimeter * h * 160  # at most the boundary cells
        errors.append(err / exact)
    assert errors[-1] < 0.005
    assert errors[-1] < errors[0] / 32  # about first order over a factor 64 in h


def test_parameter_validation_names_the_parameter():
    with pytest.raises(pydantic.ValidationError, match="slope_deg"):
        Params(rock=dict(slope_deg=0.0))
    with pytest.raises(pydantic.ValidationError, match="slope_deg"):
        Params(rock=dict(slope_deg=95.0))
    with pytest.raises(pydantic.ValidationError, match="height"):
        Params(rock=dict(height=-1.0))
    with pytest.raises(pydantic.ValidationError, match="rock.height"):
        Params(rock=dict(height=195.0, slope_deg=90.0, width=10.0))
    with pytest.raises(pydantic.ValidationError, match="rock.toe_x"):
        Params(rock=dict(toe_x=15.0))
    with pytest.raises(pydantic.ValidationError, match="rock.width"):
        Params(rock=dict(slope_deg=20.0))  # the sloped front runs past the domain end
    with pytest.raises(pydantic.ValidationError, match="lip_height"):
        Params(lip_height=196.0)
    with pytest.raises(pydantic.ValidationError, match="domain_size"):
        Params(domain_size=(240.0, -1.0, 200.0))
    with pytest.raises(pydantic.ValidationError, match="colour"):
        Params(rock=dict(colour="grey"))


@pytest.mark.jit_off
def test_no_rock_and_vertical_face_are_valid_scenes():
    bare = make_solid(rock=dict(height=0.0))
    assert bare.rock is None
    d, n = bare.signed_distance(np.array([[150.0, 80.0, 25.0]]))
    assert d[0] == pytest.approx(20.0) and np.allclose(n[0], (0, 0, 1))  # only the floor below
    wall = make_solid(rock=dict(slope_deg=90.0))
    d, n = wall.signed_distance(np.array([[66.0, 80.0, 25.0]]))
    assert d[0] == pytest.approx(4.0) and np.allclose(n[0], (-1, 0, 0))
    assert wall.rock.crest_x == wall.rock.toe_x


@pytest.mark.jit_off
def test_solid_survives_pickling():
    """Sweeps and replays ship the solid to other processes."""
    import pickle

    solid = make_solid(rock=dict(height=60.0))
    copy = pickle.loads(pickle.dumps(solid))
    pts = random_points(solid, 300, seed=4)
    assert isinstance(copy, SolidGeometry)
    assert np.array_equal(copy.signed_distance(pts)[0], solid.signed_distance(pts)[0])
    assert copy.rock == solid.rock and np.array_equal(copy.lip, solid.lip)
    assert not copy.lo.flags.writeable and not copy.lip.flags.writeable
