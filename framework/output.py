"""Observers that write a run directory: netCDF frames, diagnostics, summary, progress (checkpoints:
:mod:`.checkpoint`).

Crash safety (NOTES.md): netCDF is written uncompressed with ``sync()`` after every frame and a
``frames_written`` attribute, so a killed run leaves every completed frame readable; when the run
completes the files are compressed into a temporary file that atomically replaces the original.

Layout (CF-1.8, see :mod:`kegon.framework.cfnetcdf`): the unlimited ``time`` axis at the root of each
file, shared by its groups. ``fields.nc``: one group per component holding its grid-field and scalar
ports, and the terrain's occupancy of the fields' grid in the terrain's group. ``particles.nc``: one
group per component and particle set (``stream/water``), a CF contiguous ragged array with
``particle_count(time)`` and ``particle_offset(time)``.
"""

from __future__ import annotations

import csv
import datetime as _dt
import fnmatch
import json
import os
import sys
from pathlib import Path
from typing import Literal

import netCDF4
import numpy as np

from . import cfnetcdf as cfnc
from .core import DataKind, Grid, Port, SimulationError
from .rundir import atomic_write
from .scheduler import Observer, Simulation

PARTICLE_CHUNK = 1 << 18  # particles per chunk of a ragged particle variable (1 MiB of float32)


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


class NetCDFWriter(Observer):
    """Writes recorded grid fields and scalars to fields.nc, particles to particles.nc (layout: cfnetcdf)."""

    def __init__(
        self,
        run_dir: Path,
        record: list[str],
        resume_frames: int | None = None,
        compress: bool = True,
        stem: str = "",
        every_window: bool = False,
        terrain: bool = True,
    ):
        self.run_dir = Path(run_dir)
        self.record = record
        self.resume_frames = resume_frames
        self.compress = compress
        self.stem = stem  # file names: {stem}fields.nc, {stem}particles.nc
        self.every_window = every_window  # write after every window (index k), not every frame
        self.reads_every_window = every_window  # then every window publishes every port
        self.terrain = terrain  # write the terrain's occupancy of the fields' grid into fields.nc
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
        mode: Literal["a", "w"] = "a" if self.resume_frames is not None else "w"
        if self.field_ports:
            self.fields = netCDF4.Dataset(self.run_dir / f"{self.stem}fields.nc", mode, format="NETCDF4")
        if self.particle_ports:
            self.parts = netCDF4.Dataset(self.run_dir / f"{self.stem}particles.nc", mode, format="NETCDF4")
        if mode == "w":
            stamp = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
            for ds in (self.fields, self.parts):
                if ds is not None:
                    cfnc.init_root(
                        ds,
                        f"kegon run: {sim.scenario.name}",
                        f"{stamp} written by kegon {cfnc.kegon_version()} (scenario {sim.scenario.name})",
                    )
            if self.fields is not None and self.terrain:
                self._write_terrain_mask(sim)
        elif self.resume_frames is not None:  # always so in mode "a"
            self.frames = self.resume_frames
            for ds in (d for d in (self.fields, self.parts) if d is not None):
                for _, grp in cfnc.walk(ds):
                    for var in grp.variables.values():
                        cfnc.bounded_cache(var)
            if self.parts is not None:
                for path, grp in cfnc.walk(self.parts):
                    if "particle_count" in grp.variables:
                        counts = np.asarray(grp["particle_count"][: self.frames], np.int64)
                        self._particle_offset[path] = int(np.sum(counts)) if self.frames else 0

    def _field_grid(self, sim: Simulation) -> Grid | None:
        for name, port in self.field_ports:
            if port.kind is DataKind.GRID_FIELD:
                return component_grid(sim, name)
        return None

    def _write_terrain_mask(self, sim: Simulation) -> None:
        """``<port>_mask(x, y, z)`` in the group of each recorded solid geometry: which cells of the grid the
        fields live on are solid (so that export and render need not rebuild the terrain)."""
        grid = self._field_grid(sim)
        if grid is None or self.fields is None:  # start() calls this with fields.nc open
            return
        for name in sim.plan.setup_order:
            for port in sim.plan.nodes[name].outputs:
                value = sim.published.get(name, {}).get(port.name)
                if (
                    port.kind is not DataKind.GEOMETRY
                    or value is None
                    or not hasattr(value, "occupancy")
                    or not selected(self.record, name, port.name)
                ):
                    continue
                mask = np.asarray(value.occupancy(grid), bool)
                grp = cfnc.group(self.fields, name)
                dims, _ = cfnc.define_dims(grp, port, ("x", "y", "z"), mask.shape, grid)
                var = grp.createVariable(f"{port.name}_mask", "i1", dims)
                var.long_name = f"cells whose centre lies inside {name}.{port.name}"
                var.flag_values = np.array([0, 1], np.int8)
                var.flag_meanings = "air solid"
                var.kegon_view = "solid"
                var[:] = mask.astype(np.int8)

    def on_frame(self, sim: Simulation, frame: int) -> None:
        if not self.every_window:
            self.write(sim, frame)
        elif sim.k == 0:
            self.write(sim, 0)

    def on_window(self, sim: Simulation) -> None:
        if self.every_window:
            self.write(sim, sim.k)

    def _field_var(self, sim: Simulation, name: str, port: Port, value: np.ndarray):
        if self.fields is None:  # write() calls this only with fields.nc open
            raise SimulationError(f"{name}.{port.name}: {self.stem}fields.nc is not open")
        grp = cfnc.group(self.fields, name)
        if port.name in grp.variables:
            return grp[port.name]
        if port.kind is DataKind.SCALAR:
            grid = None
            names = port.dims if len(port.dims) == value.ndim else (f"{port.name}_index",) * value.ndim
        else:
            grid, names = component_grid(sim, name), port.dims
        dims, coords = cfnc.define_dims(grp, port, names, value.shape, grid)
        # one frame per chunk: a frame is written with one chunk write, and a reader of one frame
        # touches only its own chunk
        var = grp.createVariable(
            port.name,
            cfnc.file_dtype(value.dtype),
            ("time", *dims),
            chunksizes=(1, *value.shape) if value.ndim else None,
        )
        cfnc.bounded_cache(var)
        cfnc.set_attrs(var, port, coords)
        return var

    def _particle_var(self, grp, port: Port, value: np.ndarray):
        if port.name in grp.variables:
            return grp[port.name]
        dims, coords = cfnc.define_dims(grp, port, port.dims[1:], value.shape[1:], None)
        var = grp.createVariable(
            port.name, cfnc.file_dtype(value.dtype), ("particle", *dims), chunksizes=(PARTICLE_CHUNK, *value.shape[1:])
        )
        cfnc.bounded_cache(var)
        cfnc.set_attrs(var, port, coords)
        return var

    def write(self, sim: Simulation, frame: int) -> None:
        if self.fields is not None:
            self.fields["time"][frame] = sim.t
            for name, port in self.field_ports:
                value = np.asarray(sim.published[name][port.name])
                var = self._field_var(sim, name, port, value)
                var[frame] = cfnc.to_file(value, var.dtype, f"{name}.{port.name}")
            self.fields.frames_written = np.int32(frame + 1)
            self.fields.sync()
        if self.parts is not None:
            self.parts["time"][frame] = sim.t
            counts: dict[str, int] = {}
            for name, port in self.particle_ports:
                path = f"{name}/{port.group}"
                value = np.asarray(sim.published[name][port.name])
                grp = cfnc.group(self.parts, path)
                cfnc.particle_group(grp)
                var = self._particle_var(grp, port, value)
                start, n = self._particle_offset.get(path, 0), value.shape[0]
                if path not in counts:
                    if start + n > cfnc.INT32_MAX:
                        raise SimulationError(
                            f"{self.parts.filepath()} {path}: more than 2^31 - 1 particles in one file (CF-1.8 "
                            f"offsets are int32); record them less often (output.every) or fewer (output.record)"
                        )
                    grp["particle_count"][frame] = n
                    grp["particle_offset"][frame] = start
                    counts[path] = n
                if n:
                    var[start : start + n] = cfnc.to_file(value, var.dtype, f"{name}.{port.name}")
            for path, n in counts.items():
                self._particle_offset[path] = self._particle_offset.get(path, 0) + n
            self.parts.frames_written = np.int32(frame + 1)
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


def compress_netcdf(path: Path) -> None:
    """Copy ``path`` into a zlib-compressed file (frames_written frames) and atomically replace it."""
    tmp = path.with_suffix(".nc.tmp")
    with netCDF4.Dataset(path) as src, netCDF4.Dataset(tmp, "w", format="NETCDF4") as dst:
        frames = int(getattr(src, "frames_written", 0))
        _copy_group(src, dst, frames)
    os.replace(tmp, path)


def _copy_group(src, dst, frames: int) -> None:
    """Copy a group compressed, chunk by chunk: memory stays one chunk (a frame, or PARTICLE_CHUNK
    particles) whatever the size of the file."""
    dst.setncatts({k: src.getncattr(k) for k in src.ncattrs()})
    limits: dict[str, int] = {}
    if "particle_count" in src.variables:
        limits["particle"] = int(np.sum(src["particle_count"][:frames]))
    for name, dim in src.dimensions.items():
        dst.createDimension(name, None if dim.isunlimited() else len(dim))
    for name, var in src.variables.items():
        chunks = var.chunking()
        out = dst.createVariable(
            name,
            var.dtype,
            var.dimensions,
            zlib=True,
            complevel=1,
            shuffle=True,
            chunksizes=None if chunks in (None, "contiguous") else chunks,
        )
        out.setncatts({k: var.getncattr(k) for k in var.ncattrs()})
        cfnc.bounded_cache(var)  # read and written chunk by chunk: nothing gains from keeping them
        cfnc.bounded_cache(out)
        var.set_auto_chartostring(False)  # label variables are copied as the characters they are
        out.set_auto_chartostring(False)
        if not var.dimensions:
            continue
        first = var.dimensions[0]
        n = frames if first == "time" else limits.get(first, var.shape[0])
        step = 1 if first == "time" else PARTICLE_CHUNK
        for start in range(0, n, step):
            out[start : min(start + step, n)] = var[start : min(start + step, n)]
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
        row = {
            "window": rec.k,
            "t_end_s": sim.t,
            "iterations": rec.iterations,
            "residual": rec.residual,
            "overhead_s": rec.overhead,
        }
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
    """Progress in windows, with the simulated time, windows/s and ETA; the wall-time shares at the end.

    Before the first window the components compile their kernels under a message of its own, with its
    time; the bar starts after it, so that its rate and ETA are the windows' alone. A resumed run says
    at which window and time it continues. A kernel compiled in the middle of the run is named.
    """

    def __init__(self, enabled: bool = True, stream=None):
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self.bar = None

    def _say(self, text: str) -> None:
        if self.bar is not None:
            self.bar.write(text, file=self.stream)
        else:
            print(text, file=self.stream, flush=True)

    def start(self, sim):
        if self.enabled and sim.k > 0:
            self._say(
                f"{sim.scenario.name}: resuming at window {sim.k} of {sim.n_windows} "
                f"(t = {sim.t:g} s of {sim.scenario.time.end:g} s)"
            )

    def on_compile_start(self, sim):
        if self.enabled:
            self._say(f"{sim.scenario.name}: compiling kernels (or loading them from numba's cache) ...")

    def on_compiled(self, sim):
        if self.enabled:
            self._say(f"{sim.scenario.name}: {compile_line(sim)}")
            self._open(sim)

    def _open(self, sim):
        from tqdm import tqdm

        self.bar = tqdm(
            total=sim.n_windows,
            initial=sim.k,
            unit="window",
            file=self.stream,
            dynamic_ncols=True,
            desc=sim.scenario.name,
            mininterval=0.5,
        )

    def on_window(self, sim):
        if not self.enabled:
            return
        if self.bar is None:
            self._open(sim)
        for line in midrun_lines([(sim.record.k, n, c) for n, c in sim.record.compiled]):
            self._say(f"  note: {line}")
        self.bar.set_postfix_str(f"t={sim.t:.3f}/{sim.scenario.time.end:g} s", refresh=False)
        self.bar.update(1)

    def finish(self, sim, completed):
        if self.bar is not None:
            self.bar.close()
            self.bar = None
        if self.enabled:
            print(wall_share_table(sim), file=self.stream)


def compile_line(sim: Simulation) -> str:
    """'kernels ready in 12.3 s (stream 8.1 s, cloud 4.2 s)': the compile phase, by component."""
    parts = [f"{n} {s:.1f} s" for n, s in sorted(sim.compile_wall.items(), key=lambda kv: -kv[1]) if s >= 0.05]
    text = ", ".join(parts)
    if sim.compiled_aside:  # their time is what the run waited for them, not their compilation
        text += f"{'; ' if text else ''}{', '.join(sim.compiled_aside)} compiled in a second process meanwhile"
    return f"kernels ready in {sim.compile_total:.1f} s" + (f" ({text})" if text else "")


def midrun_lines(entries) -> list[str]:
    """'cloud compiled advect, dot mid-run, in window 0 (14.1 s, not in the window's time)': by window and
    component, from (window, component, Compilation) entries."""
    grouped: dict[tuple[int, str], list] = {}
    for k, name, c in entries:
        grouped.setdefault((k, name), []).append(c)
    lines = []
    for (k, name), cs in grouped.items():
        kernels = ", ".join(dict.fromkeys(c.kernel for c in cs))
        if len(kernels) > 120:
            kernels = kernels[:117].rsplit(", ", 1)[0] + ", ..."
        lines.append(
            f"{name} compiled {len(cs)} kernel{'s' if len(cs) > 1 else ''} mid-run, in window {k} "
            f"({sum(c.seconds for c in cs):.1f} s, not in the window's time: {kernels}); "
            f"its compile() should compile {'them' if len(cs) > 1 else 'it'}"
        )
    return lines


def wall_share_table(sim: Simulation) -> str:
    total = sum(sim.wall_total.values()) + sim.overhead_total
    lines = ["wall time by component:"]
    for name, wall in sorted(sim.wall_total.items(), key=lambda kv: -kv[1]):
        share = 100 * wall / total if total else 0.0
        lines.append(f"  {name:<14} {wall:9.3f} s  {share:5.1f} %")
    share = 100 * sim.overhead_total / total if total else 0.0
    lines.append(f"  {'(scheduler)':<14} {sim.overhead_total:9.3f} s  {share:5.1f} %")
    lines.append(f"  {'(compiling)':<14} {sim.compile_total:9.3f} s  (kernels, apart from the shares above)")
    lines += [f"  note: {line}" for line in midrun_lines(sim.compiled_midrun)]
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
        "notes": list(sim.plan.notes) + ([sim.ended] if sim.ended else []) + midrun_lines(sim.compiled_midrun),
        "ended_by_component": sim.ended,
        "wall_share": {n: (w / total if total else 0.0) for n, w in sim.wall_total.items()},
        "compile_s": sim.compile_total,
        "compile_wall_s": dict(sim.compile_wall),
        "compiled_aside": list(sim.compiled_aside),
        "compiled_midrun": [
            {"window": k, "component": n, "kernel": c.kernel, "seconds": c.seconds} for k, n, c in sim.compiled_midrun
        ],
        "scheduler_overhead_share": sim.overhead_total / total if total else 0.0,
        "last_window": {
            "iterations": sim.record.iterations,
            "residual": sim.record.residual,
            "substeps": sim.record.substeps,
            "diagnostics": sim.record.diagnostics,
        },
    }
    atomic_write(Path(run_dir) / "summary.json", json.dumps(summary, indent=2, default=_jsonable).encode())
    return summary


def _jsonable(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)
