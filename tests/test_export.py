"""`kegon export`: every exported file opened by an independent reader (VTK's own, pyvista, plyfile,
trimesh, OpenVDB) and compared with the run's netCDF."""

import json
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

import netCDF4
import numpy as np
import pytest
from conftest import cf_high_priority_failures, source_sink
from vtkmodules.util.numpy_support import vtk_to_numpy

from kegon.framework import api
from kegon.framework.core import ScenarioError
from kegon.framework.export import export, select_frames

TIMES = [0.0, 0.04, 0.08, 0.12]


@pytest.fixture(scope="module")
def exported(tiny_run, tmp_path_factory):
    out = tmp_path_factory.mktemp("export")
    files = export(tiny_run.run_dir, ["vtk", "ply", "obj", "netcdf-flat"], out=out)
    return tiny_run, out, files


def _nc(run, file, path):
    with netCDF4.Dataset(run.run_dir / file) as nc:
        nc.set_auto_mask(False)
        return np.asarray(nc[path][:])


def _read(reader_cls, path):
    reader = reader_cls()
    reader.SetFileName(str(path))
    reader.Update()
    return reader.GetOutput()


def _arrays(data) -> dict:
    pd = data.GetPointData()
    return {pd.GetArrayName(i): vtk_to_numpy(pd.GetArray(i)) for i in range(pd.GetNumberOfArrays())}


def test_vti_frames_hold_every_grid_field_and_the_terrain_mask_on_the_cell_centres(exported):
    from vtkmodules.vtkIOXML import vtkXMLImageDataReader

    run, out, _ = exported
    x, y, z = (_nc(run, "fields.nc", f"cloud/{d}") for d in "xyz")
    density = _nc(run, "fields.nc", "cloud/cloud_density")
    velocity = _nc(run, "fields.nc", "cloud/air_velocity")
    for i in range(4):
        img = _read(vtkXMLImageDataReader, out / "vtk" / f"fields_{i:04d}.vti")
        assert img.GetDimensions() == (len(x), len(y), len(z))
        assert np.allclose(img.GetOrigin(), [x[0], y[0], z[0]])
        assert np.allclose(img.GetSpacing(), [x[1] - x[0], y[1] - y[0], z[1] - z[0]])
        arrays = _arrays(img)
        assert {
            "cloud.cloud_density",
            "cloud.air_velocity",
            "atmosphere.air_density",
            "spray.spray_count",
            "terrain.solid_mask",
        } <= set(arrays)
        # VTK's point order is x fastest: (nz, ny, nx) in C order
        shape = (len(z), len(y), len(x))
        assert np.array_equal(arrays["cloud.cloud_density"].reshape(shape).transpose(2, 1, 0), density[i])
        assert np.array_equal(arrays["cloud.air_velocity"].reshape(*shape, 3).transpose(2, 1, 0, 3), velocity[i])
    mask = _nc(run, "fields.nc", "terrain/solid_mask")
    assert np.array_equal(arrays["terrain.solid_mask"].reshape(shape).transpose(2, 1, 0), mask)


def test_vtp_frames_hold_each_particle_set_and_the_terrain(exported):
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

    run, out, _ = exported
    counts = _nc(run, "particles.nc", "stream/water/particle_count")
    offsets = _nc(run, "particles.nc", "stream/water/particle_offset")
    position = _nc(run, "particles.nc", "stream/water/water_position")
    ids = _nc(run, "particles.nc", "stream/water/water_id")
    assert counts[-1] > 0
    for i in range(4):
        poly = _read(vtkXMLPolyDataReader, out / "vtk" / f"stream-water_{i:04d}.vtp")
        assert poly.GetNumberOfPoints() == poly.GetNumberOfVerts() == counts[i]
        if counts[i]:
            frame = slice(offsets[i], offsets[i] + counts[i])
            assert np.allclose(vtk_to_numpy(poly.GetPoints().GetData()), position[frame])
            arrays = _arrays(poly)
            assert {"id", "velocity", "density", "class"} <= set(arrays)
            assert np.array_equal(arrays["id"], ids[frame])
    for name in ("spray-droplets", "stream-isolated"):
        assert (out / "vtk" / f"{name}_0003.vtp").exists()
    terrain = _read(vtkXMLPolyDataReader, out / "vtk" / "terrain.vtp")
    import trimesh

    assert terrain.GetNumberOfPolys() == len(trimesh.load(run.run_dir / "terrain.ply").faces) > 10


def test_pvd_series_give_paraview_the_time_steps(exported):
    import pyvista as pv

    run, out, _ = exported
    reader = pv.get_reader(str(out / "vtk" / "fields.pvd"))
    assert np.allclose(reader.time_values, TIMES)
    reader.set_active_time_point(2)
    block = reader.read()[0]
    assert "cloud.cloud_density" in block.point_data
    assert np.array_equal(
        np.asarray(block.point_data["cloud.cloud_density"]),
        _nc(run, "fields.nc", "cloud/cloud_density")[2].ravel(order="F"),
    )
    whole = pv.get_reader(str(out / "vtk" / "run.pvd"))  # everything in one go
    assert np.allclose(whole.time_values, TIMES)
    whole.set_active_time_point(3)
    parts = whole.read()
    with netCDF4.Dataset(run.run_dir / "particles.nc") as nc:
        sets = sum(len(group.groups) for group in nc.groups.values())
    assert sets == 4 and len(parts) == 1 + sets + 1  # fields, the particle sets, terrain
    assert {type(p).__name__ for p in parts} == {"ImageData", "PolyData"}
    files = {d.get("file") for d in ET.parse(out / "vtk" / "run.pvd").getroot().iter("DataSet")}
    assert all((out / "vtk" / f).exists() for f in files)


def test_ply_frames_load_with_plyfile_and_trimesh(exported):
    import trimesh
    from plyfile import PlyData

    run, out, _ = exported
    counts = _nc(run, "particles.nc", "stream/water/particle_count")
    offsets = _nc(run, "particles.nc", "stream/water/particle_offset")
    position = _nc(run, "particles.nc", "stream/water/water_position")
    path = out / "ply" / "stream-water_0003.ply"
    vertex = PlyData.read(str(path))["vertex"]
    names = [p.name for p in vertex.properties]
    assert names[:3] == ["x", "y", "z"] and {"velocity_x", "velocity_z", "class", "id", "density"} <= set(names)
    frame = slice(offsets[3], offsets[3] + counts[3])
    xyz = np.column_stack([vertex[a] for a in "xyz"])
    assert np.allclose(xyz, position[frame])
    cloud = trimesh.load(path)
    assert np.allclose(np.asarray(cloud.vertices), position[frame])
    assert len(trimesh.load(out / "ply" / "terrain.ply").faces) > 10


def test_terrain_obj_loads_with_trimesh(exported):
    import trimesh

    run, out, _ = exported
    obj = trimesh.load(out / "obj" / "terrain.obj", process=False)
    ply = trimesh.load(run.run_dir / "terrain.ply", process=False)
    assert len(obj.faces) == len(ply.faces) and np.allclose(obj.bounds, ply.bounds, atol=1e-4)


def test_flat_netcdf_opens_in_vtk_cf_reader_with_its_arrays_and_passes_the_cf_checker(exported):
    from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline
    from vtkmodules.vtkIONetCDF import vtkNetCDFCFReader

    run, out, files = exported
    reader = vtkNetCDFCFReader()
    reader.SetFileName(str(out / "netcdf-flat" / "fields-cloud.nc"))
    reader.UpdateInformation()
    names = {reader.GetVariableArrayName(i) for i in range(reader.GetNumberOfVariableArrays())}
    assert names == {"cloud_density", "air_velocity_x", "air_velocity_y", "air_velocity_z"}
    steps = reader.GetOutputInformation(0).Get(vtkStreamingDemandDrivenPipeline.TIME_STEPS())
    assert np.allclose(steps, TIMES)
    reader.UpdateTimeStep(steps[2])
    img = reader.GetOutput()
    assert type(img).__name__ == "vtkImageData"  # a Cartesian box, not wrapped onto a sphere
    x, y, z = (_nc(run, "fields.nc", f"cloud/{d}") for d in "xyz")
    assert np.allclose(img.GetBounds(), [x[0], x[-1], y[0], y[-1], z[0], z[-1]])
    arrays = _arrays(img)
    velocity = _nc(run, "fields.nc", "cloud/air_velocity")[2]
    assert np.array_equal(arrays["cloud_density"], _nc(run, "fields.nc", "cloud/cloud_density")[2].ravel(order="F"))
    assert np.array_equal(arrays["air_velocity_z"], velocity[..., 2].ravel(order="F"))
    flat = files["netcdf-flat"]
    assert {p.name for p in flat} >= {"fields-cloud.nc", "fields-terrain.nc", "particles-stream-water.nc"}
    for path in flat:
        assert cf_high_priority_failures(path) == [], path.name


def test_frames_are_selected_by_index_range_or_last(tiny_run, tmp_path):
    assert select_frames(None, 4) == [0, 1, 2, 3] and select_frames("last", 4) == [3]
    assert select_frames("0,-1", 4) == [0, 3] and select_frames("1:3", 4) == [1, 2]
    assert select_frames("::2", 4) == [0, 2]
    with pytest.raises(ScenarioError, match=r"--frames: '7' is not a frame of this run \(0..3\)"):
        select_frames("7", 4)
    files = export(tiny_run.run_dir, "vtk", frames="last", out=tmp_path)["vtk"]
    assert {p.name for p in files if p.suffix == ".vti"} == {"fields_0003.vti"}
    import pyvista as pv

    assert np.allclose(pv.get_reader(str(tmp_path / "vtk" / "run.pvd")).time_values, [0.12])


def _vdb_python():
    """An interpreter with OpenVDB's bindings: this one, or the system's (Debian's python3-openvdb)."""
    for python in (sys.executable, "/usr/bin/python3", shutil.which("python3")):
        if (
            python
            and os.path.exists(python)
            and subprocess.run(
                [
                    python,
                    "-c",
                    "import importlib.util as u, sys; sys.exit(not (u.find_spec('openvdb') or "
                    "u.find_spec('pyopenvdb')))",
                ],
                capture_output=True,
            ).returncode
            == 0
        ):
            return python
    return None


READ_VDB = """
import json, sys
try:
    import openvdb as vdb
except ImportError:
    import pyopenvdb as vdb
grids, _ = vdb.readAll(sys.argv[1])
g = grids[0]
acc = g.getConstAccessor()
print(json.dumps({"names": [x.name for x in grids], "class": str(g.gridClass),
                  "origin": list(g.transform.indexToWorld((0, 0, 0))),
                  "step": list(g.transform.indexToWorld((1, 1, 1))),
                  "values": [[list(ijk), acc.getValue(tuple(ijk))] for ijk in json.loads(sys.argv[2])]}))
"""


def test_vdb_density_reads_back_with_openvdb(tiny_run, tmp_path):
    python = _vdb_python()
    if python is None:
        pytest.skip("no Python with OpenVDB bindings here (e.g. apt-get install python3-openvdb)")
    files = export(tiny_run.run_dir, "vdb", frames="last", out=tmp_path, vdb_python=python)["vdb"]
    assert [p.name for p in files] == ["cloud-cloud_density_0003.vdb"]
    density = _nc(tiny_run, "fields.nc", "cloud/cloud_density")[3]
    probe = [list(map(int, ijk)) for ijk in np.argwhere(density > 0)[:5]] + [[0, 0, 0]]
    done = subprocess.run([python, "-c", READ_VDB, str(files[0]), json.dumps(probe)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    got = json.loads(done.stdout)
    assert got["names"] == ["density"] and got["class"] in ("fog volume", "GridClass.FOG_VOLUME")
    x, y, z = (_nc(tiny_run, "fields.nc", f"cloud/{d}") for d in "xyz")
    assert np.allclose(got["origin"], [x[0], y[0], z[0]]) and np.allclose(got["step"], [x[1], y[1], z[1]])
    assert len(got["values"]) == len(probe) > 1
    for ijk, value in got["values"]:
        assert value == pytest.approx(float(density[tuple(ijk)]), rel=1e-6)


def test_vdb_without_bindings_says_what_to_do(tiny_run, tmp_path, monkeypatch):
    from kegon.framework import vdb_writer

    try:
        vdb_writer.bindings()
        pytest.skip("this Python has OpenVDB bindings")
    except ImportError:
        pass
    monkeypatch.delenv("KEGON_VDB_PYTHON", raising=False)
    with pytest.raises(ScenarioError, match=r"--format vdb: this Python has no OpenVDB bindings.*--vdb-python"):
        export(tiny_run.run_dir, "vdb", out=tmp_path)
    with pytest.raises(ScenarioError, match=r"--vdb-python .*writing the .vdb files failed"):
        export(tiny_run.run_dir, "vdb", out=tmp_path, vdb_python=sys.executable)


def test_scenario_output_export_writes_when_the_run_completes(tmp_path):
    data = source_sink()
    data["output"]["export"] = ["netcdf-flat"]
    res = api.run(data, out=tmp_path / "run", progress=False)
    flat = res.run_dir / "export" / "netcdf-flat" / "fields-source.nc"
    with netCDF4.Dataset(flat) as nc:
        assert np.allclose(nc["time"][:], np.arange(11) * 0.1) and "y" in nc.variables
    data["output"]["export"] = ["stl"]
    with pytest.raises(ScenarioError, match=r"output.export.0: Input should be 'vtk', 'ply'"):
        api.load(data)


def test_cli_export_reports_files_and_refuses_an_unknown_format(tiny_run, tmp_path):
    cmd = [sys.executable, "-m", "kegon.framework.cli", "export", str(tiny_run.run_dir), "--out", str(tmp_path)]
    done = subprocess.run([*cmd, "--format", "obj"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "obj: 1 files" in done.stdout and (tmp_path / "obj" / "terrain.obj").exists()
    bad = subprocess.run([*cmd, "--format", "stl"], capture_output=True, text=True)
    assert bad.returncode == 2 and "--format: stl is not an export format; allowed: vtk, ply, obj, vdb" in bad.stderr
