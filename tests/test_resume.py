"""Resume: it checks the directory before writing, continues bit-identically after kill -9, SIGINT,
SIGTERM or SIGHUP, and continues the same rerun recording."""

import hashlib
import json
import os
import random
import re
import signal
import subprocess
import sys
import time

import netCDF4
import numpy as np
import pytest
import yaml
from conftest import toy_pair

from kegon.framework import api
from kegon.framework.core import ScenarioError
from kegon.framework.scheduler import Observer


class StopAt(Observer):
    """Asks the run to stop after window ``k``, as the signal handler does."""

    def __init__(self, k):
        self.k = k

    def on_window(self, sim):
        if sim.k == self.k:
            sim.stop_signal = signal.SIGINT


def stopped_run(run_dir, monkeypatch, k=10, **output):
    """A toy run stopped after window k: what a Ctrl-C leaves."""
    real = api.observers_for
    monkeypatch.setattr(api, "observers_for", lambda *a, **kw: [*real(*a, **kw), StopAt(k)])
    data = toy_pair(window=0.05, end=2.0, netcdf=True, checkpoint=True, **output)
    with pytest.raises(KeyboardInterrupt):
        api.run(data, out=run_dir, progress=False)
    monkeypatch.setattr(api, "observers_for", real)
    return data


def snapshot(run_dir):
    return {
        p.name: (p.stat().st_size, p.stat().st_mtime_ns, hashlib.sha256(p.read_bytes()).hexdigest())
        for p in sorted(run_dir.iterdir())
        if p.is_file()
    }


def _cli(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "kegon.framework.cli", *args], capture_output=True, text=True, cwd=cwd, timeout=120
    )


def _set_value(run_dir):
    with netCDF4.Dataset(run_dir / "fields.nc", "a") as nc:
        nc["left"]["x"][2] = 0.5


def _truncate(name, keep=0.5):
    def damage(run_dir):
        path = run_dir / name if name != "state" else next(run_dir.glob("checkpoint-*.npz"))
        data = path.read_bytes()
        path.write_bytes(data[: int(len(data) * keep)])

    return damage


def _write(name, text):
    return lambda run_dir: (run_dir / name).write_text(text)


def _delete(name):
    return lambda run_dir: (run_dir / name).unlink()


DAMAGES = {
    "fields.nc deleted": (_delete("fields.nc"), "fields.nc: missing"),
    "diagnostics.csv deleted": (_delete("diagnostics.csv"), "diagnostics.csv: missing"),
    "fields.nc value changed": (_set_value, "fields.nc: damaged: the values of /left/x differ"),
    "diagnostics.csv truncated": (_truncate("diagnostics.csv"), "diagnostics.csv: damaged"),
    "scenario.yaml corrupt": (_write("scenario.yaml", "time: {end: [\n"), "scenario.yaml: damaged"),
    "scenario.yaml is 42": (_write("scenario.yaml", "42\n"), "scenario.yaml: damaged"),
    "state truncated": (_truncate("state"), r"checkpoint-00000010.npz: damaged"),
    "manifest truncated": (_truncate("checkpoint.json"), "checkpoint.json is damaged"),
    "manifest is a list": (_write("checkpoint.json", "[]"), "checkpoint.json is not a kegon checkpoint"),
    "manifest from the future": (lambda d: _edit_manifest(d, version=99), "has version 99"),
    "manifest names ../": (lambda d: _edit_manifest(d, files={"../outside": {}}), "outside the run directory"),
}


def _edit_manifest(run_dir, **changes):
    m = json.loads((run_dir / "checkpoint.json").read_text())
    for key, value in changes.items():
        m[key] = {**m[key], **value} if isinstance(value, dict) else value
    (run_dir / "checkpoint.json").write_text(json.dumps(m))


@pytest.mark.parametrize("case", list(DAMAGES))
def test_resume_names_what_is_missing_or_damaged_and_changes_nothing(tmp_path, monkeypatch, case):
    damage, message = DAMAGES[case]
    run_dir = tmp_path / "run"
    stopped_run(run_dir, monkeypatch)
    damage(run_dir)
    before = snapshot(run_dir)
    out = _cli("run", "--resume", str(run_dir), "--quiet")
    assert out.returncode == 2, out.stderr
    assert "Traceback" not in out.stderr
    assert re.search(message, out.stderr), out.stderr
    assert snapshot(run_dir) == before  # nothing was written


def test_a_truncated_state_whose_checksum_was_updated_is_still_refused(tmp_path, monkeypatch):
    run_dir = tmp_path / "run"
    stopped_run(run_dir, monkeypatch)
    _truncate("state")(run_dir)
    state = next(run_dir.glob("checkpoint-*.npz"))
    m = json.loads((run_dir / "checkpoint.json").read_text())
    m["files"][state.name] = {
        "kind": "whole",
        "bytes": state.stat().st_size,
        "sha256": hashlib.sha256(state.read_bytes()).hexdigest(),
    }
    (run_dir / "checkpoint.json").write_text(json.dumps(m))
    with pytest.raises(ScenarioError, match="the checkpoint's state is damaged: not a readable array file"):
        api.resume(run_dir, progress=False)


def test_resuming_a_complete_run_writes_nothing(tmp_path):
    res = api.run(
        toy_pair(window=0.1, end=0.5, netcdf=True, checkpoint=True, rerun=True), out=tmp_path / "run", progress=False
    )
    before = snapshot(res.run_dir)
    out = _cli("run", "--resume", str(res.run_dir))
    assert out.returncode == 0 and "already complete" in out.stderr, out.stderr
    assert snapshot(res.run_dir) == before  # no empty run-resumed-K.rrd


def _recording_id(path):
    import rerun as rr

    [entry] = rr.chunk.RrdReader(str(path)).recordings()
    return entry.recording_id


def test_a_resumed_run_continues_the_same_recording(tmp_path, monkeypatch):
    run_dir = tmp_path / "run"
    stopped_run(run_dir, monkeypatch, rerun=True)
    api.resume(run_dir, progress=False)
    marker = json.loads((run_dir / "kegon-run.json").read_text())
    assert _recording_id(run_dir / "run.rrd") == _recording_id(run_dir / "run-resumed-10.rrd") == marker["recording_id"]
    other = api.run(toy_pair(window=0.1, end=0.3, rerun=True), out=tmp_path / "other", progress=False)
    assert _recording_id(other.run_dir / "run.rrd") != marker["recording_id"]  # runs are told apart


def test_resume_follows_no_rerun(tmp_path, monkeypatch):
    first, second = tmp_path / "first", tmp_path / "second"
    stopped_run(first, monkeypatch, rerun=True)
    out = _cli("run", "--resume", str(first), "--no-rerun", "--quiet")
    assert out.returncode == 0, out.stderr
    assert not list(first.glob("run-resumed-*.rrd"))
    real = api.observers_for  # a run started with --no-rerun is resumed without a recording too
    monkeypatch.setattr(api, "observers_for", lambda *a, **kw: [*real(*a, **kw), StopAt(10)])
    with pytest.raises(KeyboardInterrupt):
        api.run(
            toy_pair(window=0.05, end=2.0, netcdf=True, checkpoint=True, rerun=True),
            out=second,
            progress=False,
            rerun=False,
        )
    monkeypatch.setattr(api, "observers_for", real)
    api.resume(second, progress=False)
    assert not list(second.glob("*.rrd"))


def slow_scenario(tmp_path, end=4.0):
    data = toy_pair(window=0.05, end=end, netcdf=True, checkpoint=True)
    data["components"]["left"]["params"]["delay"] = 0.02
    (tmp_path / "slow.yaml").write_text(yaml.safe_dump(data))
    return data


def _checkpoint_frames(run_dir):
    try:
        return json.loads((run_dir / "checkpoint.json").read_text())["frames"]
    except (OSError, ValueError, KeyError):
        return 0


def _start(tmp_path, *args):
    return subprocess.Popen(
        [sys.executable, "-m", "kegon.framework.cli", "run", *args, "--quiet"],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for_frames(run_dir, n, timeout=60):
    deadline = time.time() + timeout
    while time.time() < deadline and _checkpoint_frames(run_dir) < n:
        time.sleep(0.02)


def _assert_same_as_straight(data, run_dir, tmp_path):
    data = json.loads(json.dumps(data))
    data["components"]["left"]["params"]["delay"] = 0.0
    straight = api.run(data, out=tmp_path / "straight", progress=False)
    resumed = api.Results(run_dir)
    assert resumed.summary["status"] == "completed"
    for comp in ("left", "right"):
        a, b = straight.fields(comp), resumed.fields(comp)
        assert a["x"].shape == b["x"].shape == (81,)
        assert np.array_equal(a["x"].values, b["x"].values)  # bit-identical
    assert list(straight.diagnostics()["t_end_s"]) == list(resumed.diagnostics()["t_end_s"])


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP], ids=["SIGINT", "SIGTERM", "SIGHUP"])
def test_a_signal_stops_at_a_window_boundary_and_resume_is_bit_identical(tmp_path, sig):
    data = slow_scenario(tmp_path)
    proc = _start(tmp_path, "slow.yaml", "--out", "runs/x")
    run_dir = tmp_path / "runs" / "x"
    _wait_for_frames(run_dir, 5)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, err
    name = signal.Signals(sig).name
    assert f"interrupted by {name}" in err and "Continue with: kegon run --resume runs/x\n" in err, err
    assert "Traceback" not in err
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["status"] == "interrupted" and name in summary["error"]
    assert "kegon run --resume runs/x" in summary["error"]
    manifest = json.loads((run_dir / "checkpoint.json").read_text())
    assert manifest["k"] == summary["windows"] > 0  # the checkpoint is at the window where it stopped
    assert not list(run_dir.glob("*.tmp"))
    out = _cli("run", "--resume", "runs/x", "--quiet", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    _assert_same_as_straight(data, run_dir, tmp_path)


def test_kill_9_at_any_moment_then_resume_is_bit_identical(tmp_path):
    data = slow_scenario(tmp_path)
    run_dir = tmp_path / "killed"
    rng = random.Random(12)
    proc = _start(tmp_path, "slow.yaml", "--out", "killed")
    for attempt in range(3):  # killed at a random moment, resumed, killed again while resuming ...
        _wait_for_frames(run_dir, 1)
        time.sleep(rng.uniform(0.0, 0.5))
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        if attempt == 0:
            assert 1 <= _checkpoint_frames(run_dir) < 81 and not (run_dir / "summary.json").exists()
        proc = _start(tmp_path, "--resume", "killed")
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    _assert_same_as_straight(data, run_dir, tmp_path)
