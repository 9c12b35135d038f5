"""`kegon compare`: a run's outputs against a reference, judged by the noise of the reference's code."""

from __future__ import annotations

import json

import netCDF4
import numpy as np
import pytest

from kegon.framework import cli, compare
from kegon.framework.core import ScenarioError

TIMES = np.array([0.0, 0.5, 1.0])


def _run(path, mass, density, times=TIMES):
    """A run directory whose fields.nc holds a scalar and a grid field over the given frames."""
    path.mkdir()
    with netCDF4.Dataset(path / "fields.nc", "w") as nc:
        nc.createDimension("time", None)
        nc.createVariable("time", "f8", ("time",))[:] = times
        m = nc.createGroup("measures")
        v = m.createVariable("visible_mass", "f8", ("time",))
        v.units = "m3"
        v[:] = mass
        m.createVariable("frames", "i4", ("time",))[:] = np.arange(len(times))  # integer: not compared
        c = nc.createGroup("cloud")
        c.createDimension("x", density.shape[1])
        c.createDimension("y", density.shape[2])
        c.createVariable("cloud_density", "f4", ("time", "x", "y"))[:] = density
    return path


@pytest.fixture
def runs(tmp_path):
    rng = np.random.default_rng(0)
    mass = np.array([0.0, 10.0, 20.0])
    density = rng.uniform(0.0, 1.0, (3, 4, 5)).astype(np.float32)
    ref = _run(tmp_path / "ref", mass, density)
    noise = _run(tmp_path / "noise", mass + [0.0, 0.1, 0.2], density * np.float32(1.01))
    return tmp_path, mass, density, ref, noise


def test_difference_is_the_largest_frame_error_over_the_largest_frame_norm():
    ref = np.array([[0.0, 0.0], [3.0, 4.0]])  # frame norms 0 and 5
    a = ref + [[0.0, 1.0], [0.0, 0.0]]  # frame errors 1 and 0
    assert compare.difference(a, ref) == pytest.approx(1.0 / 5.0)
    assert compare.difference(np.ones((2, 2)), np.zeros((2, 2))) == pytest.approx(np.sqrt(2.0))  # ref 0: absolute


def test_identical_within_and_beyond(runs):
    tmp, mass, density, ref, noise = runs
    same = _run(tmp / "same", mass, density)
    rows = {r.name: r for r in compare.compare(same, ref, [noise])}
    assert set(rows) == {"measures.visible_mass", "cloud.cloud_density"}  # the integer output is skipped
    assert all(r.verdict(1.0) == "identical" and r.ratio == 0.0 for r in rows.values())

    near = _run(tmp / "near", mass + [0.0, 0.05, 0.0], density * np.float32(1.02))
    rows = {r.name: r for r in compare.compare(near, ref, [noise])}
    assert rows["measures.visible_mass"].difference == pytest.approx(0.05 / 20.0)
    assert rows["measures.visible_mass"].noise == pytest.approx(0.2 / 20.0)
    assert rows["measures.visible_mass"].verdict(1.0) == "within"
    assert rows["cloud.cloud_density"].ratio == pytest.approx(2.0, rel=1e-4)  # 2 % against the noise's 1 %
    assert rows["cloud.cloud_density"].verdict(1.0) == "BEYOND"
    assert rows["cloud.cloud_density"].verdict(2.5) == "within"


def test_a_difference_where_the_noise_is_none_is_beyond(runs, capsys):
    tmp, mass, density, ref, _ = runs
    quiet = _run(tmp / "quiet", mass, density)  # a "noise" run identical to the reference
    moved = _run(tmp / "moved", mass + 1e-9, density)
    row = next(r for r in compare.compare(moved, ref, [quiet]) if r.name == "measures.visible_mass")
    assert row.ratio == np.inf and row.verdict(100.0) == "BEYOND"
    assert cli.main(["compare", str(moved), str(ref), "--noise", str(quiet), "--json"]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)["rows"]}
    assert rows["measures.visible_mass"]["ratio"] == "inf"  # JSON has no infinity
    assert rows["measures.visible_mass"]["frames"] == 3


def test_only_common_frames_are_compared(runs):
    tmp, mass, density, ref, noise = runs
    short = _run(tmp / "short", mass[:2] + [0.0, 5.0], density[:2], TIMES[:2])  # cut short, off at t = 0.5
    row = next(r for r in compare.compare(short, ref, [noise]) if r.name == "measures.visible_mass")
    assert row.difference == pytest.approx(5.0 / 10.0)  # over the largest reference of the frames compared
    late = _run(tmp / "late", mass, density, TIMES + 10.0)
    with pytest.raises(ScenarioError, match="no frame time in common"):
        compare.compare(late, ref, [noise])


def test_errors_name_the_directory(runs, tmp_path):
    _, _, _, ref, noise = runs
    with pytest.raises(ScenarioError, match="no fields.nc"):
        compare.compare(tmp_path / "nowhere", ref, [noise])
    with pytest.raises(ScenarioError, match="at least one --noise"):
        compare.compare(noise, ref, [])
    with pytest.raises(ScenarioError, match="no component clod in fields.nc; it holds measures, cloud"):
        compare.compare(noise, ref, [noise], ["clod"])


def test_a_partly_written_last_frame_is_left_out(runs):
    tmp, mass, density, ref, noise = runs
    cut = _run(tmp / "cut", mass + [0.0, 0.0, 99.0], density)
    with netCDF4.Dataset(cut / "fields.nc", "a") as nc:
        nc.frames_written = np.int32(2)  # the writer's marker: the third frame is not complete
    row = next(r for r in compare.compare(cut, ref, [noise]) if r.name == "measures.visible_mass")
    assert row.identical and row.difference == 0.0


def test_cli_check_fails_beyond_the_noise(runs, capsys):
    tmp, mass, density, ref, noise = runs
    far = _run(tmp / "far", mass * 2.0, density)
    assert cli.main(["compare", str(far), str(ref), "--noise", str(noise)]) == 0  # a report, not a check
    out = capsys.readouterr().out
    assert "| measures.visible_mass | m3 |" in out and "BEYOND" in out
    assert cli.main(["compare", str(far), str(ref), "--noise", str(noise), "--check"]) == 1
    capsys.readouterr()
    assert cli.main(["compare", str(noise), str(ref), "--noise", str(noise), "--check", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["beyond"] == [] and {r["verdict"] for r in data["rows"]} == {"within"}
    assert cli.main(["compare", str(far), str(tmp / "nowhere"), "--noise", str(noise)]) == 2  # named, no traceback
