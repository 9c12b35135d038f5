"""Checkpoints are plain arrays and JSON: nothing in a run directory is ever unpickled, and a full disk
costs one clear line, never the last good checkpoint."""

import errno
import hashlib
import json
import os
import pickle
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import toy_pair

from kegon.framework import api, cli, registry
from kegon.framework.core import Component, ScenarioError, SimulationError, readonly, scalar


def test_a_checkpoint_is_an_npz_without_pickles_and_a_json_manifest(tmp_path):
    res = api.run(toy_pair(window=0.1, end=1.0, netcdf=True, checkpoint=True), out=tmp_path / "run", progress=False)
    m = json.loads((res.run_dir / "checkpoint.json").read_text())
    assert (m["format"], m["version"], m["k"], m["frames"]) == ("kegon-checkpoint", 1, 10, 11)
    assert m["threads"] >= 1
    assert m["scenario_sha256"] == hashlib.sha256((res.run_dir / "scenario.yaml").read_bytes()).hexdigest()
    files = m["files"]
    assert {
        "scenario.yaml",
        "provenance.json",
        "kegon-run.json",
        "diagnostics.csv",
        "fields.nc",
        m["state"]["file"],
    } == set(files)
    assert files["fields.nc"]["kind"] == "netcdf" and files["fields.nc"]["variables"]["/left/x"]["n"] == 11
    with np.load(res.run_dir / m["state"]["file"], allow_pickle=False) as z:
        assert all(z[name].dtype != object for name in z.files)
    assert not list(res.run_dir.glob("*.pkl"))
    from kegon.framework import checkpoint

    assert checkpoint.verify(res.run_dir, m) == []  # still true after fields.nc was compressed


class Payload:
    """Unpickling this runs os.makedirs(marker): what a crafted checkpoint can do."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.makedirs, (str(self.marker),))


def _pickled_dir(tmp_path, keep_marker):
    res = api.run(toy_pair(window=0.1, end=1.0, netcdf=True, checkpoint=True), out=tmp_path / "run", progress=False)
    run_dir = res.run_dir
    for p in [run_dir / "checkpoint.json", *run_dir.glob("checkpoint-*.npz")]:
        p.unlink()
    if not keep_marker:
        (run_dir / "kegon-run.json").unlink()  # as an older kegon left it
    (run_dir / "summary.json").unlink()
    marker = tmp_path / "payload-ran"
    (run_dir / "checkpoint.pkl").write_bytes(pickle.dumps({"sim": Payload(marker), "frames": 1, "threads": 1}))
    return run_dir, marker


@pytest.mark.parametrize("keep_marker", [False, True], ids=["older-kegon", "marked"])
def test_a_pickled_checkpoint_is_refused_and_never_loaded(tmp_path, keep_marker):
    run_dir, marker = _pickled_dir(tmp_path, keep_marker)
    with pytest.raises(ScenarioError, match=r"pickle \(checkpoint.pkl\).*can run code"):
        api.resume(run_dir, progress=False)
    from kegon.framework.bench import bench_scene

    with pytest.raises(ScenarioError, match=r"pickle"):
        bench_scene(None, steps=1, warmup=0, start_from=str(run_dir), progress=False)
    assert not marker.exists()


def test_bench_from_a_run_directory_reads_its_checkpoint(tmp_path):
    from kegon.framework.bench import bench_scene

    res = api.run(toy_pair(window=0.1, end=1.0, netcdf=True, checkpoint=True), out=tmp_path / "run", progress=False)
    r = bench_scene(None, steps=2, warmup=0, start_from=str(res.run_dir), progress=False)
    assert r["scenario"] == "toy-pair" and r["steps"] == 2
    from kegon.framework import workers

    assert r["threaded_wait_s_per_window"] == 0.0 and r["threaded_wait_by_kernel_s"] == {}  # no threaded kernel
    assert workers.WAITS is None  # metered only while the bench times its windows


class Opaque(Component):
    """Keeps its state in an object: not plain data."""

    kind, impl = "test", "opaque-state"
    outputs = (scalar("n", "1"),)

    def setup(self, context):
        super().setup(context)
        self.counter = type("Counter", (), {"n": 0})()

    def do_step(self, t, dt):
        self.counter.n += 1

    def get_outputs(self):
        return {"n": readonly(np.float64(self.counter.n))}

    def get_state(self):
        return {"counter": self.counter}


registry.register(Opaque)


def test_a_state_that_is_not_plain_data_stops_the_run_naming_where(tmp_path):
    data = {
        "schema_version": 1,
        "name": "opaque",
        "time": {"end": 0.3, "window": 0.1},
        "output": {"netcdf": False, "rerun": False, "checkpoint": True},
        "components": {"box": {"kind": "test", "impl": "opaque-state"}},
    }
    with pytest.raises(SimulationError, match=r"state.components.box.counter: a .*Counter is not plain data"):
        api.run(data, out=tmp_path / "run", progress=False)


def _full_after(monkeypatch, n_ok):
    """From the (n_ok + 1)-th state file on, the disk is full: a part is written, then ENOSPC."""
    from kegon.framework import statedata

    real = statedata.save_arrays
    calls = {"n": 0}

    def save(file, arrays):
        calls["n"] += 1
        if calls["n"] > n_ok:
            file.write(b"PK\x03\x04 part of a state")
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(file, arrays)

    monkeypatch.setattr(statedata, "save_arrays", save)


def _scenario_file(tmp_path):
    data = toy_pair(window=0.1, end=2.0, netcdf=True, checkpoint=True)
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(data))
    return data


def test_a_full_disk_while_checkpointing_is_one_line_and_keeps_the_last_good_checkpoint(tmp_path, monkeypatch, capsys):
    data = _scenario_file(tmp_path)
    run_dir = tmp_path / "run"
    _full_after(monkeypatch, 5)  # checkpoints of windows 0..4 are written, window 5's fails
    rc = cli.main(["run", str(tmp_path / "s.yaml"), "--out", str(run_dir), "--quiet"])
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert rc == 1
    assert err == [
        f"kegon: simulation failed: cannot write {run_dir / 'checkpoint-00000005.npz'}: No space left on "
        f"device (free some space, then continue with --resume); the checkpoint of window 4 is kept"
    ]
    manifest = json.loads((run_dir / "checkpoint.json").read_text())
    assert manifest["k"] == 4 and sorted(p.name for p in run_dir.glob("checkpoint*")) == [
        "checkpoint-00000004.npz",
        "checkpoint.json",
    ]
    assert not list(run_dir.glob("*.tmp"))
    assert json.loads((run_dir / "summary.json").read_text())["status"] == "failed"
    monkeypatch.undo()  # space is free again
    res = api.resume(run_dir, progress=False)
    straight = api.run(data, out=tmp_path / "straight", progress=False)
    assert res.summary["status"] == "completed"
    assert np.array_equal(res.fields("left")["x"].values, straight.fields("left")["x"].values)


def test_a_full_disk_for_the_summary_is_one_line_and_leaves_no_temporary_file(tmp_path, monkeypatch, capsys):
    from kegon.framework import output

    _scenario_file(tmp_path)
    real = output.atomic_write

    def atomic_write(path, data):
        if Path(path).name != "summary.json":
            return real(path, data)

        def partial(f):
            f.write(b'{"scen')
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        return real(path, partial)

    monkeypatch.setattr(output, "atomic_write", atomic_write)
    run_dir = tmp_path / "run"
    rc = cli.main(["run", str(tmp_path / "s.yaml"), "--out", str(run_dir), "--quiet"])
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert rc == 1
    assert err == [
        f"kegon: simulation failed: cannot write {run_dir / 'summary.json'}: No space left on device "
        f"(free some space, then continue with --resume); every frame and the checkpoint are written"
    ]
    assert not (run_dir / "summary.json").exists() and not list(run_dir.glob("*.tmp"))


def test_atomic_write_keeps_the_old_file_when_writing_fails(tmp_path):
    from kegon.framework.rundir import atomic_write

    target = tmp_path / "f.json"
    atomic_write(target, b"old")

    def fail(f):
        f.write(b"new, but only half")
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(OSError) as info:
        atomic_write(target, fail)
    assert info.value.filename == str(target)
    assert target.read_bytes() == b"old" and [p.name for p in tmp_path.iterdir()] == ["f.json"]


def test_a_netcdf_write_failure_is_one_line_naming_the_file(tmp_path, monkeypatch, capsys):
    from kegon.framework.output import NetCDFWriter

    data = _scenario_file(tmp_path)
    real = NetCDFWriter.write

    def write(self, sim, frame):
        if frame == 6:  # netCDF4 reports a failed sync (a full disk) as RuntimeError
            raise RuntimeError("NetCDF: HDF error")
        real(self, sim, frame)

    monkeypatch.setattr(NetCDFWriter, "write", write)
    run_dir = tmp_path / "run"
    rc = cli.main(["run", str(tmp_path / "s.yaml"), "--out", str(run_dir), "--quiet"])
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert rc == 1
    assert err == [
        f"kegon: simulation failed: cannot write {run_dir / 'fields.nc'} at window 6: NetCDF: HDF "
        f"error; every frame and checkpoint before it is kept"
    ]
    assert json.loads((run_dir / "checkpoint.json").read_text())["k"] == 5
    monkeypatch.undo()
    res = api.resume(run_dir, progress=False)
    straight = api.run(data, out=tmp_path / "straight", progress=False)
    assert np.array_equal(res.fields("left")["x"].values, straight.fields("left")["x"].values)


def test_encoding_and_decoding_a_state_leave_no_reference_cycle():
    """A checkpoint's arrays are freed as soon as it is written, not when the cyclic collector runs:
    with a recursive closure they stayed alive, and a paper-scale run grew by a state (about 120 MB)
    per frame (2.2 GB after 11 frames)."""
    import gc
    import weakref

    from kegon.framework import statedata

    big = np.arange(1000.0)
    state = {"spray": {"pos": big, "n": 3, "parts": [big[:2], (1.5, b"x")]}, "k": 7}
    gc.collect()
    gc.disable()
    try:
        tree, arrays = statedata.encode(state)
        back = statedata.decode(tree, arrays)
        assert back["spray"]["pos"] is big and back["spray"]["parts"][1] == (1.5, b"x")
        held = [weakref.ref(a) for a in arrays.values()]
        del state, back, arrays, big
        assert gc.collect() == 0  # nothing was left to the cyclic collector
        assert all(ref() is None for ref in held)  # freed by reference counting alone
    finally:
        gc.enable()


def test_an_array_held_twice_is_stored_once_and_comes_back_as_one_object():
    """After a window the scheduler's previous and published outputs are the same arrays: stored once
    (47 of a paper-scale checkpoint's 172 MB were the second copy), decoded as one object, as they were."""
    from kegon.framework import statedata

    shared, equal = np.arange(6.0), np.arange(6.0)
    tree, arrays = statedata.encode({"published": {"u": shared}, "previous": {"u": shared, "v": equal}})
    assert len(arrays) == 2  # shared once, and the equal but distinct array on its own
    back = statedata.decode(tree, arrays)
    assert back["published"]["u"] is back["previous"]["u"]
    assert back["previous"]["v"] is not back["previous"]["u"]
    np.testing.assert_array_equal(back["previous"]["v"], equal)
