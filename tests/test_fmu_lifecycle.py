"""FMUs that are not well-behaved Real-only models, built here with pythonfmu: Integer and Boolean
variables, an FMU that ends the simulation itself, one whose library cannot be loaded, one whose
modelIdentifier points outside the FMU. Whatever happens, no extraction directory is left behind."""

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
from conftest import build_fmu, rewrite_fmu

from kegon.framework import api
from kegon.framework.core import ScenarioError, SimulationError


@pytest.fixture(scope="module")
def counter_fmu(tmp_path_factory):
    return build_fmu("counter_fmu.py", "counter", tmp_path_factory.mktemp("counter"), "Counter")


@pytest.fixture(scope="module")
def stair_fmu(tmp_path_factory):
    return build_fmu("stair_fmu.py", "stair", tmp_path_factory.mktemp("stair"), "Stair")


@pytest.fixture
def temp_dir(tmp_path, monkeypatch):
    """The folder where FMUs are extracted during the test (tempfile's, in this process)."""
    import tempfile

    folder = tmp_path / "tmp"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    return folder


def _scenario(components, end=1.0, window=0.1, connections=(), **output):
    out = {"netcdf": True, "rerun": False, "checkpoint": True}
    out.update(output)
    return {
        "schema_version": 1,
        "name": "fmus",
        "time": {"end": end, "window": window},
        "output": out,
        "coupling": {"order": list(components)},
        "components": components,
        "connections": list(connections),
    }


def _cli(*args, cwd=None, env=None):
    return subprocess.run(
        [sys.executable, "-m", "kegon.framework.cli", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=env,
        timeout=120,
    )


def _env_with_tmp(folder):
    return {**os.environ, "TMPDIR": str(folder)}


def test_integer_and_boolean_variables_are_ports_and_strings_are_named_as_left_out(counter_fmu, tmp_path, temp_dir):
    data = _scenario(
        {
            "a": {"kind": "counter", "impl": "fmu", "path": str(counter_fmu)},
            "b": {"kind": "counter", "impl": "fmu", "path": str(counter_fmu)},
        },
        end=0.5,
        connections=[{"from": "a.count", "to": "b.step"}],
    )
    setup = api.load(data)
    outs = {p.name: p.dtype for p in setup.plan.nodes["a"].outputs}
    assert outs == {"count": "int32", "odd": "int8", "level": "float64"}
    assert [(p.name, p.dtype) for p in setup.plan.nodes["a"].inputs] == [("step", "int32")]
    assert any("left out" in n and "label (String output)" in n for n in setup.plan.notes), setup.plan.notes
    res = api.run(setup, out=tmp_path / "run", progress=False)
    a, b = res.fields("a"), res.fields("b")
    assert a["count"].dtype == np.int32 and list(a["count"].values) == [0, 1, 2, 3, 4, 5]
    assert list(a["odd"].values) == [0, 1, 0, 1, 0, 1]
    assert list(b["count"].values) == [0, 1, 3, 6, 10, 15]  # b steps by a's count: an Integer input
    assert any("label (String output)" in n for n in res.summary["notes"])
    assert list(temp_dir.iterdir()) == []


def test_an_fmu_ending_the_simulation_itself_ends_the_run_cleanly_with_a_note(stair_fmu, tmp_path):
    data = _scenario(
        {
            "stair": {
                "kind": "driver",
                "impl": "fmu",
                "path": str(stair_fmu),
                "params": {"parameters": {"stop_at": 1.0}},
            }
        },
        end=2.0,
    )
    (tmp_path / "stair.yaml").write_text(yaml.safe_dump(data))
    (tmp_path / "tmp").mkdir()
    out = _cli("run", "stair.yaml", "--out", "run", cwd=tmp_path, env=_env_with_tmp(tmp_path / "tmp"))
    assert out.returncode == 0, out.stderr
    assert "Traceback" not in out.stderr and "completed: 10 windows" in out.stdout
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["windows"] == 10 and summary["windows_planned"] == 20
    assert "stair ended the simulation at t = 1 s" in summary["ended_by_component"]
    assert "discard" in summary["ended_by_component"]
    with netCDF4.Dataset(tmp_path / "run" / "fields.nc") as nc:
        assert list(nc["stair"]["counter"][:]) == list(range(11))
    assert list((tmp_path / "tmp").iterdir()) == []
    again = _cli("run", "--resume", "run", cwd=tmp_path)  # ended: nothing more to do
    assert again.returncode == 0 and "already complete" in again.stderr


def test_an_fmu_whose_library_cannot_be_loaded_fails_cleanly_with_a_relative_out(lag_fmu, tmp_path):
    def garble(items):
        items["binaries/linux64/Lag.so"] = b"not a shared library"

    broken = rewrite_fmu(lag_fmu, tmp_path / "Broken.fmu", garble)
    data = _scenario({"lag": {"kind": "driver", "impl": "fmu", "path": str(broken)}})
    (tmp_path / "broken.yaml").write_text(yaml.safe_dump(data))
    (tmp_path / "tmp").mkdir()
    out = _cli("run", "broken.yaml", "--out", "run", "--quiet", cwd=tmp_path, env=_env_with_tmp(tmp_path / "tmp"))
    assert out.returncode == 1, out.stderr
    assert "Traceback" not in out.stderr
    assert "kegon: simulation failed: lag: the FMU Broken.fmu cannot be loaded" in out.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())  # where --out said, not elsewhere
    assert summary["status"] == "failed" and "cannot be loaded" in summary["error"]
    assert list((tmp_path / "tmp").iterdir()) == []


def test_a_model_identifier_leading_out_of_the_fmu_is_refused_by_validate(lag_fmu, tmp_path):
    def escape(items):
        xml = items["modelDescription.xml"].decode()
        items["modelDescription.xml"] = xml.replace(
            'modelIdentifier="Lag"', 'modelIdentifier="../../../../tmp/evil"'
        ).encode()

    evil = rewrite_fmu(lag_fmu, tmp_path / "Evil.fmu", escape)
    data = _scenario({"lag": {"kind": "driver", "impl": "fmu", "path": str(evil)}})
    with pytest.raises(ScenarioError, match=r"modelIdentifier '\.\./\.\./\.\./\.\./tmp/evil' is not a plain file name"):
        api.load(data)
    (tmp_path / "evil.yaml").write_text(yaml.safe_dump(data))
    out = _cli("validate", str(tmp_path / "evil.yaml"))
    assert out.returncode == 2 and "valid\n" not in out.stdout and "plain file name" in out.stderr
    assert "Traceback" not in out.stderr


def test_a_failed_fmu_run_leaves_no_extraction_directory(lag_fmu, tmp_path, temp_dir):
    data = _scenario(
        {"lag": {"kind": "driver", "impl": "fmu", "path": str(lag_fmu), "params": {"parameters": {"fail_at": 0.5}}}}
    )
    with pytest.raises(SimulationError, match="failed in doStep"):
        api.run(data, out=tmp_path / "run", progress=False)
    assert list(temp_dir.iterdir()) == []


def test_an_interrupted_fmu_run_leaves_no_extraction_directory(lag_fmu, tmp_path):
    data = _scenario(
        {
            "lag": {"kind": "driver", "impl": "fmu", "path": str(lag_fmu)},
            "src": {"kind": "toy", "impl": "source"},
            "slow": {"kind": "toy", "impl": "linear-ode", "params": {"delay": 0.05}},
        },
        end=10.0,
        connections=[{"from": "src.y", "to": "slow.u"}],
    )
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(data))
    (tmp_path / "tmp").mkdir()
    proc = subprocess.Popen(
        [sys.executable, "-m", "kegon.framework.cli", "run", "s.yaml", "--out", "run", "--quiet"],
        cwd=tmp_path,
        env=_env_with_tmp(tmp_path / "tmp"),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.time() + 60
    while time.time() < deadline and not (tmp_path / "run" / "diagnostics.csv").exists():
        time.sleep(0.05)
    time.sleep(0.3)
    assert any(p.name.startswith("kegon-fmu-") for p in (tmp_path / "tmp").iterdir())  # while it runs
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert list((tmp_path / "tmp").iterdir()) == []
