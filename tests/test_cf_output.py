"""The run's netCDF follows CF-1.8: checked by the IOOS compliance checker group by group, and in detail."""

import netCDF4
import numpy as np
import pytest
from cf_units import Unit
from conftest import cf_high_priority_failures

from kegon.framework import api, cfnetcdf
from kegon.framework.core import Context, SimulationError
from kegon.framework.export_netcdf import flatten_group
from kegon.framework.replay import Replay


@pytest.fixture(scope="module")
def run(tiny_run):
    return tiny_run


def _groups(path):
    with netCDF4.Dataset(path) as nc:
        return [p for p, g in cfnetcdf.walk(nc) if g.variables]


@pytest.mark.parametrize("file", ["fields.nc", "particles.nc"])
def test_each_group_flattened_passes_the_cf_checker_but_for_latitude_and_longitude(run, file, tmp_path):
    groups = _groups(run.run_dir / file)
    assert len(groups) >= (4 if file == "fields.nc" else 3)
    checked = {}
    for path in groups:
        flat = tmp_path / f"{path.replace('/', '-')}.nc"
        with netCDF4.Dataset(run.run_dir / file) as src:
            flatten_group(src, path, flat)
        failures = cf_high_priority_failures(flat)
        # a local Cartesian frame has no true latitude and longitude (CF 5.6 asks for them on any grid)
        checked[path] = [m for m in failures if "latitude" not in m and "longitude" not in m]
    assert checked == {p: [] for p in groups}


def test_time_is_once_at_the_root_in_seconds_since_an_epoch(run):
    for file in ("fields.nc", "particles.nc"):
        with netCDF4.Dataset(run.run_dir / file) as nc:
            t = nc["time"]
            assert Unit(t.units, calendar=t.calendar).is_time_reference()
            assert t.units == cfnetcdf.TIME_UNITS and t.axis == "T"
            assert np.allclose(t[:], [0.0, 0.04, 0.08, 0.12])
            for path, grp in cfnetcdf.walk(nc):
                assert "time" not in grp.variables and "time" not in grp.dimensions, path


def test_z_is_up_vectors_and_faces_are_labelled_and_no_int64(run):
    with netCDF4.Dataset(run.run_dir / "fields.nc") as nc:
        cloud = nc["cloud"]
        assert cloud["z"].positive == "up" and cloud["z"].axis == "Z" and cloud["z"].units == "m"
        assert cloud["air_velocity"].dimensions == ("time", "x", "y", "z", "xyz")
        assert cloud["air_velocity"].coordinates == "xyz_label"
        assert cfnetcdf.read_labels(cloud["xyz_label"]) == ["x", "y", "z"]
        faces = nc["measures"]["outflow_share"]
        assert faces.dimensions == ("time", "face") and faces.coordinates == "face_label"
        assert cfnetcdf.read_labels(nc["measures"]["face_label"]) == ["x-", "x+", "y-", "y+", "z-", "z+"]
    for file in ("fields.nc", "particles.nc"):
        with netCDF4.Dataset(run.run_dir / file) as nc:
            for path, grp in cfnetcdf.walk(nc):
                for name, var in grp.variables.items():
                    assert var.dtype not in (np.int64, np.uint64, np.uint32), f"{path}/{name} is {var.dtype}"


def test_water_class_carries_flag_values_and_meanings(run):
    with netCDF4.Dataset(run.run_dir / "particles.nc") as nc:
        cls = nc["stream/water"]["water_class"]
        assert cls.flag_values.dtype == cls.dtype == np.int8
        assert list(cls.flag_values) == [0, 1, 2]
        assert cls.flag_meanings.split() == ["main", "free_surface", "isolated"]
        assert set(np.unique(cls[:])) <= set(cls.flag_values)


def test_each_frame_of_particles_is_found_by_its_offset(run):
    with netCDF4.Dataset(run.run_dir / "particles.nc") as nc:
        for path, grp in cfnetcdf.walk(nc):
            if "particle_count" not in grp.variables:
                continue
            count, offset = np.asarray(grp["particle_count"][:]), np.asarray(grp["particle_offset"][:])
            assert count.dtype == offset.dtype == np.int32
            assert offset[0] == 0 and np.array_equal(offset[1:], offset[:-1] + count[:-1]), path
            assert len(grp.dimensions["particle"]) == offset[-1] + count[-1], path
    water = run.particles("stream", "water")
    last = run.snapshot("stream", "water", -1)
    assert len(last["water_id"]) == int(water["particle_count"][-1]) > 0
    assert np.array_equal(last["water_id"], water["water_id"].values[int(water["particle_offset"][-1]) :])


def test_an_integer_beyond_int32_stops_the_run_naming_the_port():
    dtype = cfnetcdf.file_dtype("int64")
    assert dtype == np.int32
    assert cfnetcdf.to_file(np.array([0, 2**31 - 1]), dtype, "stream.water_id").dtype == np.int32
    with pytest.raises(SimulationError, match=r"stream.water_id: value 2147483648 does not fit the file's int32"):
        cfnetcdf.to_file(np.array([1, 2**31]), dtype, "stream.water_id")


def test_terrain_mesh_and_mask_are_in_the_run_directory(run):
    import trimesh

    mesh = trimesh.load(run.run_dir / "terrain.ply")  # an independent PLY reader
    setup = api.load(run.scenario)
    node = setup.plan.nodes["terrain"]
    terrain = node.cls(node.params, "terrain")
    terrain.setup(Context("terrain", np.random.default_rng(0), 0.04))
    solid = terrain.get_outputs()["solid"]
    vertices, triangles = solid.mesh()
    assert len(mesh.faces) == len(triangles) > 10
    assert np.allclose(mesh.bounds, [vertices.min(axis=0), vertices.max(axis=0)], atol=1e-4)
    assert np.isclose(
        mesh.area,
        sum(np.linalg.norm(np.cross(*(vertices[t[1:]] - vertices[t[0]])), axis=0) / 2 for t in triangles),
        rtol=1e-5,
    )
    with netCDF4.Dataset(run.run_dir / "fields.nc") as nc:
        grp = nc["terrain"]
        mask = np.asarray(grp["solid_mask"][:])
        assert grp["solid_mask"].flag_meanings == "air solid"
        for d in "xyz":
            assert np.array_equal(grp[d][:], nc["cloud"][d][:])
        grid = cfnetcdf.grid_of(nc["cloud"])  # the mask is the solid's occupancy of the fields' grid
    assert np.array_equal(mask.astype(bool), solid.occupancy(grid)) and 0 < mask.mean() < 1


def test_replay_publishes_the_declared_dtype_and_attributes_from_the_int32_file(run):
    params = Replay.Parameters(path=str(run.run_dir), component="stream", source="frames")
    _, outputs = Replay.ports(params)
    ports = {p.name: p for p in outputs}
    assert ports["water_id"].dtype == "int64"
    assert ports["water_class"].attrs["flag_meanings"] == "main free_surface isolated"
    replay = Replay(params, "stream")
    replay.setup(Context("stream", np.random.default_rng(0), 0.04, t_start=0.0, t_end=0.12))
    replay.do_step(0.08, 0.04)
    out = replay.get_outputs()
    replay.terminate()
    assert out["water_id"].dtype == np.int64
    assert np.array_equal(out["water_id"], run.snapshot("stream", "water", 3)["water_id"])


def test_every_recorded_variable_has_a_bounded_chunk_cache(tmp_path, monkeypatch):
    """HDF5's default chunk cache (64 MiB per variable) kept the chunks of past frames: a paper-scale run
    grew by 45 MB a frame. The writer bounds it, to one chunk or 1 MiB, for every variable it creates, and
    for both files' variables when compressing."""
    from conftest import tiny_falls

    bounded = {}

    def spy(var):
        original(var)
        bounded.setdefault((var.group().path, var.name), []).append(var.get_var_chunk_cache()[0])

    original = cfnetcdf.bounded_cache
    monkeypatch.setattr(cfnetcdf, "bounded_cache", spy)
    res = api.run(tiny_falls(end=0.08, window=0.04, netcdf=True), out=tmp_path / "run", progress=False)
    for file in ("fields.nc", "particles.nc"):
        with netCDF4.Dataset(res.run_dir / file) as nc:
            for path, grp in cfnetcdf.walk(nc):
                for name, var in grp.variables.items():
                    if var.dimensions and var.dimensions[0] in ("time", "particle"):
                        assert (f"/{path}", name) in bounded, f"{file} {path}/{name}"
                        sizes = bounded[(f"/{path}", name)]
                        ported = "kegon_kind" in var.ncattrs()  # a port's data, not particle_count etc.
                        assert len(sizes) == (3 if ported else 2)  # written (a port), read and written compressed
                        assert max(sizes) <= max(cfnetcdf.chunk_bytes(var), cfnetcdf.FIELD_CACHE)
