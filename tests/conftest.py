"""Shared fixtures: toy scenarios and a real FMU built in the test session."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

DATA = Path(__file__).parent / "data"


def toy_pair(window=0.05, end=2.0, scheme="gauss-seidel", hold="constant", **output):
    """Two linear ODEs coupled both ways: d/dt [x, y] = [[-1, 0.5], [-1, -0.5]] [x, y], x(0)=1, y(0)=0."""
    out = {"netcdf": False, "rerun": False, "checkpoint": False}
    out.update(output)
    return {
        "schema_version": 1,
        "name": "toy-pair",
        "time": {"end": end, "window": window},
        "coupling": {"scheme": scheme, "order": ["left", "right"], "tolerance": 1e-12, "max_iterations": 50},
        "output": out,
        "components": {
            "left": {"kind": "toy", "impl": "linear-ode", "params": {"a": -1.0, "b": 0.5, "x0": 1.0, "hold": hold}},
            "right": {"kind": "toy", "impl": "linear-ode", "params": {"a": -0.5, "b": -1.0, "x0": 0.0, "hold": hold}},
        },
        "connections": [{"from": "right.x", "to": "left.u"}, {"from": "left.x", "to": "right.u"}],
    }


def source_sink(end=1.0, window=0.1, **output):
    out = {"netcdf": True, "rerun": False, "checkpoint": True}
    out.update(output)
    return {
        "schema_version": 1,
        "name": "source-sink",
        "time": {"end": end, "window": window},
        "output": out,
        "components": {
            "source": {"kind": "toy", "impl": "source", "params": {"frequency": 0.5}},
            "sink": {"kind": "toy", "impl": "sink"},
        },
    }


def build_fmu(source: str, module: str, out: Path, cls: str) -> Path:
    """Build tests/data/<source> (a pythonfmu class) into <out>/<cls>.fmu, with state support."""
    shutil.copy(DATA / source, out / f"{module}.py")
    exe = Path(sys.executable).with_name("pythonfmu")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "pythonfmu"]
    subprocess.run(
        [*cmd, "build", "-f", f"{module}.py", "--handle-state", "--serialize-state", "-d", str(out)],
        cwd=out,
        check=True,
        capture_output=True,
    )
    return out / f"{cls}.fmu"


def rewrite_fmu(fmu: Path, out: Path, edit) -> Path:
    """A copy of ``fmu`` at ``out`` with ``edit(items)`` applied to its {member name: bytes}."""
    with zipfile.ZipFile(fmu) as z:
        items = {n: z.read(n) for n in z.namelist()}
    edit(items)
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for n, data in items.items():
            z.writestr(n, data)
    return out


@pytest.fixture(scope="session")
def lag_fmu(tmp_path_factory) -> Path:
    """A real FMI 2.0 co-simulation FMU (pythonfmu) of dy/dt = k (u - y), with units K on u and y."""
    fmu = build_fmu("lag_fmu.py", "lag", tmp_path_factory.mktemp("fmu"), "Lag")
    _add_units(fmu, {"u": "K", "y": "K"})
    return fmu


def _add_units(fmu: Path, units: dict[str, str]) -> None:
    """pythonfmu 0.7 writes no units: put them into modelDescription.xml, as a modelling tool would."""
    with zipfile.ZipFile(fmu) as z:
        items = {n: z.read(n) for n in z.namelist()}
    xml = items["modelDescription.xml"].decode()
    for name, unit in units.items():
        xml = re.sub(rf'(<ScalarVariable[^>]*name="{name}"[^>]*>\s*<Real)', rf'\1 unit="{unit}"', xml)
    defs = "".join(f'<Unit name="{u}"/>' for u in sorted(set(units.values())))
    # UnitDefinitions come first after the interface elements (FMI 2.0 schema order)
    at = min(
        i
        for i in (
            xml.find(f"<{tag}")
            for tag in ("TypeDefinitions", "LogCategories", "DefaultExperiment", "VendorAnnotations", "ModelVariables")
        )
        if i >= 0
    )
    xml = xml[:at] + f"<UnitDefinitions>{defs}</UnitDefinitions>" + xml[at:]
    items["modelDescription.xml"] = xml.encode()
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
        for n, data in items.items():
            z.writestr(n, data)


def tiny_falls(end=0.4, window=0.04, **output):
    """The full waterfall at toy resolution: every component, a few seconds of compute at most."""
    out = {"netcdf": False, "rerun": False, "checkpoint": False}
    out.update(output)
    return {
        "schema_version": 1,
        "name": "tiny-falls",
        "seed": 0,
        "time": {"end": end, "window": window},
        "coupling": {"scheme": "gauss-seidel"},
        "output": out,
        "components": {
            "terrain": {"impl": "basin-rock", "params": {"rock": {"width": 110.0, "height": 40.0, "slope_deg": 60.0}}},
            "atmosphere": {"impl": "vapor-density"},
            "stream": {
                "impl": "sph",
                "params": {
                    "spacing": 2.0,
                    "flow_rate": 40.0,
                    "entry_velocity": 5.0,
                    "lip_width": 8.0,
                    "max_particles": 4000,
                    "prefill": True,
                    "air_coupling": "two-way",
                },
            },
            "spray": {
                "impl": "drag-particles",
                "params": {
                    "max_particles": 20000,
                    "droplets_per_particle": 4,
                    "splash_droplet_mass": 20.0,
                    "mist_droplet_mass": 2.0,
                },
            },
            "cloud": {"impl": "stable-fluids", "params": {"grid": [16, 12, 14]}},
            "measures": {"kind": "analysis", "impl": "cloud-measures"},
        },
    }


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory):
    """One small run of the whole scene with netCDF output (4 frames, t = 0 .. 0.12 s), shared by the
    tests that read output: CF layout, export."""
    from kegon.framework import api

    data = tiny_falls(end=0.12, window=0.04, netcdf=True)
    return api.run(data, out=tmp_path_factory.mktemp("tiny") / "run", progress=False)


def cf_high_priority_failures(path) -> list[str]:
    """The messages of every failed high-priority check of the IOOS compliance checker (cf:1.8) on ``path``."""
    from compliance_checker.suite import CheckSuite

    suite = CheckSuite()
    suite.load_all_available_checkers()
    ds = suite.load_dataset(str(path))
    try:
        results, errors = suite.run_all(ds, ["cf:1.8"], skip_checks=[])["cf:1.8"]
    finally:
        ds.close()
    assert not errors, f"checks that crashed on {path}: {errors}"
    report = suite.build_structure("cf:1.8", results, str(path), 1)
    return [f"{r.name}: {m}" for r in report["high_priorities"] if r.value[0] < r.value[1] for m in r.msgs]
