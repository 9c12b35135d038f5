"""``kegon export RUN_DIR --format vtk|ply|obj|vdb|netcdf-flat``: a run for ParaView, Blender, Houdini, CF tools.

Files go to ``RUN_DIR/export/<format>/`` (or ``--out DIR/<format>/``), frame ``i`` as ``NAME_iiii``:

- ``vtk``: ``fields_iiii.vti`` (VTK image data: every grid field and the terrain mask on the cell
  centres), ``<component>-<set>_iiii.vtp`` (VTK poly data of each particle set), ``terrain.vtp``, a
  ``.pvd`` time series per series, and ``run.pvd`` holding all of them as parts (open it in ParaView).
- ``ply``: ``<component>-<set>_iiii.ply`` point clouds (``x y z`` and every particle array as vertex
  properties) and ``terrain.ply`` (Blender, Houdini, MeshLab, CloudCompare).
- ``obj``: ``terrain.obj`` (any 3-D tool).
- ``vdb``: ``<component>-<port>_iiii.vdb``, each volume field (the cloud density) as an OpenVDB fog
  volume named ``density`` (Blender, Houdini). Needs OpenVDB's Python bindings: in this Python, or in
  the interpreter named by ``--vdb-python`` or ``KEGON_VDB_PYTHON`` (see :mod:`.vdb_writer`).
- ``netcdf-flat``: ``fields-<group>.nc`` and ``particles-<component>-<set>.nc``, one flat CF-1.8 file per
  group that VTK's netCDF CF reader (ParaView's) reads (:mod:`.export_netcdf`).

``--frames`` selects frames: ``all`` (default), ``last``, or a comma list of indices and ``start:stop[:step]``
ranges, negative counting from the end (``0,10:20,-1``). ``output.export`` in a scenario exports when the
run completes.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path

import netCDF4
import numpy as np

from . import cfnetcdf as cfnc
from .core import Grid, ScenarioError
from .meshes import read_ply_mesh, solid_meshes
from .text import first_paragraph

FORMATS = ("vtk", "ply", "obj", "vdb", "netcdf-flat")
VDB_PYTHON_ENV = "KEGON_VDB_PYTHON"


@dataclasses.dataclass
class FieldSet:
    """The grid fields of every group on one grid: ``series[comp.port]`` over time, ``static`` without."""

    grid: Grid
    series: dict = dataclasses.field(default_factory=dict)
    static: dict = dataclasses.field(default_factory=dict)
    volumes: dict = dataclasses.field(default_factory=dict)


@dataclasses.dataclass
class ParticleSet:
    name: str  # "stream-water"
    group: netCDF4.Group  # the netCDF group
    position: str  # the variable holding the positions

    def frame(self, i: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """(positions (n, 3), {array name: values}) of frame ``i``."""
        offsets, counts = cfnc.frame_ranges(self.group)
        lo, hi = int(offsets[i]), int(offsets[i] + counts[i])
        arrays = {
            name: np.asarray(var[lo:hi])
            for name, var in self.group.variables.items()
            if var.dimensions[:1] == ("particle",) and name != self.position
        }
        return np.asarray(self.group[self.position][lo:hi], float), arrays


def select_frames(spec: str | None, n: int) -> list[int]:
    """Frame indices from a ``--frames`` spec (see the module doc) for a run of ``n`` frames."""
    if n == 0:
        raise ScenarioError("--frames: the run has no completed frame to export")
    if spec in (None, "", "all"):
        return list(range(n))
    if spec == "last":
        return [n - 1]
    picked: list[int] = []
    for item in spec.split(","):
        try:
            if ":" in item:
                parts = [int(p) if p.strip() else None for p in item.split(":")]
                picked += list(range(n))[slice(*parts)]
            else:
                i = int(item)
                if not -n <= i < n:
                    raise IndexError
                picked.append(i % n)
        except (ValueError, IndexError, TypeError):
            raise ScenarioError(
                f"--frames: {item!r} is not a frame of this run (0..{n - 1}); use all, last, "
                f"indices or start:stop[:step] ranges, e.g. 0,10:20,-1"
            ) from None
    return sorted(set(picked))


class RunOutput:
    """A run directory's netCDF output, opened for reading (a context manager)."""

    def __init__(self, run_dir: str | Path):
        self.run_dir = Path(run_dir)
        paths = [self.run_dir / f for f in ("fields.nc", "particles.nc")]
        if not any(p.exists() for p in paths):
            raise ScenarioError(
                f"RUN_DIR: {self.run_dir} holds no fields.nc or particles.nc (a kegon run "
                f"directory written with output.netcdf: true)"
            )
        self.fields, self.parts = (self._open(p) for p in paths)

    @staticmethod
    def _open(path: Path):
        if not path.exists():
            return None
        ds = netCDF4.Dataset(path)
        ds.set_auto_mask(False)
        return ds

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        for ds in (self.fields, self.parts):
            if ds is not None:
                ds.close()

    @property
    def times(self) -> np.ndarray:
        ds = self.fields if self.fields is not None else self.parts
        n = int(getattr(ds, "frames_written", len(ds.dimensions["time"])))
        return cfnc.times(ds)[:n]

    def field_sets(self) -> list[FieldSet]:
        sets: list[FieldSet] = []
        for comp, grp in self.fields.groups.items() if self.fields is not None else ():
            if not all(d in grp.variables for d in ("x", "y", "z")):
                continue
            grid = cfnc.grid_of(grp)
            fs = next((s for s in sets if _same_grid(s.grid, grid)), None)
            if fs is None:
                fs = FieldSet(grid)
                sets.append(fs)
            for name, var in grp.variables.items():
                dims = var.dimensions
                if dims[:4] == ("time", "x", "y", "z") and (len(dims) == 4 or var.shape[4] == 3):
                    fs.series[f"{comp}.{name}"] = var
                    if getattr(var, "kegon_view", "") == "volume":
                        fs.volumes[f"{comp}.{name}"] = var
                elif dims == ("x", "y", "z"):
                    fs.static[f"{comp}.{name}"] = var
        return sets

    def particle_sets(self) -> list[ParticleSet]:
        out = []
        for path, grp in cfnc.walk(self.parts) if self.parts is not None else ():
            if "particle_count" not in grp.variables:
                continue
            vectors = [
                n
                for n, v in grp.variables.items()
                if v.dimensions[:1] == ("particle",) and v.ndim == 2 and v.shape[1] == 3
            ]
            points = [n for n in vectors if getattr(grp[n], "kegon_view", "") == "points"]
            metres = [n for n in vectors if getattr(grp[n], "units", "") == "m"]
            position = (points or metres or [None])[0]
            if position is not None:
                out.append(ParticleSet(path.replace("/", "-"), grp, position))
        return out

    def meshes(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        return {p.stem: read_ply_mesh(p) for p in solid_meshes(self.run_dir)}


def _same_grid(a: Grid, b: Grid) -> bool:
    return a.shape == b.shape and np.allclose(a.lo, b.lo) and np.allclose(a.spacing, b.spacing)


# -- formats -------------------------------------------------------------------------------------------


def _short(name: str, set_name: str) -> str:
    """``water_velocity`` in set ``stream-water`` -> ``velocity`` (PLY property and array names)."""
    prefix = set_name.split("-")[-1] + "_"
    return name[len(prefix) :] if name.startswith(prefix) else name


def export_vtk(run: RunOutput, frames: list[int], out: Path) -> list[Path]:
    from . import export_vtk as xv

    times, written, parts = run.times, [], []

    def series(name: str, files: list[tuple[float, str]]):
        written.append(xv.write_pvd(out / f"{name}.pvd", [(t, 0, f) for t, f in files]))
        parts.append(files)

    for k, fs in enumerate(run.field_sets()):
        name = "fields" if k == 0 else f"fields{k + 1}"
        static = {key: np.asarray(var[:]) for key, var in fs.static.items()}
        files = []
        for i in frames:
            arrays = {key: np.asarray(var[i]) for key, var in fs.series.items()} | static
            files.append((times[i], xv.write(xv.image_data(fs.grid, arrays), out / f"{name}_{i:04d}.vti").name))
        written += [out / f for _, f in files]
        series(name, files)
    for ps in run.particle_sets():
        files = []
        for i in frames:
            positions, arrays = ps.frame(i)
            poly = xv.point_cloud(positions, {_short(n, ps.name): a for n, a in arrays.items()})
            files.append((times[i], xv.write(poly, out / f"{ps.name}_{i:04d}.vtp").name))
        written += [out / f for _, f in files]
        series(ps.name, files)
    for name, (vertices, triangles) in run.meshes().items():
        written.append(xv.write(xv.triangle_mesh(vertices, triangles), out / f"{name}.vtp"))
        parts.append([(times[i], f"{name}.vtp") for i in frames])  # static: the same file at every time
    entries = [(t, part, f) for part, files in enumerate(parts) for t, f in files]
    written.append(xv.write_pvd(out / "run.pvd", sorted(entries)))
    return written


def export_ply(run: RunOutput, frames: list[int], out: Path) -> list[Path]:
    from plyfile import PlyData, PlyElement

    written = []
    for ps in run.particle_sets():
        for i in frames:
            positions, arrays = ps.frame(i)
            columns = {"x": positions[:, 0], "y": positions[:, 1], "z": positions[:, 2]}
            for name, values in arrays.items():
                short = _short(name, ps.name)
                if values.ndim == 2:
                    columns |= {f"{short}_{a}": values[:, j] for j, a in enumerate("xyz"[: values.shape[1]])}
                else:
                    columns[short] = values
            vertex = np.empty(len(positions), dtype=[(k, _ply_type(v.dtype)) for k, v in columns.items()])
            for key, values in columns.items():
                vertex[key] = values
            path = out / f"{ps.name}_{i:04d}.ply"
            PlyData(
                [PlyElement.describe(vertex, "vertex")],
                text=False,
                byte_order="<",
                comments=[f"kegon {ps.name}, frame {i}, t = {run.times[i]:g} s, metres, z up"],
            ).write(str(path))
            written.append(path)
    for mesh in solid_meshes(run.run_dir):
        written.append(Path(shutil.copy(mesh, out / mesh.name)))
    return written


def _ply_type(dtype: np.dtype) -> str:
    dt = np.dtype(dtype)
    if dt.kind == "f":
        return "f4" if dt.itemsize <= 4 else "f8"
    return {1: "i1", 2: "i2"}.get(dt.itemsize, "i4") if dt.kind == "i" else {1: "u1", 2: "u2"}.get(dt.itemsize, "u4")


def export_obj(run: RunOutput, frames: list[int], out: Path) -> list[Path]:
    import trimesh

    written = []
    for name, (vertices, triangles) in run.meshes().items():
        path = out / f"{name}.obj"
        trimesh.Trimesh(vertices, triangles, process=False).export(path, file_type="obj")
        written.append(path)
    if not written:
        raise ScenarioError(f"--format obj: {run.run_dir} holds no terrain mesh (*.ply written at the run's start)")
    return written


def export_netcdf_flat(run: RunOutput, frames: list[int], out: Path) -> list[Path]:
    from .export_netcdf import flatten_file

    written = []
    for ds in (run.fields, run.parts):
        if ds is not None:
            written += flatten_file(Path(ds.filepath()), out, frames, for_vtk=True)
    return written


def export_vdb(run: RunOutput, frames: list[int], out: Path, vdb_python: str | None = None) -> list[Path]:
    """Each volume field (``view: volume``) of each frame as ``<component>-<port>_iiii.vdb``, grid ``density``."""
    jobs: list[dict[str, str]]
    jobs, written = [], []
    with tempfile.TemporaryDirectory(prefix="kegon-vdb-") as tmp:
        for fs in run.field_sets():
            for key, var in fs.volumes.items():
                for i in frames:
                    npz = Path(tmp) / f"{len(jobs)}.npz"
                    np.savez(
                        npz,
                        density=np.asarray(var[i], np.float32),
                        __lo__=np.asarray(fs.grid.lo),
                        __spacing__=np.asarray(fs.grid.spacing),
                    )
                    path = out / f"{key.replace('.', '-')}_{i:04d}.vdb"
                    jobs.append({"npz": str(npz), "out": str(path)})
                    written.append(path)
        if not jobs:
            raise ScenarioError(
                f"--format vdb: {run.run_dir} records no volume field (a grid-field port with "
                f"view: volume, e.g. cloud.cloud_density)"
            )
        _write_vdb_jobs(jobs, Path(tmp), vdb_python)
    return written


def _write_vdb_jobs(jobs: list[dict], tmp: Path, vdb_python: str | None) -> None:
    from . import vdb_writer

    python = vdb_python or os.environ.get(VDB_PYTHON_ENV)
    if not python:
        try:
            vdb_writer.bindings()
        except ImportError:
            raise ScenarioError(
                "--format vdb: this Python has no OpenVDB bindings (openvdb or pyopenvdb), and PyPI has no "
                "maintained wheel of them. Name a Python that has them with --vdb-python PATH (or "
                f"{VDB_PYTHON_ENV}): on Debian or Ubuntu `apt-get install python3-openvdb` and use "
                "/usr/bin/python3; with conda, `conda install -c conda-forge openvdb`; Blender's bundled Python "
                "has them too. Or export --format vtk and load the .vti in ParaView"
            ) from None
        vdb_writer.run_jobs(jobs)
        return
    manifest = tmp / "jobs.json"
    manifest.write_text(json.dumps(jobs))
    try:
        done = subprocess.run([python, vdb_writer.__file__, str(manifest)], capture_output=True, text=True)
    except OSError as exc:
        raise ScenarioError(f"--vdb-python: cannot run {python!r}: {exc}") from None
    if done.returncode != 0:
        last = ((done.stderr or done.stdout).strip().splitlines() or ["no message"])[-1]
        raise ScenarioError(f"--vdb-python {python}: writing the .vdb files failed: {last}")


WRITERS = {"vtk": export_vtk, "ply": export_ply, "obj": export_obj, "netcdf-flat": export_netcdf_flat}


def parse_formats(values: list[str]) -> list[str]:
    formats = [f.strip() for v in values for f in v.split(",") if f.strip()]
    bad = [f for f in formats if f not in FORMATS]
    if bad or not formats:
        raise ScenarioError(
            f"--format: {', '.join(bad) or 'none given'} is not an export format; allowed: {', '.join(FORMATS)}"
        )
    return list(dict.fromkeys(formats))


def export(
    run_dir: str | Path,
    formats: Sequence[str] | str,
    frames: str | None = None,
    out: str | Path | None = None,
    vdb_python: str | None = None,
) -> dict[str, list[Path]]:
    """Export a run directory; returns the files written per format."""
    formats = parse_formats([formats] if isinstance(formats, str) else list(formats))
    out_root = Path(out) if out is not None else Path(run_dir) / "export"
    written = {}
    with RunOutput(run_dir) as run:
        picked = select_frames(frames, len(run.times))
        for fmt in formats:
            target = out_root / fmt
            target.mkdir(parents=True, exist_ok=True)
            if fmt == "vdb":
                written[fmt] = export_vdb(run, picked, target, vdb_python)
            else:
                written[fmt] = WRITERS[fmt](run, picked, target)
    return written


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="kegon export", description=first_paragraph(__doc__))
    ap.add_argument("run_dir", help="a run directory")
    ap.add_argument(
        "--format",
        dest="formats",
        action="append",
        required=True,
        metavar="FORMAT",
        help=f"{'|'.join(FORMATS)} (repeatable, or comma-separated)",
    )
    ap.add_argument("--frames", default=None, help="all (default), last, or indices and ranges: 0,10:20,-1")
    ap.add_argument("--out", default=None, help="output folder (default: RUN_DIR/export); one subfolder per format")
    ap.add_argument(
        "--vdb-python",
        default=None,
        metavar="PATH",
        help=f"a Python with OpenVDB's bindings for --format vdb (default: ${VDB_PYTHON_ENV}, else this one)",
    )
    a = ap.parse_args(argv)
    for fmt, paths in export(a.run_dir, a.formats, a.frames, a.out, a.vdb_python).items():
        folder = paths[0].parent if paths else "-"
        print(f"{fmt}: {len(paths)} files in {folder}")
    return 0
