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
    return subprocess.run(
        [sys.executable, "-m", "kegon.framework.cli", *args], capture_output=True, text=True, cwd=cwd, timeout=300
    )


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
    assert out.returncode == 0 and "Scenario" in json.loads(out.stdout)["$defs"]
    study = json.loads(kegon("schema", "--only", "study").stdout)
    assert study["$ref"] == "#/$defs/Study"


def test_version():
    from importlib.metadata import version

    out = kegon("--version")
    assert out.returncode == 0 and out.stdout.strip() == f"kegon {version('kegon')}"


@pytest.mark.parametrize(
    "command",
    [
        ["--help"],
        ["run", "--help"],
        ["sweep", "--help"],
        ["render", "--help"],
        ["study", "--help"],
        ["export", "--help"],
        ["bench", "scene", "--help"],
        ["components", "toy"],
    ],
)
def test_help_is_plain_text(command):
    out = kegon(*command)
    assert out.returncode == 0 and out.stdout.strip()
    assert "`" not in out.stdout and ":mod:" not in out.stdout and ":class:" not in out.stdout


def test_set_errors_are_blamed_on_set_with_a_suggestion():
    out = kegon(
        "validate",
        str(SCENARIOS / "kegon-falls.yaml"),
        "--set",
        "components.clod.params.grid=1",
        "--set",
        "time.edn=3",
        "--set",
        "components.cloud.impl=stable-fluid",
    )
    assert out.returncode == 2, out.stderr
    lines = [l.strip() for l in out.stderr.splitlines()[1:]]
    assert len(lines) == 3, out.stderr
    assert all(l.startswith("--set") for l in lines), out.stderr  # never a line of the file
    assert "no component 'clod'" in lines[0] and "did you mean 'cloud'?" in lines[0]
    assert any("time.edn" in l and "did you mean 'end'?" in l for l in lines)
    assert any("did you mean 'stable-fluids'?" in l for l in lines)


def test_validate_recognises_a_study_and_checks_every_setting(tmp_path):
    out = kegon("validate", str(SCENARIOS / "study-coupling.yaml"))
    assert out.returncode == 0 and "valid" in out.stdout and "gauss-seidel-10ms" in out.stdout, out.stderr
    (tmp_path / "toy.yaml").write_text(yaml.safe_dump(toy_pair()))
    study = {
        "study_version": 1,
        "name": "s",
        "base": "toy.yaml",
        "reference": {"name": "r", "set": []},
        "settings": [
            {"name": "good", "set": ["time.window=0.1"]},
            {"name": "bad", "set": ["components.left.params.hodl=linear"]},
        ],
        "compare": {"measures": ["left.x", "left.z"]},
    }
    (tmp_path / "study.yaml").write_text(yaml.safe_dump(study))
    out = kegon("validate", str(tmp_path / "study.yaml"))
    assert out.returncode == 2
    assert "settings[1] (bad): --set: components.left.params.hodl: unknown key; did you mean 'hold'?" in out.stderr
    assert "compare.measures[1]: 'left.z' is not an output" in out.stderr and "left.x" in out.stderr
    study["setings"] = study.pop("settings")
    (tmp_path / "study.yaml").write_text(yaml.safe_dump(study))
    out = kegon("validate", str(tmp_path / "study.yaml"))
    assert out.returncode == 2 and "setings: unknown key; did you mean 'settings'" in out.stderr, out.stderr


def test_components_show_units_only_on_numbers():
    out = kegon("components", "toy")
    rows = {l.split()[1]: l for l in out.stdout.splitlines() if l.strip().startswith("param")}
    assert "[s]" in rows["max_step"] and "[s-1]" in rows["a"]
    assert "[" not in rows["hold"].split("=")[1].split("one of")[0]  # a choice of names has no unit


def test_unknown_benchmark_lists_the_available_ones():
    out = kegon("bench", "nothing")
    assert out.returncode == 2 and "available:" in out.stderr


def test_fmu_scenario_runs_end_to_end_from_the_cli(lag_fmu, tmp_path):
    data = {
        "schema_version": 1,
        "name": "fmu-sink",
        "time": {"end": 1.0, "window": 0.1},
        "components": {
            "lag": {"kind": "driver", "impl": "fmu", "path": str(lag_fmu), "params": {"parameters": {"k": 2.0}}},
            "sink": {"kind": "driver", "impl": "fmu", "path": str(lag_fmu)},
        },
        "connections": [{"from": "lag.y", "to": "sink.u"}],
    }  # two FMU instances in series, K -> K
    path = tmp_path / "fmu.yaml"
    path.write_text(yaml.safe_dump(data))
    out = kegon("run", str(path), "--out", str(tmp_path / "run"), "--scheme", "implicit")
    assert out.returncode == 0, out.stderr
    import xarray as xr

    y = xr.open_dataset(tmp_path / "run" / "fields.nc", group="lag")["y"].values
    assert y[-1] == pytest.approx(1 - np.exp(-2.0), abs=1e-12)


def test_kegon_warnings_print_as_one_line_others_as_python_does(capsys, monkeypatch):
    import warnings

    from kegon.framework import cli
    from kegon.framework.core import KegonWarning

    others = []
    monkeypatch.setattr(cli, "_python_showwarning", lambda message, category, *rest: others.append(category))
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = cli._show_warning
        warnings.warn("the checkpoint was written with 4 numba threads", KegonWarning, stacklevel=1)
        warnings.warn("something else", DeprecationWarning, stacklevel=1)
    assert capsys.readouterr().err == "kegon: warning: the checkpoint was written with 4 numba threads\n"
    assert others == [DeprecationWarning]
