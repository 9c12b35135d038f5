"""The kegon command end to end, in a subprocess as a user runs it."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import toy_pair

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def kegon(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "kegon.framework.cli", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=300)


def test_help_lists_the_commands():
    out = kegon("--help")
    assert out.returncode == 0
    for cmd in ("run", "validate", "components", "schema", "bench"):
        assert cmd in out.stdout


def test_toy_scenario_runs_end_to_end(tmp_path):
    out = kegon("run", str(SCENARIOS / "toy-coupled.yaml"), "--out", str(tmp_path / "run"), "--scheme", "implicit")
    assert out.returncode == 0, out.stderr
    assert "completed: 40 windows" in out.stdout
    assert "wall time by component" in out.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["scheme"] == "implicit" and summary["last_window"]["iterations"] >= 2
    assert (tmp_path / "run" / "run.rrd").stat().st_size > 0


def test_bad_input_gives_every_problem_and_no_traceback(tmp_path):
    data = toy_pair()
    data["components"]["left"]["params"]["hold"] = "cubic"
    data["time"]["window"] = 0
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    out = kegon("validate", str(path), "--set", "components.right.impl=nope")
    assert out.returncode == 2
    assert "Traceback" not in out.stderr
    assert "problems:" in out.stderr and "time.window" in out.stderr and "hold" in out.stderr
    assert "'nope' for kind 'toy'; registered: linear-ode, replay, fmu" not in out.stderr  # sorted names:
    assert "registered:" in out.stderr and "linear-ode" in out.stderr


def test_missing_file_is_reported_not_raised(tmp_path):
    out = kegon("run", str(tmp_path / "none.yaml"))
    assert out.returncode == 2 and "no such scenario file" in out.stderr and "Traceback" not in out.stderr


def test_validate_describes_the_plan():
    out = kegon("validate", str(SCENARIOS / "toy-coupled.yaml"))
    assert out.returncode == 0 and "valid" in out.stdout and "right.x -> left.u (lagged)" in out.stdout


def test_components_lists_ports_and_parameter_schema():
    out = kegon("components", "toy", "--json")
    assert out.returncode == 0
    entries = {f"{e['kind']}.{e['impl']}": e for e in json.loads(out.stdout)}
    ode = entries["toy.linear-ode"]
    assert [p["name"] for p in ode["inputs"]] == ["u"] and [p["name"] for p in ode["outputs"]] == ["x"]
    hold = next(r for r in ode["parameters"] if r["name"] == "hold")
    assert hold["choices"] == ["constant", "linear"] and hold["default"] == "constant"
    text = kegon("components", "toy")
    assert "param  max_step" in text.stdout and "[s]" in text.stdout


def test_schema_is_json_schema():
    out = kegon("schema")
    assert out.returncode == 0 and json.loads(out.stdout)["title"] == "Scenario"


def test_unknown_benchmark_lists_the_available_ones():
    out = kegon("bench", "nothing")
    assert out.returncode == 2 and "available:" in out.stderr


def test_fmu_scenario_runs_end_to_end_from_the_cli(lag_fmu, tmp_path):
    data = {"schema_version": 1, "name": "fmu-sink", "time": {"end": 1.0, "window": 0.1},
            "components": {"lag": {"kind": "driver", "impl": "fmu", "path": str(lag_fmu),
                                   "params": {"parameters": {"k": 2.0}}},
                           "sink": {"kind": "driver", "impl": "fmu", "path": str(lag_fmu)}},
            "connections": [{"from": "lag.y", "to": "sink.u"}]}   # two FMU instances in series, K -> K
    path = tmp_path / "fmu.yaml"
    path.write_text(yaml.safe_dump(data))
    out = kegon("run", str(path), "--out", str(tmp_path / "run"), "--scheme", "implicit")
    assert out.returncode == 0, out.stderr
    import xarray as xr
    y = xr.open_dataset(tmp_path / "run" / "fields.nc", group="lag")["y"].values
    assert y[-1] == pytest.approx(1 - np.exp(-2.0), abs=1e-12)
