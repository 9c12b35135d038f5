"""FMUs as components: a real FMU built in the session (pythonfmu), checked against fmpy.simulate_fmu."""

import fmpy
import numpy as np
import pytest

from kegon.framework import api
from kegon.framework.core import ScenarioError, SimulationError
from kegon.framework.fmu import FMUComponent, fmi_units
from kegon.framework.testing import check_component


def fmu_scenario(path, end=1.0, window=0.1, **params):
    return {
        "schema_version": 1,
        "name": "fmu",
        "time": {"end": end, "window": window},
        "output": {"netcdf": True, "rerun": False, "checkpoint": True},
        "components": {"lag": {"kind": "driver", "impl": "fmu", "path": str(path), "params": params}},
    }


def test_ports_and_units_come_from_the_model_description(lag_fmu):
    ins, outs = FMUComponent.ports(FMUComponent.Parameters(path=str(lag_fmu)))
    assert [(p.name, p.units) for p in ins] == [("u", "K")]
    assert [(p.name, p.units) for p in outs] == [("y", "K")]


def test_fmu_component_matches_fmpy_simulate_fmu(lag_fmu, tmp_path):
    res = api.run(fmu_scenario(lag_fmu, parameters={"k": 3.0}), out=tmp_path / "run", progress=False)
    ref = fmpy.simulate_fmu(str(lag_fmu), stop_time=1.0, output_interval=0.1, start_values={"k": 3.0})
    ours = res.fields("lag")["y"].values
    assert np.allclose(ours, ref["y"], rtol=0, atol=1e-12)
    assert np.allclose(ours, 1 - np.exp(-3.0 * np.arange(11) * 0.1), atol=1e-12)  # the analytic lag


def test_fmu_rollback_is_bit_identical(lag_fmu):
    check_component(FMUComponent, {"path": str(lag_fmu)}, inputs={"u": np.array(2.0)}, window=0.1)


def test_fmu_output_units_are_checked_against_the_consumer(lag_fmu, tmp_path):
    data = fmu_scenario(lag_fmu)
    data["components"]["gauge"] = {"kind": "toy", "impl": "sink"}
    data["connections"] = [{"from": "lag.y", "to": "gauge.y"}]
    with pytest.raises(ScenarioError, match=r"units 'K' cannot be converted to '1'"):
        api.load(data)


def test_unknown_fmu_parameter_lists_the_known_ones(lag_fmu):
    with pytest.raises(ScenarioError, match=r"kk not in the FMU; its parameters: fail_at, k, u"):
        api.load(fmu_scenario(lag_fmu, parameters={"kk": 1.0}))


def test_missing_fmu_file_is_a_scenario_error(tmp_path):
    with pytest.raises(ScenarioError, match="no such FMU file"):
        api.load(fmu_scenario(tmp_path / "none.fmu"))


def test_fmu_failing_mid_run_stops_with_a_clear_error(lag_fmu, tmp_path):
    with pytest.raises(SimulationError, match=r"lag: the FMU Lag.fmu failed in doStep at t = 0.5 s"):
        api.run(fmu_scenario(lag_fmu, parameters={"fail_at": 0.5}), out=tmp_path / "run", progress=False)
    res = api.Results(tmp_path / "run")
    assert res.summary["status"] == "failed"


def test_fmi_unit_strings():
    assert fmi_units("m/s") == "m s-1"
    assert fmi_units("kg/m3") == "kg m-3"
    assert fmi_units("degC") == "degC"
    assert fmi_units(None) == "1"


def test_fmu_without_state_support_refuses_rollback_clearly(tmp_path):
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    from conftest import DATA

    shutil.copy(DATA / "lag_fmu.py", tmp_path / "lag.py")
    exe = Path(sys.executable).with_name("pythonfmu")
    subprocess.run(
        [str(exe), "build", "-f", "lag.py", "-d", str(tmp_path)], cwd=tmp_path, check=True, capture_output=True
    )
    data = fmu_scenario(tmp_path / "Lag.fmu")
    data["coupling"] = {"scheme": "implicit"}
    data["output"]["checkpoint"] = False
    with pytest.raises(SimulationError, match="cannot save its state.*use gauss-seidel or jacobi"):
        api.run(data, out=tmp_path / "run", progress=False)
    data["coupling"] = {"scheme": "gauss-seidel"}
    data["output"]["checkpoint"] = True  # checkpoints are skipped with a warning, the run completes
    res = api.run(data, out=tmp_path / "run2", progress=False)
    assert res.summary["status"] == "completed"


@pytest.fixture(scope="module")
def lag_fmu3(tmp_path_factory):
    """A real FMI 3.0 co-simulation FMU (pythonfmu3) of the same lag, with units K."""
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    from conftest import DATA

    out = tmp_path_factory.mktemp("fmu3")
    shutil.copy(DATA / "lag_fmu3.py", out / "lag3.py")
    exe = Path(sys.executable).with_name("pythonfmu3")
    subprocess.run(
        [str(exe), "build", "-f", "lag3.py", "--handle-state", "--serialize-state", "-d", str(out)],
        cwd=out,
        check=True,
        capture_output=True,
    )
    return out / "Lag3.fmu"


def test_fmi3_fmu_matches_simulate_fmu_and_rolls_back(lag_fmu3, tmp_path):
    ins, outs = FMUComponent.ports(FMUComponent.Parameters(path=str(lag_fmu3)))
    assert [(p.name, p.units) for p in ins] == [("u", "K")] and [(p.name, p.units) for p in outs] == [("y", "K")]
    res = api.run(fmu_scenario(lag_fmu3, parameters={"k": 3.0}), out=tmp_path / "run", progress=False)
    ref = fmpy.simulate_fmu(str(lag_fmu3), stop_time=1.0, output_interval=0.1, start_values={"k": 3.0})
    ours = res.fields("lag")["y"].values
    assert np.allclose(ours, ref["y"], rtol=0, atol=1e-12)
    assert np.allclose(ours, 1 - np.exp(-3.0 * np.arange(11) * 0.1), atol=1e-12)
    check_component(FMUComponent, {"path": str(lag_fmu3)}, inputs={"u": np.array(2.0)}, window=0.1)
