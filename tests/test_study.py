"""kegon study on the toy pair: the coupling window against accuracy, with a reference setting."""

import csv

import numpy as np
import pytest
import yaml
from conftest import toy_pair

from kegon.framework.study import linear_resample_matrix, pareto_front, resample, study


def test_resampling_is_exact_for_linear_fields():
    src = (np.arange(8) + 0.5) * 1.0, (np.arange(4) + 0.5) * 2.0, (np.arange(6) + 0.5) * 1.0
    dst = (np.arange(4) + 0.5) * 2.0, (np.arange(2) + 0.5) * 4.0, (np.arange(3) + 0.5) * 2.0
    X, Y, Z = np.meshgrid(*src, indexing="ij")
    f = 1 + 2 * X - Y + 0.5 * Z
    Xd, Yd, Zd = np.meshgrid(*dst, indexing="ij")
    assert np.allclose(resample(f, src, dst), 1 + 2 * Xd - Yd + 0.5 * Zd)
    assert np.allclose(linear_resample_matrix(src[0], dst[0]).sum(axis=1), 1.0)


def test_pareto_front():
    times = [1.0, 2.0, 3.0, 4.0]
    errors = [0.5, 0.6, 0.1, 0.05]
    assert pareto_front(times, errors) == [0, 2, 3]


def test_study_of_the_coupling_window(tmp_path):
    base = toy_pair(window=0.1, end=2.0, netcdf=True)
    (tmp_path / "toy.yaml").write_text(yaml.safe_dump(base))
    spec = {
        "study_version": 1,
        "name": "windows",
        "base": "toy.yaml",
        "reference": {
            "name": "w0.0125-implicit",
            "set": [
                "time.window=0.0125",
                "coupling.scheme=implicit",
                "components.left.params.hold=linear",
                "components.right.params.hold=linear",
            ],
        },
        "settings": [{"name": f"w{w}", "set": [f"time.window={w}"]} for w in (0.1, 0.05, 0.025)],
        "compare": {"measures": ["left.x", "right.x"]},
    }
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump(spec))
    out = study(path, tmp_path / "out", progress=False)
    with open(out / "results.csv") as f:
        rows = {r["setting"]: r for r in csv.DictReader(f)}
    assert all(r["status"] == "completed" for r in rows.values())
    errors = [float(rows[f"w{w}"]["error"]) for w in (0.1, 0.05, 0.025)]
    assert errors[0] > errors[1] > errors[2] > 0  # first-order coupling error shrinks with the window
    assert errors[0] / errors[1] == pytest.approx(2.0, rel=0.15)
    assert float(rows["w0.1"]["peak_rss_mb"]) > 10
    assert (out / "pareto.png").stat().st_size > 0 and (out / "results.nc").exists()
