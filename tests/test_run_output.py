"""Running end to end: the run directory, netCDF frames, rerun, kill and resume, replay, the guard."""

import json
import os
import signal
import subprocess
import sys
import time

import netCDF4
import numpy as np
import pytest
import yaml
from conftest import source_sink, toy_pair

from kegon.framework import api
from kegon.framework.core import ScenarioError, SimulationError
from kegon.framework.export import export


def test_run_directory_holds_resolved_scenario_provenance_and_summary(tmp_path):
    res = api.run(source_sink(), out=tmp_path / "run", progress=False)
    files = {p.name for p in res.run_dir.iterdir()}
    assert {
        "scenario.yaml",
        "provenance.json",
        "summary.json",
        "fields.nc",
        "diagnostics.csv",
        "checkpoint.json",
        "kegon-run.json",
    } <= files
    prov = json.loads((res.run_dir / "provenance.json").read_text())
    assert prov["seed"] == 0 and prov["machine"]["cpus"] >= 1 and "numpy" in prov["packages"]
    assert res.summary["status"] == "completed" and res.summary["windows"] == 10
    assert yaml.safe_load((res.run_dir / "scenario.yaml").read_text())["components"]["sink"]["params"] == {
        "max_step": None
    }


def test_fields_are_cf_netcdf_readable_with_xarray(tmp_path):
    res = api.run(source_sink(), out=tmp_path / "run", progress=False)
    ds = res.fields("source")
    assert ds["time"].attrs["units"] == "seconds since 1970-01-01 00:00:00"
    assert ds["time"].attrs["standard_name"] == "time"
    assert ds["y"].attrs["units"] == "1" and ds["y"].attrs["long_name"]
    assert np.allclose(ds["time"].values, np.arange(11) * 0.1)  # simulated seconds, not decoded dates
    assert np.allclose(ds["y"].values, np.sin(2 * np.pi * 0.5 * ds["time"].values))  # exact source
    with netCDF4.Dataset(res.run_dir / "fields.nc") as nc:
        assert nc.Conventions == "CF-1.8"
        assert nc.dimensions["time"].isunlimited() and "time" in nc.variables  # once, at the root
        for grp in nc.groups.values():
            assert "time" not in grp.dimensions and "time" not in grp.variables
        assert nc["source"]["y"].dimensions == ("time",)
        assert nc["source"]["y"].filters()["zlib"]  # compressed once complete


def test_existing_run_directory_is_not_overwritten_without_force(tmp_path):
    api.run(source_sink(), out=tmp_path / "run", progress=False)
    with pytest.raises(ScenarioError, match="exists and is not empty.*--force"):
        api.run(source_sink(), out=tmp_path / "run", progress=False)
    api.run(source_sink(), out=tmp_path / "run", progress=False, force=True)


def test_rerun_recording_reads_back(tmp_path):
    import rerun as rr

    res = api.run(toy_pair(window=0.1, end=1.0, rerun=True), out=tmp_path / "run", progress=False)
    reader = rr.chunk.RrdReader(str(res.run_dir / "run.rrd"))
    rows = {}
    for entity in ("/left/x", "/timing/left", "/timing/right"):
        rows[entity] = sum(
            c.to_record_batch().num_rows for c in reader.stream().filter(content=entity, is_static=False)
        )
    assert rows["/left/x"] == 11  # one per frame, the initial one included
    assert rows["/timing/left"] == 10  # one per window
    batch = next(iter(reader.stream().filter(content="/left/x", is_static=False))).to_record_batch()
    assert {"step", "sim_time"} <= set(batch.schema.names)


def test_diagnostics_record_wall_time_and_substeps(tmp_path):
    data = toy_pair(window=0.1, end=0.5)
    data["components"]["left"]["params"]["max_step"] = 0.02
    res = api.run(data, out=tmp_path / "run", progress=False)
    df = res.diagnostics()
    assert list(df["left.substeps"]) == [5] * 5 and (df["left.wall_s"] >= 0).all()


def test_guard_stops_on_non_finite_output_naming_component_port_and_window(tmp_path):
    data = toy_pair(window=0.1, end=1.0, netcdf=True, checkpoint=True)
    data["components"]["right"]["params"]["nan_after"] = 0.45
    with pytest.raises(SimulationError, match=r"right.x: 1 non-finite values after window 4"):
        api.run(data, out=tmp_path / "run", progress=False)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["status"] == "failed" and "right.x" in summary["error"]
    with netCDF4.Dataset(tmp_path / "run" / "fields.nc") as nc:
        assert nc.frames_written == 5 and np.isfinite(nc["right"]["x"][:5]).all()


def test_replay_reproduces_a_component_from_its_recorded_outputs(tmp_path):
    original = api.run(source_sink(exchange=True), out=tmp_path / "orig", progress=False)
    replayed = source_sink()
    replayed["components"]["source"] = {
        "kind": "toy",
        "impl": "replay",
        "params": {"path": str(original.run_dir), "component": "source"},
    }
    again = api.run(replayed, out=tmp_path / "replay", progress=False)
    assert np.array_equal(original.fields("sink")["z"].values, again.fields("sink")["z"].values)
    assert np.array_equal(original.fields("source")["y"].values, again.fields("source")["y"].values)


def test_replay_without_recording_is_a_clear_error(tmp_path):
    data = source_sink()
    data["components"]["source"] = {
        "kind": "toy",
        "impl": "replay",
        "params": {"path": str(tmp_path), "component": "source"},
    }
    with pytest.raises(ScenarioError, match="holds no exchange recording"):
        api.load(data)


def _cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "kegon.framework.cli", *args], capture_output=True, text=True, **kw)


def test_killed_run_keeps_frames_and_resume_gives_the_uninterrupted_result(tmp_path):
    data = toy_pair(window=0.05, end=4.0, netcdf=True, checkpoint=True)
    data["components"]["left"]["params"]["delay"] = 0.02
    scen = tmp_path / "slow.yaml"
    scen.write_text(yaml.safe_dump(data))
    killed = tmp_path / "killed"
    proc = subprocess.Popen(
        [sys.executable, "-m", "kegon.framework.cli", "run", str(scen), "--out", str(killed), "--quiet"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.time() + 60
    while time.time() < deadline:
        if _checkpoint_frames(killed) >= 8:
            break
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    frames = _frames(killed)
    assert 8 <= frames < 81, frames
    with netCDF4.Dataset(killed / "fields.nc") as nc:  # every completed frame is readable
        assert np.isfinite(nc["left"]["x"][:frames]).all()
    # and exports: the flat copy holds exactly the completed frames
    export(killed, "netcdf-flat", out=tmp_path / "killed-export")
    with netCDF4.Dataset(tmp_path / "killed-export" / "netcdf-flat" / "fields-left.nc") as nc:
        assert len(nc["time"]) == nc.frames_written == frames and np.isfinite(nc["x"][:]).all()
    out = _cli("run", "--resume", str(killed), "--quiet")
    assert out.returncode == 0, out.stderr
    data["components"]["left"]["params"]["delay"] = 0.0
    straight = api.run(data, out=tmp_path / "straight", progress=False)
    resumed = api.Results(killed)
    assert resumed.summary["status"] == "completed"
    for comp in ("left", "right"):
        a, b = straight.fields(comp), resumed.fields(comp)
        assert a["x"].shape == b["x"].shape == (81,)
        assert np.array_equal(a["x"].values, b["x"].values)  # bit-identical


def _checkpoint_frames(run_dir):
    """Frames of the last checkpoint; its manifest is replaced atomically, so it can be read while the run writes."""
    try:
        return json.loads((run_dir / "checkpoint.json").read_text())["frames"]
    except (OSError, ValueError, KeyError):
        return 0


def _frames(run_dir):
    try:
        with netCDF4.Dataset(run_dir / "fields.nc") as nc:
            return int(nc.frames_written)
    except (OSError, AttributeError, RuntimeError):
        return 0
