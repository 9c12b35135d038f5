"""Observers that write a run directory: netCDF frames, diagnostics, summary, progress (checkpoints:
:mod:`.checkpoint`).

Crash safety (NOTES.md): netCDF is written uncompressed with ``sync()`` after every frame and a
``frames_written`` attribute, so a killed run leaves every completed frame readable; when the run
completes the files are compressed into a temporary file that atomically replaces the original.

Layout of ``fields.nc``: one group per component holding its grid-field and scalar ports over an
unlimited ``time``. ``particles.nc``: one group per component and particle group (``stream/water``),
a CF contiguous ragged array: ``particle_count(time)`` with ``sample_dimension = "particle"``.
"""

from __future__ import annotations

import csv
import fnmatch
import json
import os
import sys
from pathlib import Path

import netCDF4
import numpy as np

from .core import DataKind, Grid, Port
from .rundir import atomic_write
from .scheduler import Observer, Simulation


def selected(record: list[str], comp: str, port: str) -> bool:
    """Does an ``output.record`` pattern list select ``comp.port``?"""
    for pattern in record:
        if "." in pattern:
            if fnmatch.fnmatchcase(f"{comp}.{port}", pattern):
                return True
        elif fnmatch.fnmatchcase(comp, pattern):
            return True
    return False


def component_grid(sim: Simulation, name: str) -> Grid | None:
    """The grid a component's grid fields live on: its own Grid output, else a Grid it receives."""
    for value in sim.published.get(name, {}).values():
        if isinstance(value, Grid):
            return value
    for e in sim.plan.inputs_of(name):
        if e.static:
            value = sim.published[e.src][e.src_port]
            if isinstance(value, Grid):
                return value
    return None


def _attrs(var, port: Port) -> None:
    var.units = port.units
    var.long_name = port.long_name or port.description or port.name
    if port.standard_name:
        var.standard_name = port.standard_name
    # enough of the port to rebuild it when the file is replayed (kegon.framework.replay)
    var.kegon_kind = port.kind.value
    var.kegon_dims = " ".join(port.dims)
    for attr in ("group", "view", "color_by"):
        if getattr(port, attr):
            setattr(var, f"kegon_{attr}", getattr(port, attr))


class NetCDFWriter(Observer):
    """Writes recorded grid fields and scalars to fields.nc, particles to particles.nc."""

    def __init__(self, run_dir: Path, record: list[str], resume_frames: int | None = None, compress: bool = True,
                 stem: str = "", every_window: bool = False):
        self.run_dir = Path(run_dir)
        self.record = record
        self.resume_frames = resume_frames
        self.compress = compress
        self.stem = stem                  # file names: {stem}fields.nc, {stem}particles.nc
        self.every_window = every_window  # write after every window (index k), not every frame
        self.fields: netCDF4.Dataset | None = None
        self.parts: netCDF4.Dataset | None = None
        self.frames = 0
        self._particle_offset: dict[str, int] = {}

    # which ports go where
    def _ports(self, sim: Simulation, kinds) -> list[tuple[str, Port]]:
        out = []
        for name in sim.plan.step_order:
            for port in sim.plan.nodes[name].outputs:
                if port.kind in kinds and selected(self.record, name, port.name):
                    out.append((name, port))
        return out

    def start(self, sim: Simulation) -> None:
        self.field_ports = self._ports(sim, (DataKind.GRID_FIELD, DataKind.SCALAR))
        self.particle_ports = self._ports(sim, (DataKind.PARTICLES,))
        mode = "a" if self.resume_frames is not None else "w"
        if self.field_ports:
            self.fields = netCDF4.Dataset(self.run_dir / f"{self.stem}fields.nc", mode, format="NETCDF4")
        if self.particle_ports:
            self.parts = netCDF4.Dataset(self.run_dir / f"{self.stem}particles.nc", mode, format="NETCDF4")
        if mode == "w":
            for ds in (self.fields, self.parts):
                if ds is not None:
                    ds.Conventions = "CF-1.8"
                    ds.title = f"kegon run: {sim.scenario.name}"
                    ds.frames_written = 0
        else:
            self.frames = self.resume_frames
            if self.parts is not None:
                for path, grp in _walk_groups(self.parts):
                    if "particle_count" in grp.variables:
                        counts = grp["particle_count"][: self.frames]
                        self._particle_offset[path] = int(np.sum(counts)) if self.frames else 0

    def _group(self, ds: netCDF4.Dataset, path: str, sim: Simulation):
        grp = ds
        for part in path.split("/"):
            grp = grp.groups[part] if part in grp.groups else grp.createGroup(part)
        if "time" not in grp.dimensions:
            grp.createDimension("time", None)
            t = grp.createVariable("time", "f8", ("time",))
            t.units = "s"
            t.standard_name = "time"
            t.long_name = "simulated time"
        return grp

    def _ensure_dims(self, grp, port: Port, value: np.ndarray, grid: Grid | None):
        dims = []
        for axis, dim in enumerate(port.dims):
            size = value.shape[axis]
            if dim not in grp.dimensions:
                grp.createDimension(dim, size)
                if dim in ("x", "y", "z"):
                    c = grp.createVariable(dim, "f8", (dim,))
                    c.units = "m"
                    c.long_name = f"{dim} of cell centres"
                    c.axis = dim.upper()
                    c[:] = grid.centers("xyz".index(dim)) if grid is not None else np.arange(size)
            elif len(grp.dimensions[dim]) != size:
                dim = f"{dim}_{port.name}"
                if dim not in grp.dimensions:
                    grp.createDimension(dim, size)
            dims.append(dim)
        return tuple(dims)

    def on_frame(self, sim: Simulation, frame: int) -> None:
        if not self.every_window:
            self.write(sim, frame)
        elif sim.k == 0:
            self.write(sim, 0)

    def on_window(self, sim: Simulation) -> None:
        if self.every_window:
            self.write(sim, sim.k)

    def write(self, sim: Simulation, frame: int) -> None:
        t = sim.t
        if self.fields is not None:
            for name, port in self.field_ports:
                value = np.asarray(sim.published[name][port.name])
                grp = self._group(self.fields, name, sim)
                if port.name not in grp.variables:
                    if port.kind is DataKind.SCALAR:
                        extra = ()
                        if value.ndim == 1:
                            dname = f"{port.name}_index"
                            grp.createDimension(dname, value.shape[0])
                            extra = (dname,)
                        dims = ("time", *extra)
                    else:
                        dims = ("time", *self._ensure_dims(grp, port, value, component_grid(sim, name)))
                    var = grp.createVariable(port.name, value.dtype, dims)
                    _attrs(var, port)
                grp["time"][frame] = t
                grp[port.name][frame] = value
            self.fields.frames_written = frame + 1
            self.fields.sync()
        if self.parts is not None:
            done: set[str] = set()
            for name, port in self.particle_ports:
                path = f"{name}/{port.group}"
                value = np.asarray(sim.published[name][port.name])
                grp = self._group(self.parts, path, sim)
                if "particle" not in grp.dimensions:
                    grp.createDimension("particle", None)
                    cnt = grp.createVariable("particle_count", "i8", ("time",))
                    cnt.sample_dimension = "particle"
                    cnt.long_name = "number of particles in this frame"
                    cnt.units = "1"
                if port.name not in grp.variables:
                    dims = ("particle",) + (("xyz",) if value.ndim == 2 else ())
                    if value.ndim == 2 and "xyz" not in grp.dimensions:
                        grp.createDimension("xyz", 3)
                    var = grp.createVariable(port.name, value.dtype, dims)
                    _attrs(var, port)
                start = self._particle_offset.get(path, 0)
                n = value.shape[0]
                if path not in done:
                    grp["time"][frame] = t
                    grp["particle_count"][frame] = n
                if n:
                    grp[port.name][start:start + n] = value
                done.add(path)
            for path in done:
                grp = self._group(self.parts, path, sim)
                self._particle_offset[path] = self._particle_offset.get(path, 0) + int(grp["particle_count"][frame])
            self.parts.frames_written = frame + 1
            self.parts.sync()
        self.frames = frame + 1

    def finish(self, sim: Simulation, completed: bool) -> None:
        for attr in ("fields", "parts"):
            ds = getattr(self, attr)
            if ds is not None:
                path = Path(ds.filepath())
                ds.close()
                setattr(self, attr, None)
                if completed and self.compress:
                    compress_netcdf(path)


def _walk_groups(grp, prefix=""):
    for name, sub in grp.groups.items():
        path = f"{prefix}/{name}" if prefix else name
        yield path, sub
        yield from _walk_groups(sub, path)


def compress_netcdf(path: Path) -> None:
    """Copy ``path`` into a zlib-compressed file (frames_written frames) and atomically replace it."""
    tmp = path.with_suffix(".nc.tmp")
    with netCDF4.Dataset(path) as src, netCDF4.Dataset(tmp, "w", format="NETCDF4") as dst:
        frames = int(getattr(src, "frames_written", 0))
        _copy_group(src, dst, frames)
    os.replace(tmp, path)


def _copy_group(src, dst, frames: int) -> None:
    dst.setncatts({k: src.getncattr(k) for k in src.ncattrs()})
    limits: dict[str, int] = {}
    if "particle_count" in src.variables:
        limits["particle"] = int(np.sum(src["particle_count"][:frames]))
    for name, dim in src.dimensions.items():
        dst.createDimension(name, None if dim.isunlimited() else len(dim))
    for name, var in src.variables.items():
        out = dst.createVariable(name, var.dtype, var.dimensions, zlib=True, complevel=1, shuffle=True)
        out.setncatts({k: var.getncattr(k) for k in var.ncattrs()})
        if not var.dimensions:
            continue
        first = var.dimensions[0]
        n = frames if first == "time" else limits.get(first, len(src.dimensions[first]))
        if n:
            out[:n] = var[:n]
    for name, grp in src.groups.items():
        _copy_group(grp, dst.createGroup(name), frames)


class DiagnosticsCSV(Observer):
    """One row per window: wall time and substeps per component, their diagnostics, coupling figures."""

    def __init__(self, run_dir: Path, resume_k: int | None = None):
        self.path = Path(run_dir) / "diagnostics.csv"
        self.resume_k = resume_k
        self.file = None
        self.writer = None
        self.columns: list[str] | None = None

    def start(self, sim):
        if self.resume_k is not None and self.path.exists():
            with self.path.open() as f:
                rows = list(csv.reader(f))
            keep = [r for r in rows[1:] if r and int(r[0]) < self.resume_k]
            self.columns = rows[0] if rows else None
            self.file = self.path.open("w", newline="")
            self.writer = csv.writer(self.file)
            if self.columns:
                self.writer.writerow(self.columns)
                self.writer.writerows(keep)
        else:
            self.file = self.path.open("w", newline="")
            self.writer = csv.writer(self.file)

    def on_window(self, sim):
        rec = sim.record
        row = {"window": rec.k, "t_end_s": sim.t, "iterations": rec.iterations,
               "residual": rec.residual, "overhead_s": rec.overhead}
        for name in sim.plan.step_order:
            row[f"{name}.wall_s"] = rec.wall.get(name, 0.0)
            row[f"{name}.substeps"] = rec.substeps.get(name, 0)
            for key, val in rec.diagnostics.get(name, {}).items():
                row[f"{name}.{key}"] = val
        if self.columns is None:
            self.columns = list(row)
            self.writer.writerow(self.columns)
        self.writer.writerow([row.get(c, "") for c in self.columns])
        self.file.flush()

    def finish(self, sim, completed):
        if self.file:
            self.file.close()


class Progress(Observer):
    """A progress bar in simulated time with windows/s and ETA; the wall-time shares at the end."""

    def __init__(self, enabled: bool = True, stream=None):
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self.bar = None

    def start(self, sim):
        if not self.enabled:
            return
        from tqdm import tqdm
        self.bar = tqdm(total=sim.n_windows, initial=sim.k, unit="window", file=self.stream,
                        dynamic_ncols=True, desc=sim.scenario.name, mininterval=0.5,
                        disable=not self.enabled)

    def on_window(self, sim):
        if self.bar is not None:
            self.bar.set_postfix_str(f"t={sim.t:.3f}/{sim.scenario.time.end:g} s", refresh=False)
            self.bar.update(1)

    def finish(self, sim, completed):
        if self.bar is not None:
            self.bar.close()
        if self.enabled:
            print(wall_share_table(sim), file=self.stream)


def wall_share_table(sim: Simulation) -> str:
    total = sum(sim.wall_total.values()) + sim.overhead_total
    lines = ["wall time by component:"]
    for name, wall in sorted(sim.wall_total.items(), key=lambda kv: -kv[1]):
        share = 100 * wall / total if total else 0.0
        lines.append(f"  {name:<14} {wall:9.3f} s  {share:5.1f} %")
    share = 100 * sim.overhead_total / total if total else 0.0
    lines.append(f"  {'(scheduler)':<14} {sim.overhead_total:9.3f} s  {share:5.1f} %")
    return "\n".join(lines)


def write_summary(run_dir: Path, sim: Simulation, status: str, wall: float, error: str | None = None) -> dict:
    total = sum(sim.wall_total.values()) + sim.overhead_total
    summary = {
        "scenario": sim.scenario.name,
        "status": status,
        "error": error,
        "windows": sim.k,
        "windows_planned": sim.n_windows,
        "sim_time_s": sim.t,
        "wall_time_s": wall,
        "scheme": sim.scheme,
        "built": list(sim.plan.step_order),
        "skipped": list(sim.plan.skipped),
        "notes": list(sim.plan.notes) + ([sim.ended] if sim.ended else []),
        "ended_by_component": sim.ended,
        "wall_share": {n: (w / total if total else 0.0) for n, w in sim.wall_total.items()},
        "scheduler_overhead_share": sim.overhead_total / total if total else 0.0,
        "last_window": {"iterations": sim.record.iterations, "residual": sim.record.residual,
                        "substeps": sim.record.substeps,
                        "diagnostics": sim.record.diagnostics},
    }
    atomic_write(Path(run_dir) / "summary.json", json.dumps(summary, indent=2, default=_jsonable).encode())
    return summary


def _jsonable(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)
