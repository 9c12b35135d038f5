"""The plots of sweeps and studies: units on every axis, log axes where values span decades, one series
per combination of the other swept parameters, labels placed so that they do not overlap.

Units come from where they are declared: a swept parameter's from its component's ``Parameters``
(``param(units=...)``), a measure's from the ``units`` attribute of its variable in ``fields.nc``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

DECADES = 2.0  # a positive axis whose values span more than this many decades is logarithmic


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def param_units(setup, path: str) -> str:
    """The declared units of a dotted scenario path (``components.terrain.params.rock.height`` -> "m"),
    or "" where none is declared (names, switches, lists of names)."""
    keys = path.split(".")
    if len(keys) < 4 or keys[0] != "components" or keys[2] != "params" or keys[1] not in setup.params:
        return {"time.window": "s", "time.end": "s", "output.every": "s"}.get(path, "")
    from .schema import numeric

    model: Any = type(setup.params[keys[1]])
    field = None
    for key in keys[3:]:
        fields = getattr(model, "model_fields", {})
        if key not in fields:
            return ""
        field, owner = fields[key], model
        ann = field.annotation
        model = (
            ann
            if hasattr(ann, "model_fields")
            else next((a for a in getattr(ann, "__args__", ()) if hasattr(a, "model_fields")), None)
        )
    extra = field.json_schema_extra if field is not None else None
    schema = owner.model_json_schema()
    if not isinstance(extra, dict) or not numeric(schema["properties"].get(keys[-1], {}), schema):
        return ""
    return extra.get("units", "")


def measure_units(fields_nc: Path) -> dict[str, str]:
    """{component.port: units} of the scalar variables of a run's fields.nc."""
    import netCDF4

    out: dict[str, str] = {}
    if not Path(fields_nc).exists():
        return out
    with netCDF4.Dataset(fields_nc) as nc:
        for comp, grp in nc.groups.items():
            for name, var in grp.variables.items():
                if getattr(var, "kegon_kind", "") == "scalar":
                    out[f"{comp}.{name}"] = str(getattr(var, "units", ""))
    return out


def label(name: str, units: str) -> str:
    """'rock.height [m]': the last part of a parameter path (after params.) with its units."""
    short = name.split("params.")[-1]
    return f"{short} [{units}]" if units else short


def variant_title(setup, scenario: dict, swept: list[str]) -> str:
    """'rock.height = 20 m, rock.width = 123.45 m': a sweep variant by its swept values and their units."""
    parts = []
    for path in swept:
        node: Any = scenario
        for key in path.split("."):
            node = node.get(key) if isinstance(node, dict) else None
        units = param_units(setup, path)
        parts.append(
            f"{path.split('params.')[-1]} = {node:g}{' ' + units if units and units != '1' else ''}"
            if isinstance(node, (int, float)) and not isinstance(node, bool)
            else f"{path.split('params.')[-1]} = {node}"
        )
    return ", ".join(parts)


def spans_decades(values) -> bool:
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], float)
    return len(v) > 1 and bool(np.all(v > 0)) and np.log10(v.max() / v.min()) > DECADES


def _series(done: list[dict], swept: list[str], mode: str, m: str) -> dict[tuple, list]:
    """Points per series: in a zip sweep the parameters move together (one series); in a grid sweep a
    series per combination of the parameters after the first."""
    others = [] if mode == "zip" else swept[1:]
    xs = [r[swept[0]] for r in done]
    numeric = all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in xs)
    categories = list(dict.fromkeys(str(x) for x in xs))  # names (or None): evenly spaced, in order
    groups: dict[tuple, list] = {}
    for r in done:
        if r.get(m) is None or r.get(m) == "":
            continue
        x = float(r[swept[0]]) if numeric else float(categories.index(str(r[swept[0]])))
        groups.setdefault(tuple(r[o] for o in others), []).append((x, float(r[m]), r))
    return groups


def _categorical(done: list[dict], key: str) -> list[str] | None:
    """The x tick labels when the first swept parameter is not a number (a name, a switch, None)."""
    xs = [r[key] for r in done]
    if all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in xs):
        return None
    return list(dict.fromkeys(str(x) for x in xs))


def measure_plot(path: Path, rows: list[dict], swept: list[str], mode: str, m: str, units: dict[str, str]) -> Path:
    """One measure against the first swept parameter: units on both axes, log where it spans decades."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 3.8), dpi=120)
    groups = _series(rows, swept, mode, m)
    others = [] if mode == "zip" else swept[1:]
    for key, pts in sorted(groups.items(), key=lambda kv: str(kv[0])):
        pts.sort(key=lambda p: p[0])
        name = ", ".join(f"{label(o, units.get(o, ''))} = {v}" for o, v in zip(others, key)) or None
        ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", label=name)
        if mode == "zip" and len(swept) > 1:  # say what moves with the x value
            for x, y, r in pts:
                ax.annotate(
                    ", ".join(f"{o.split('.')[-1]}={r[o]}" for o in swept[1:]),
                    (x, y),
                    fontsize=6,
                    xytext=(4, 4),
                    textcoords="offset points",
                    color="#555",
                )
    ys = [p[1] for pts in groups.values() for p in pts]
    xs = [p[0] for pts in groups.values() for p in pts]
    if spans_decades(ys):
        ax.set_yscale("log")
    ticks = _categorical(rows, swept[0])
    if ticks is not None:
        ax.set_xticks(range(len(ticks)), ticks)
    elif spans_decades(xs):
        ax.set_xscale("log")
        _plain_ticks(ax.xaxis)
    ax.set_xlabel(
        label(swept[0], units.get(swept[0], ""))
        + (
            " (with " + ", ".join(o.split("params.")[-1] for o in swept[1:]) + ")"
            if mode == "zip" and len(swept) > 1
            else ""
        )
    )
    ax.set_ylabel(label(m, units.get(m, "")))
    ax.grid(alpha=0.3, which="both")
    if others:
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def place_labels(ax, points: list[tuple[float, float]], texts: list[str], fontsize: float = 7) -> None:
    """Annotate each point with its text where the text overlaps no other label and no point: the first
    free place among offsets around the point, farther out if needed, with a leader line."""
    from matplotlib.text import Text

    fig = ax.figure
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    to_px = ax.transData.transform
    marks = [to_px(p) for p in points]
    placed: list = []
    dirs = [(1, 1), (1, -1), (-1, 1), (-1, -1), (1, 0), (-1, 0), (0, 1), (0, -1)]
    for (x, y), text in zip(points, texts):
        best = None
        for dist in (6, 14, 26, 42, 64):
            for dx, dy in dirs:
                leader = dict(arrowstyle="-", color="#999", lw=0.5) if dist >= 14 else None
                ann = ax.annotate(
                    text,
                    (x, y),
                    xytext=(dx * dist, dy * dist),
                    textcoords="offset points",
                    fontsize=fontsize,
                    ha="left" if dx > 0 else "right" if dx < 0 else "center",
                    va="bottom" if dy > 0 else "top" if dy < 0 else "center",
                    arrowprops=leader,
                )
                ann.update_positions(renderer)
                box = Text.get_window_extent(ann, renderer).expanded(1.05, 1.15)  # the text, not its leader
                clash = (
                    any(box.overlaps(b) for b in placed)
                    or any(box.contains(*m) for m in marks)
                    or not ax.bbox.contains(*box.min)
                    or not ax.bbox.contains(*box.max)
                )
                if not clash:
                    best = ann
                    break
                ann.remove()
            if best is not None:
                break
        if best is None:  # no free place: the first candidate, still readable beside its point
            best = ax.annotate(text, (x, y), xytext=(6, 6), textcoords="offset points", fontsize=fontsize)
            best.update_positions(renderer)
        placed.append(Text.get_window_extent(best, renderer))


def pareto_plot(
    path: Path,
    names: list[str],
    times: list[float],
    errors: list[float],
    memory: list[float],
    front: list[int],
    title: str,
    error_label: str,
) -> Path:
    """Error against wall time (log-log), points coloured by peak memory with a colour bar, the frontier
    drawn, every point labelled without overlaps."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.8), dpi=130)
    sc = ax.scatter(times, errors, c=memory, cmap="viridis", s=28, zorder=3, edgecolors="k", linewidths=0.3)
    fig.colorbar(sc, ax=ax, label="peak memory (max RSS) [MB]")
    ax.plot(
        [times[i] for i in front],
        [errors[i] for i in front],
        "-",
        c="#c33",
        lw=1.2,
        zorder=2,
        label="Pareto frontier (no setting both faster and more accurate)",
    )
    ax.set_xscale("log")
    ax.set_yscale("log")
    _plain_ticks(ax.xaxis)
    ax.set_xlabel("wall time [s]")
    ax.set_ylabel(error_label)
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="upper right")
    _pad_log(ax, times, errors)
    fig.tight_layout()
    place_labels(ax, list(zip(times, errors)), names)
    fig.savefig(path)
    plt.close(fig)
    return path


def _plain_ticks(axis) -> None:
    """Log-axis ticks as plain numbers (2, 5, 10), not 2 x 10^0."""
    from matplotlib.ticker import FuncFormatter, LogLocator

    axis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
    axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    axis.set_minor_formatter(FuncFormatter(lambda v, _: ""))


def _pad_log(ax, xs, ys, factor: float = 1.6) -> None:
    """Room around the points on log axes, for their labels."""
    ax.set_xlim(min(xs) / factor, max(xs) * factor)
    ax.set_ylim(min(ys) / factor**2, max(ys) * factor**2)
