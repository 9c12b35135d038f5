"""``kegon render RUN_DIR``: side and front views (PNG) of the cloud density, stream and spray.

Views, comparable with the paper's Fig. 4: *side* looks along +y (x to the right, z up), *front* looks
along +x (y to the right, z up). Grid fields whose port says ``view: volume`` are integrated along the
line of sight and divided by the visibility threshold (the column ∫ D_c dl / 500, in metres: the
path length of visible cloud it equals) on one fixed logarithmic colour scale with its colour bar, so
that images of different runs compare; a white outline marks where the line of sight meets visible
cloud (D_c ≥ 500 somewhere along it). Particle positions whose port says ``view: points`` are
scattered; the terrain (its occupancy mask in ``fields.nc``; for older runs, rebuilt from the scenario)
is drawn as a silhouette. For a sweep directory, ``contact.png`` shows the side view of every variant
at its last frame on the shared scale, and ``difference.png`` each variant's column minus the first
variant's.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import netCDF4
import numpy as np

from . import cfnetcdf as cfnc
from .core import DataKind, Grid, KegonError, ScenarioError
from .text import first_paragraph

VISIBLE = 500.0  # D_c of one spray particle per voxel (β): the visibility threshold
COLUMN_RANGE = (1.0, 1e4)  # the colour scale of ∫ D_c dl / VISIBLE [m]


def _frames(run_dir: Path):
    """(times, volume fields {comp.port: (nc variable, Grid)}, particle groups {comp/group: nc group},
    the terrain masks {comp.port: (mask, Grid)} that fields.nc holds)."""
    volumes, points, masks, times = {}, {}, {}, None
    fields = run_dir / "fields.nc"
    if fields.exists():
        nc = netCDF4.Dataset(fields)
        nc.set_auto_mask(False)
        for comp, grp in nc.groups.items():
            for name, var in grp.variables.items():
                if getattr(var, "kegon_view", "") == "volume":
                    volumes[f"{comp}.{name}"] = (var, cfnc.grid_of(grp))
                    times = cfnc.times(grp)
                elif getattr(var, "kegon_view", "") == "solid":
                    masks[f"{comp}.{name}"] = (np.asarray(var[:], bool), cfnc.grid_of(grp))
    parts = run_dir / "particles.nc"
    if parts.exists():
        nc = netCDF4.Dataset(parts)
        nc.set_auto_mask(False)
        for comp, cgrp in nc.groups.items():
            for gname, grp in cgrp.groups.items():
                for name, var in grp.variables.items():
                    if getattr(var, "kegon_view", "") == "points":
                        points[f"{comp}/{gname}"] = (grp, name)
                        times = cfnc.times(grp) if times is None else times
    if times is None:
        raise ScenarioError(f"{run_dir}: nothing to render (no volume or point outputs recorded)")
    return np.asarray(times), volumes, points, masks


def terrain_silhouette(run_dir: Path, grid: Grid | None, masks: dict | None = None):
    """The terrain's occupancy of ``grid`` (None when there is none): the mask fields.nc holds, else the
    terrain rebuilt from the run's scenario (run directories written before the mask was recorded)."""
    if grid is None:
        return None
    for mask, mask_grid in (masks or {}).values():
        if (
            mask_grid.shape == grid.shape
            and np.allclose(mask_grid.lo, grid.lo)
            and np.allclose(mask_grid.spacing, grid.spacing)
        ):
            return mask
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
    offsets, counts = cfnc.frame_ranges(grp)
    if frame >= len(counts):
        return np.zeros((0, 3))
    return grp[name][int(offsets[frame]) : int(offsets[frame] + counts[frame])]


def _point_style(key: str, var) -> dict:
    """A particle set's scatter style: its port's declared colour and opacity (Port.display), else white
    at 0.5."""
    style: dict[str, Any] = dict(s=0.3, c="w", alpha=0.5)
    display = cfnc.display_of(var)
    if display is not None and display.color is not None:
        style["c"] = "#{:02x}{:02x}{:02x}".format(*display.color)
    if display is not None and display.opacity is not None:
        style["alpha"] = display.opacity
    return style


def column(var, grid: Grid, frame: int, along: int) -> tuple[np.ndarray, np.ndarray]:
    """(∫ D_c dl / VISIBLE [m] along axis ``along``, whether the line of sight meets visible cloud)."""
    field = np.asarray(var[frame], float)
    return field.sum(axis=along) * grid.spacing[along] / VISIBLE, np.asarray((field >= VISIBLE).any(axis=along))


def _terrain(ax, solid, along, extent, view):
    filled = solid.mean(axis=along) > (0.5 if view == "side" else 0.999)
    rgba = np.zeros((*filled.T.shape, 4))
    rgba[filled.T] = (0.42, 0.36, 0.30, 1.0)
    ax.imshow(rgba, origin="lower", extent=extent, aspect="equal", interpolation="nearest")


def draw(ax, view: str, frame: int, volumes, points, solid, grid: Grid | None, title: str = ""):
    """One view; returns the image of the cloud column (for a colour bar) or None."""
    from matplotlib.colors import LogNorm

    a, b = (0, 2) if view == "side" else (1, 2)  # horizontal and vertical axes
    along = 1 if view == "side" else 0
    ax.set_facecolor("#20303f")
    image = None
    if grid is not None:
        extent = (grid.lo[a], grid.hi[a], grid.lo[b], grid.hi[b])
        for var, g in volumes.values():
            if frame < len(var):
                amount, visible = column(var, g, frame, along)
                shown = np.ma.masked_less(amount, COLUMN_RANGE[0] * 1e-3)
                image = ax.imshow(
                    shown.T,
                    origin="lower",
                    extent=extent,
                    cmap="bone",
                    norm=LogNorm(*COLUMN_RANGE, clip=True),
                    interpolation="nearest",
                    aspect="equal",
                )
                if visible.any():
                    ax.contour(visible.T.astype(float), levels=[0.5], colors="w", linewidths=0.6, extent=extent)
        if solid is not None:
            _terrain(ax, solid, along, extent, view)
        ax.set_xlim(grid.lo[a], grid.hi[a])
        ax.set_ylim(grid.lo[b], grid.hi[b])
    for key, (grp, name) in points.items():
        pos = _particles_at(grp, name, frame)
        style = _point_style(key, grp[name])
        if len(pos) and style.get("s", 1) > 0:
            ax.scatter(pos[:, a], pos[:, b], linewidths=0, **style)
    ax.set_xlabel("x [m]" if a == 0 else "y [m]")
    ax.set_ylabel("z [m]")
    ax.set_title(title, fontsize=8)
    return image


def _colorbar(fig, image, axes, label="cloud column ∫ D_c dl / 500 [m] (white: visible)"):
    if image is not None:
        fig.colorbar(image, ax=axes, shrink=0.85, label=label)


def render(run_dir: str | Path, times: list[float] | None = None, out: str | Path | None = None) -> list[Path]:
    """Side and front views at the given times (default: the last frame); returns the PNG paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run_dir = Path(run_dir)
    if (run_dir / "sweep.yaml").exists():
        return [contact_sheet(run_dir, out)]
    t_all, volumes, points, masks = _frames(run_dir)
    grid = next(iter(volumes.values()))[1] if volumes else None
    solid = terrain_silhouette(run_dir, grid, masks)
    frames = [len(t_all) - 1] if not times else [int(np.argmin(np.abs(t_all - t))) for t in times]
    out_dir = Path(out) if out else run_dir / "render"
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for f in frames:
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.6), dpi=130, gridspec_kw={"width_ratios": [1.5, 1]})
        images = [
            draw(ax, view, f, volumes, points, solid, grid, f"{view} view, t = {t_all[f]:.2f} s")
            for ax, view in zip(axes, ("side", "front"))
        ]
        _colorbar(fig, images[0], list(axes))
        path = out_dir / f"views_t{t_all[f]:07.2f}.png"
        fig.savefig(path)
        plt.close(fig)
        paths.append(path)
    return paths


def _completed(sweep_dir: Path) -> list[Path]:
    import json

    return sorted(
        p
        for p in sweep_dir.iterdir()
        if p.is_dir()
        and (p / "summary.json").exists()
        and p.name != "sources"
        and json.loads((p / "summary.json").read_text())["status"] == "completed"
    )


def _variant_titles(sweep_dir: Path, runs: list[Path]) -> dict[Path, str]:
    """Each variant by its swept values with units (rock.height = 20 m), else by its directory name."""
    import yaml

    from . import api
    from .plots import variant_title

    try:
        setup = api.load(sweep_dir / "sweep.yaml")
        swept = list(setup.scenario.sweep.parameters) if setup.scenario.sweep else []
        return {
            r: variant_title(setup, yaml.safe_load((r / "scenario.yaml").read_text()), swept) or r.name for r in runs
        }
    except (KegonError, OSError, ValueError, yaml.YAMLError):
        return {r: r.name for r in runs}


def _difference(ax, delta: np.ndarray, g: Grid, solid, title: str):
    """One panel of difference.png: a column difference (x, z) on the symmetric log scale."""
    from matplotlib.colors import SymLogNorm

    extent = (g.lo[0], g.hi[0], g.lo[2], g.hi[2])
    norm = SymLogNorm(linthresh=1.0, vmin=-COLUMN_RANGE[1], vmax=COLUMN_RANGE[1])
    image = ax.imshow(delta.T, origin="lower", extent=extent, cmap="RdBu_r", norm=norm, interpolation="nearest")
    if solid is not None:
        _terrain(ax, solid, 1, extent, "side")
    ax.set_title(title, fontsize=8)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    return image


def contact_sheet(sweep_dir: Path, out: str | Path | None = None) -> Path:
    """Side views of every completed variant of a sweep at its last frame, on one colour scale, and
    (``difference.png`` beside it) each variant's cloud column minus the first variant's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = _completed(sweep_dir)
    if not runs:
        raise ScenarioError(f"{sweep_dir}: no completed variant to render")
    names = _variant_titles(sweep_dir, runs)
    cols = min(3, len(runs))
    rows = -(-len(runs) // cols)
    sheets = {
        name: plt.subplots(rows, cols, figsize=(4.8 * cols, 3.0 * rows + 0.6), dpi=120, squeeze=False)
        for name in ("contact", "difference")
    }
    first, image, delta_image = None, None, None
    for k, run in enumerate(runs):
        t_all, volumes, points, masks = _frames(run)
        grid = next(iter(volumes.values()))[1] if volumes else None
        solid = terrain_silhouette(run, grid, masks)
        frame, title = len(t_all) - 1, f"{names[run]}, t = {t_all[-1]:.1f} s"
        ax = sheets["contact"][1].flat[k]
        image = draw(ax, "side", frame, volumes, points, solid, grid, title) or image
        if not volumes:
            continue
        var, g = next(iter(volumes.values()))
        amount, _ = column(var, g, frame, 1)
        first = amount if first is None else first
        title = f"{names[run]}\nminus {names[runs[0]]}" if k else f"{names[run]} (the reference)"
        delta_image = _difference(sheets["difference"][1].flat[k], amount - first, g, solid, title)
    paths = []
    for name, (fig, axes) in sheets.items():
        for ax in list(axes.flat)[len(runs) :]:
            ax.axis("off")
        if name == "contact":
            _colorbar(fig, image, list(axes.flat))
        else:
            _colorbar(fig, delta_image, list(axes.flat), label="difference of ∫ D_c dl / 500 [m]")
        path = Path(out) if out else sweep_dir / "contact.png"
        path = path if name == "contact" else path.with_name("difference.png")
        fig.savefig(path)
        plt.close(fig)
        paths.append(path)
    return paths[0]


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="kegon render", description=first_paragraph(__doc__))
    ap.add_argument("run_dir", help="a run directory, or a sweep directory for a contact sheet")
    ap.add_argument("--times", default=None, help="comma-separated simulated times [s] (default: the last frame)")
    ap.add_argument("--out", default=None, help="output folder (default: RUN_DIR/render)")
    a = ap.parse_args(argv)
    times = [float(t) for t in a.times.split(",")] if a.times else None
    for path in render(a.run_dir, times, a.out):
        print(path)
    return 0
