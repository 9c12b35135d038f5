"""Plots of sweeps and studies: units from the declarations, log axes over decades, a series per
combination, labels that do not overlap."""

from itertools import combinations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from conftest import tiny_falls
from matplotlib.text import Text

from kegon.framework import api
from kegon.framework.plots import _series, param_units, place_labels, spans_decades, variant_title


def test_units_of_swept_parameters_come_from_their_declaration():
    setup = api.load(tiny_falls())
    assert param_units(setup, "components.terrain.params.rock.height") == "m"
    assert param_units(setup, "components.terrain.params.rock.slope_deg") not in ("", "m")
    assert param_units(setup, "components.cloud.params.pressure_solver") == ""  # a name, no unit
    assert param_units(setup, "components.nothing.params.x") == "" and param_units(setup, "time.window") == "s"
    title = variant_title(
        setup, setup.resolved(), ["components.terrain.params.rock.height", "components.cloud.params.pressure_solver"]
    )
    assert title == "rock.height = 40 m, pressure_solver = mgpcg"


def test_log_axes_only_where_values_span_decades():
    assert spans_decades([1e-9, 4e-21, 7e-34]) and not spans_decades([12.5, 12.8, 12.6])
    assert not spans_decades([0.0, 1.0, 1000.0])  # zero cannot be on a log axis


def test_a_zip_sweep_is_one_series_a_grid_sweep_one_per_combination():
    swept = ["a", "b"]
    rows = [{"a": a, "b": b, "m": a * b} for a, b in ((1, 10), (2, 20), (3, 30))]
    assert len(_series(rows, swept, "zip", "m")) == 1
    grid = [{"a": a, "b": b, "m": a * b} for a in (1, 2, 3) for b in (10, 20)]
    series = _series(grid, swept, "grid", "m")
    assert sorted(series) == [(10,), (20,)] and all(len(p) == 3 for p in series.values())


def test_labels_of_clustered_points_do_not_overlap():
    fig, ax = plt.subplots(figsize=(6, 4), dpi=100)
    x = np.array([5.2, 7.1, 8.2, 9.1, 9.3, 9.35, 11.0, 11.8])
    y = np.array([0.113, 0.113, 0.113, 0.113, 0.113, 0.114, 1e-8, 0.64])
    ax.scatter(x, y)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(3, 20)
    ax.set_ylim(1e-9, 10)
    place_labels(ax, list(zip(x, y)), [f"setting-number-{i}" for i in range(len(x))])
    renderer = fig.canvas.get_renderer()
    boxes = [Text.get_window_extent(t, renderer) for t in ax.texts]
    assert len(boxes) == len(x)
    assert not any(a.overlaps(b) for a, b in combinations(boxes, 2))
    plt.close(fig)


def test_a_parameter_that_is_not_a_number_is_a_category(tmp_path):
    from kegon.framework.plots import measure_plot

    rows = [{"variant": f"v{i}", "status": "completed", "p": v, "c.m": float(i)} for i, v in enumerate([None, 0.35])]
    assert [pts[0][0] for pts in _series(rows, ["p"], "grid", "c.m").values()] == [0.0]
    assert measure_plot(tmp_path / "m.png", rows, ["p"], "grid", "c.m", {}).stat().st_size > 0
