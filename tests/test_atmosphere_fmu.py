"""The atmosphere driven over time by an FMU through the framework's FMU component.

weather (fmu: T [K], p, e [hPa]) --> atmosphere.surface_* (T converted K -> degC) --> air_density
grid (test component: the cloud grid) --> atmosphere.cloud_grid
"""

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import DATA, _add_units

from kegon.framework import api, registry
from kegon.framework.core import Component, Grid, geometry


class GridSource(Component):
    """Publishes a small cloud grid."""

    kind, impl = "test", "grid-source"
    outputs = (geometry("cloud_grid"),)

    def get_outputs(self):
        return {"cloud_grid": Grid.over_box((0, 0, 0), (40, 40, 40), (4, 4, 4))}

    def do_step(self, t, dt):
        pass


registry.register(GridSource)


@pytest.fixture(scope="module")
def weather_fmu(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("weather")
    shutil.copy(DATA / "weather_fmu.py", out / "weather.py")
    exe = Path(sys.executable).with_name("pythonfmu")
    subprocess.run(
        [str(exe), "build", "-f", "weather.py", "--handle-state", "--serialize-state", "-d", str(out)],
        cwd=out,
        check=True,
        capture_output=True,
    )
    fmu = out / "Weather.fmu"
    _add_units(fmu, {"surface_temperature": "K", "surface_pressure": "hPa", "surface_vapor_pressure": "hPa"})
    return fmu


def eq30(t_c, p_hpa, e_hpa):
    return 1.293 * 273.15 / (273.15 + t_c) * p_hpa / 1013.25 * (1 - 0.378 * e_hpa / p_hpa)


def test_fmu_drives_the_atmosphere_over_time(weather_fmu, tmp_path):
    data = {
        "schema_version": 1,
        "name": "fmu-weather",
        "time": {"end": 2.0, "window": 0.25},
        "output": {"netcdf": True, "rerun": False, "record": ["atmosphere"]},
        "components": {
            "weather": {"kind": "driver", "impl": "fmu", "path": str(weather_fmu)},
            "grid": {"kind": "test", "impl": "grid-source"},
            "atmosphere": {
                "impl": "vapor-density",
                "params": {"buoyancy_model": "paper", "lapse_rate": 0.0, "surface_height": 5.0},
            },
        },
    }
    setup = api.load(data)
    assert any(
        "converted: weather.surface_temperature -> atmosphere.surface_temperature (K -> degC)" in n
        for n in setup.plan.notes
    )
    res = api.run(setup, out=tmp_path / "run", progress=False)
    ds = res.fields("atmosphere")
    t = ds["time"].values
    rho = ds["air_density"].values[:, 0, 0, 0]  # the lowest cell centre, z = 5 m = surface_height
    t_c = 15.0 + 10.0 * np.sin(2 * np.pi * t / 4.0)
    e = 10.0 + 0.5 * np.sin(2 * np.pi * t / 4.0)
    expected = eq30(t_c, 1000.0, e)
    # frame 0 is the state after setup, before any input arrived: the atmosphere's own parameters
    assert rho[0] == pytest.approx(eq30(15.0, 1013.25, 12.0), rel=2e-6)
    assert np.allclose(rho[1:], expected[1:], rtol=2e-6), (rho, expected)  # float32 field
    assert rho.max() - rho.min() > 0.05  # it really follows the FMU's weather
