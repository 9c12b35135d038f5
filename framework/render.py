"""``kegon render RUN_DIR``: side and front views (PNG) of the cloud density, stream and spray.

Views, comparable with the paper's Fig. 4: *side* looks along +y (x to the right, z up), *front* looks
along +x (y to the right, z up). Grid fields whose port says ``view: volume`` are integrated along the
line of sight (column amount, log scale); particle positions whose port says ``view: points`` are
scattered; the terrain (any static component publishing a geometry with ``occupancy``) is drawn as a
silhouette. For a sweep directory, ``contact.png`` shows the side view of every variant at its last frame.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import netCDF4
import numpy as np

from .core import DataKind, Grid, KegonError, ScenarioError

POINT_STYLE = {"water": dict(s=0.3, c="#4a90e2", alpha=0.6), "droplets": dict(s=0.2, c="#e8f4ff", alpha=0.5)}


def _frames(run_dir: Path):
    """(times, volume fields {comp.port: (nc variable, Grid)}, particle groups {comp/group: nc group})."""
    volumes, points, times = {}, {}, None
    fields = run_dir / "fields.nc"
    if fields.exists():
        nc = netCDF4.Dataset(fields)
        nc.set_auto_mask(False)
        for comp, grp in nc.groups.items():
            for name, var in grp.variables.items():
                if getattr(var, "kegon_view", "") == "volume":
                    x, y, z = (grp[d][:] for d in ("x", "y", "z"))
                    spacing = (x[1] - x[0], y[1] - y[0], z[1] - z[0])
                    lo = (x[0] - spacing[0] / 2, y[0] - spacing[1] / 2, z[0] - spacing[2] / 2)
                    grid = Grid((len(x), len(y), len(z)), tuple(map(float, lo)), tuple(map(float, spacing)))
                    volumes[f"{comp}.{name}"] = (var, grid)
                    times = grp["time"][:]
    parts = run_dir / "particles.nc"
    if parts.exists():
        nc = netCDF4.Dataset(parts)
        nc.set_auto_mask(False)
        for comp, cgrp in nc.groups.items():
            for gname, grp in cgrp.groups.items():
                for name, var in grp.variables.items():
                    if getattr(var, "kegon_view", "") == "points":
                        points[f"{comp}/{gname}"] = (grp, name)
                        times = grp["time"][:] if times is None else times
    if times is None:
        raise ScenarioError(f"{run_dir}: nothing to render (no volume or point outputs recorded)")
    return np.asarray(times), volumes, points


def terrain_silhouette(run_dir: Path, grid: Grid | None):
    """The occupancy of static geometry components on ``grid`` (None when there is none)."""
    if grid is None:
        return None
    from . import api
    try:
        setup = api.load(run_dir / "scenario.yaml")  # the checked loader: a damaged file is no traceback
    except KegonError:
        return None
    for name in setup.plan.setup_order:
        node = setup.plan.nodes[name]
        if node.inputs or not any(p.kind is DataKind.GEOMETRY for p in node.outputs):
            continue
        comp = node.cls(node.params, name)
        from .core import Context
        comp.setup(Context(name, np.random.default_rng(0), setup.scenario.time.window))
        for value in comp.get_outputs().values():
            if hasattr(value, "occupancy"):
                return np.asarray(value.occupancy(grid))
    return None


def _particles_at(grp, name, frame):
    counts = grp["particle_count"][:]
    if frame >= len(counts):
        return np.zeros((0, 3))
    start = int(np.sum(counts[:frame]))
    return grp[name][start:start + int(counts[frame])]


def draw(ax, view: str, frame: int, volumes, points, solid, grid: Grid | None, title: str = "") -> None:
    a, b = (0, 2) if view == "side" else (1, 2)   # horizontal and vertical axes
    along = 1 if view == "side" else 0
    ax.set_facecolor("#20303f")
    if grid is not None:
        extent = (grid.lo[a], grid.hi[a], grid.lo[b], grid.hi[b])
        for var, g in volumes.values():
            if frame < len(var):
                column = np.asarray(var[frame], float).sum(axis=along) * g.spacing[along]
                vmax = max(float(column.max()), 1e-12)
                shown = np.log10(np.maximum(column, vmax * 1e-4) / vmax)
                ax.imshow(shown.T, origin="lower", extent=extent, cmap="bone", vmin=-4, vmax=0,
                          interpolation="bilinear", aspect="equal")
        if solid is not None:
            filled = solid.mean(axis=along) > (0.5 if view == "side" else 0.999)
            rgba = np.zeros((*filled.T.shape, 4))
            rgba[filled.T] = (0.42, 0.36, 0.30, 1.0)
            ax.imshow(rgba, origin="lower", extent=extent, aspect="equal", interpolation="nearest")
        ax.set_xlim(grid.lo[a], grid.hi[a])
        ax.set_ylim(grid.lo[b], grid.hi[b])
    for key, (grp, name) in points.items():
        pos = _particles_at(grp, name, frame)
        if len(pos):
            style = POINT_STYLE.get(key.split("/")[-1], dict(s=0.3, c="w", alpha=0.5))
            ax.scatter(pos[:, a], pos[:, b], linewidths=0, **style)
    ax.set_xlabel("x [m]" if a == 0 else "y [m]")
    ax.set_ylabel("z [m]")
    ax.set_title(title, fontsize=8)


def render(run_dir: str | Path, times: list[float] | None = None, out: str | Path | None = None) -> list[Path]:
    """Side and front views at the given times (default: the last frame); returns the PNG paths."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run_dir = Path(run_dir)
    if (run_dir / "sweep.yaml").exists():
        return [contact_sheet(run_dir, out)]
    t_all, volumes, points = _frames(run_dir)
    grid = next(iter(volumes.values()))[1] if volumes else None
    solid = terrain_silhouette(run_dir, grid)
    frames = [len(t_all) - 1] if not times else [int(np.argmin(np.abs(t_all - t))) for t in times]
    out_dir = Path(out) if out else run_dir / "render"
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for f in frames:
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.6), dpi=130, gridspec_kw={"width_ratios": [1.5, 1]})
        for ax, view in zip(axes, ("side", "front")):
            draw(ax, view, f, volumes, points, solid, grid, f"{view} view, t = {t_all[f]:.2f} s")
        fig.tight_layout()
        path = out_dir / f"views_t{t_all[f]:07.2f}.png"
        fig.savefig(path)
        plt.close(fig)
        paths.append(path)
    return paths


def contact_sheet(sweep_dir: Path, out: str | Path | None = None) -> Path:
    """Side views of every completed variant of a sweep at its last frame."""
    import json

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = sorted(p for p in sweep_dir.iterdir() if p.is_dir() and (p / "summary.json").exists()
                  and p.name != "sources" and json.loads((p / "summary.json").read_text())["status"] == "completed")
    if not runs:
        raise ScenarioError(f"{sweep_dir}: no completed variant to render")
    cols = min(3, len(runs))
    rows = -(-len(runs) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.5 * cols, 3.2 * rows), dpi=120, squeeze=False)
    for ax, run in zip(axes.flat, runs):
        t_all, volumes, points = _frames(run)
        grid = next(iter(volumes.values()))[1] if volumes else None
        draw(ax, "side", len(t_all) - 1, volumes, points, terrain_silhouette(run, grid), grid,
             f"{run.name}, t = {t_all[-1]:.1f} s")
    for ax in list(axes.flat)[len(runs):]:
        ax.axis("off")
    fig.tight_layout()
    path = Path(out) if out else sweep_dir / "contact.png"
    fig.savefig(path)
    plt.close(fig)
    return path


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="kegon render", description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", help="a run directory, or a sweep directory for a contact sheet")
    ap.add_argument("--times", default=None, help="comma-separated simulated times [s] (default: the last frame)")
    ap.add_argument("--out", default=None, help="output folder (default: RUN_DIR/render)")
    a = ap.parse_args(argv)
    times = [float(t) for t in a.times.split(",")] if a.times else None
    for path in render(a.run_dir, times, a.out):
        print(path)
    return 0
