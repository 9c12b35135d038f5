"""What the rerun recording of a small coupled run holds: its own recording, the cloud as a volume, one
unit per plot, the diagnostics, the timings without compilation, the notes."""

import json

import numpy as np
import pytest
from conftest import tiny_falls, toy_pair

from kegon.framework import api
from kegon.framework.rerun_log import _volume_values, plot_groups, scalar_ports, side_camera
from kegon.framework.scheduler import Simulation


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    data = tiny_falls(end=0.16, window=0.04, rerun=True)
    return api.run(data, out=tmp_path_factory.mktemp("rr") / "tiny-run", progress=False)


def _reader(res):
    import rerun as rr

    return rr.chunk.RrdReader(str(res.run_dir / "run.rrd"))


def test_the_recording_is_the_run_directory_s_own(recorded):
    [entry] = _reader(recorded).recordings()
    marker = json.loads((recorded.run_dir / "kegon-run.json").read_text())
    assert entry.recording_id == marker["recording_id"]
    names = [
        row.get("RecordingInfo:name")
        for c in _reader(recorded).stream().filter(content="/__properties")
        for row in c.to_record_batch().to_pylist()
    ]
    assert ["tiny-run"] in names


def test_the_cloud_is_a_volume_with_a_fixed_value_range(recorded):
    chunks = list(_reader(recorded).stream().filter(content="/cloud/cloud_density", is_static=False))
    assert chunks
    names = chunks[0].to_record_batch().schema.names
    assert "Volume3D:values" in names and "Volume3D:value_range" in names
    ranges = {tuple(np.ravel(r["Volume3D:value_range"])) for c in chunks for r in c.to_record_batch().to_pylist()}
    assert len(ranges) == 1  # one colour scale over the whole run


def test_volume_values_are_log10_float16_in_zyx_order_and_hidden_below_the_range():
    field = np.zeros((4, 3, 2))
    field[3, 0, 1] = 1e6  # beyond float16's range before the log
    field[1, 2, 0] = 100.0  # below the range: not drawn
    values, rng = _volume_values(field, (500.0, 1e6), log=True)
    assert values.dtype == np.float16 and values.shape == (2, 3, 4)
    assert rng == pytest.approx([np.log10(500.0), 6.0])
    assert values[1, 0, 3] == pytest.approx(6.0, abs=1e-2)
    assert values[0, 2, 1] < rng[0] and values[0, 0, 0] < rng[0]


def test_each_plot_holds_one_unit(recorded):
    setup = api.load(tiny_falls())
    sim = Simulation(setup.scenario, setup.plan)
    units = {f"/{n}/{p.name}": p.units for n, p in scalar_ports(sim, ["*"])}
    groups = plot_groups(sim, ["*"])
    assert len(groups) >= 3
    for title, paths in groups:
        assert len({units[p] for p in paths}) == 1 and f"[{units[paths[0]]}]" in title
    together = next(paths for _, paths in groups if "/measures/cloud_mass" in paths)
    assert "/measures/beyond_crest_share" not in together


def test_diagnostics_timings_and_notes_are_recorded(recorded):
    paths = {c.entity_path for c in _reader(recorded).stream().filter(is_static=False)}
    assert {"/diagnostics/spray/present", "/timing/cloud", "/measures/outflow_share", "/notes"} <= paths
    notes = [
        r["TextLog:text"][0]
        for c in _reader(recorded).stream().filter(content="/notes")
        for r in c.to_record_batch().to_pylist()
    ]
    assert any("kernels ready in" in n for n in notes) and any("completed at window 4" in n for n in notes)


def test_the_default_camera_looks_from_the_side():
    eye, target = side_camera((np.zeros(3), np.array([240.0, 160.0, 200.0])))
    assert eye[0] == target[0] and eye[1] < 0 < target[1]  # from low y, straight along +y
    assert side_camera(None) is None


def test_a_scene_without_3d_content_records_only_plots(tmp_path):
    res = api.run(toy_pair(rerun=True), out=tmp_path / "toy", progress=False)
    paths = {c.entity_path for c in _reader(res).stream().filter(is_static=False)}
    assert "/left/x" in paths and "/timing/left" in paths


def test_display_metadata_is_checked_and_survives_the_netcdf_file(tmp_path):
    import netCDF4

    from kegon.framework import cfnetcdf as cfnc
    from kegon.framework.core import Display, particles

    with pytest.raises(ValueError, match="low > 0 on a log scale"):
        Display(value_range=(0.0, 1e6))
    with pytest.raises(ValueError, match="0-255"):
        Display(color=(300, 0, 0))
    with pytest.raises(ValueError, match="opacity lies in 0-1"):
        Display(opacity=1.5)
    display = Display(
        label="cloud density D_c", radius=0.25, color=(10, 20, 30), value_range=(500.0, 1e6), log=True, opacity=0.25
    )
    port = particles("p", "m", group="g", display=display)
    with netCDF4.Dataset(tmp_path / "d.nc", "w") as nc:
        nc.createDimension("n", 1)
        cfnc.set_attrs(nc.createVariable("p", "f4", ("n",)), port)
        cfnc.set_attrs(nc.createVariable("q", "f4", ("n",)), particles("q", "m", group="g"))
    with netCDF4.Dataset(tmp_path / "d.nc") as nc:
        assert cfnc.display_of(nc["p"]) == display and cfnc.display_of(nc["q"]) is None
