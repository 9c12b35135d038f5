"""Run directories: one writer at a time, --force only on kegon's own directories, runs stay under runs/."""

import json
import os
import socket
import subprocess
import sys
import time

import pytest
import yaml
from conftest import source_sink, toy_pair

from kegon.framework import api
from kegon.framework.core import ScenarioError


def _cli(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "kegon.framework.cli", *args], capture_output=True, text=True, cwd=cwd, timeout=120
    )


def _slow_run(tmp_path, run_dir, end=3.0):
    data = toy_pair(window=0.05, end=end, netcdf=True, checkpoint=True)
    data["components"]["left"]["params"]["delay"] = 0.02
    path = tmp_path / "slow.yaml"
    path.write_text(yaml.safe_dump(data))
    proc = subprocess.Popen(
        [sys.executable, "-m", "kegon.framework.cli", "run", str(path), "--out", str(run_dir), "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.time() + 60
    while time.time() < deadline and not (run_dir / "checkpoint.json").exists():
        time.sleep(0.05)
    return proc


def test_a_second_writer_is_refused_naming_the_holder(tmp_path):
    run_dir = tmp_path / "shared"
    proc = _slow_run(tmp_path, run_dir)
    try:
        holder = f"process {proc.pid} on {socket.gethostname()}"
        for attempt in (
            lambda: api.run(source_sink(), out=run_dir, progress=False),
            lambda: api.run(source_sink(), out=run_dir, progress=False, force=True),
            lambda: api.resume(run_dir, progress=False),
        ):
            with pytest.raises(ScenarioError, match=f"in use by {holder}"):
                attempt()
    finally:
        _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert api.Results(run_dir).summary["status"] == "completed"
    assert api.Results(run_dir).scenario["name"] == "toy-pair"  # the other run's scenario never got in
    assert not (run_dir / "run.lock.json").exists()  # the holder's note goes with the lock


def test_force_removes_only_a_kegon_run_directory(tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("my notes")
    with pytest.raises(ScenarioError, match="--force removes only a kegon run directory.*nothing was removed"):
        api.run(source_sink(), out=mine, progress=False, force=True)
    assert (mine / "notes.txt").read_text() == "my notes" and sorted(p.name for p in mine.iterdir()) == [
        "notes.txt",
        "run.lock",
    ]
    first = api.run(source_sink(), out=tmp_path / "run", progress=False)
    marker = json.loads((first.run_dir / "kegon-run.json").read_text())
    (first.run_dir / "extra.txt").write_text("left by the first run")
    again = api.run(source_sink(), out=tmp_path / "run", progress=False, force=True)
    assert again.summary["status"] == "completed" and not (again.run_dir / "extra.txt").exists()
    assert json.loads((again.run_dir / "kegon-run.json").read_text())["recording_id"] != marker["recording_id"]


def test_out_naming_a_regular_file_is_a_clear_error(tmp_path):
    (tmp_path / "file").write_text("not a directory")
    scen = tmp_path / "s.yaml"
    scen.write_text(yaml.safe_dump(source_sink()))
    out = _cli("run", str(scen), "--out", str(tmp_path / "file"), "--quiet")
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert "is a file, not a directory" in out.stderr
    out = _cli("run", str(scen), "--out", str(tmp_path / "file" / "below"), "--quiet")
    assert out.returncode == 2 and "Traceback" not in out.stderr and "cannot create the directory" in out.stderr


@pytest.mark.parametrize("name", ["../../escaped", "/ABS/escaped", ".hidden", "a/b", "", "x" * 101])
def test_a_scenario_name_cannot_place_the_run_outside_runs(tmp_path, name):
    name = name.replace("/ABS", str(tmp_path))
    data = source_sink()
    data["name"] = name
    with pytest.raises(ScenarioError, match="name: String should match pattern"):
        api.load(data)
    cwd = tmp_path / "a" / "b" / "c"
    cwd.mkdir(parents=True)
    (cwd / "s.yaml").write_text(yaml.safe_dump(data))
    out = _cli("run", "s.yaml", "--quiet", cwd=cwd)
    assert out.returncode == 2 and "Traceback" not in out.stderr and "name" in out.stderr
    created = [p for p in tmp_path.rglob("*") if p.is_dir() and p.name.startswith(("escaped", "runs"))]
    assert created == []


def test_a_run_without_out_lands_in_runs(tmp_path):
    scen = tmp_path / "s.yaml"
    scen.write_text(yaml.safe_dump(source_sink()))
    out = _cli("run", str(scen), "--quiet", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    [run] = list((tmp_path / "runs").iterdir())
    assert run.name.startswith("source-sink-") and (run / "kegon-run.json").is_file()


@pytest.mark.parametrize("name", ["../x", "a/b", ".x", "a b"])
def test_component_names_are_plain_names(name):
    data = source_sink()
    data["components"][name] = data["components"].pop("sink")
    with pytest.raises(ScenarioError, match=r"components: .* is not a plain name"):
        api.load(data)


def test_sweep_variant_names_are_plain_directory_names(tmp_path):
    from kegon.framework.rundir import name_problem
    from kegon.framework.sweep import _variant_dir, variant_name

    for i, values in enumerate(
        [
            {"components.left.params.hold": "../../evil"},
            {"a.b": "/etc/passwd"},
            {"grid": [40, 40, 40]},
            {"x": "a b\x00c"},
            {"y": "." * 300},
        ]
    ):
        name = variant_name(i, values)
        assert name_problem(name) is None, name
        assert _variant_dir(tmp_path, name).parent == tmp_path
    assert variant_name(3, {"components.terrain.params.rock.height": 40.0}) == "v003-height=40.0"


def test_the_lock_is_released_when_its_holder_is_killed(tmp_path):
    run_dir = tmp_path / "run"
    proc = _slow_run(tmp_path, run_dir, end=1.0)
    proc.kill()
    proc.wait()
    res = api.resume(run_dir, progress=False)  # no stale lock: kill -9 releases it
    assert res.summary["status"] == "completed"


def test_a_lock_held_in_this_process_refuses_too(tmp_path):
    from kegon.framework.rundir import RunLock

    run = api.run(source_sink(end=0.3), out=tmp_path / "run", progress=False)
    lock = RunLock(run.run_dir, "--out").acquire()
    try:
        with pytest.raises(ScenarioError, match=f"in use by process {os.getpid()}"):
            api.run(source_sink(end=0.3), out=run.run_dir, progress=False, force=True)
    finally:
        lock.release()
