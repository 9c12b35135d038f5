"""kegon's netCDF layout (CF-1.8): what the writer creates and what the readers rely on.

- **Time** is one unlimited ``time`` dimension with its coordinate variable at the root group, shared
  by every group (netCDF-4 groups see their parents' dimensions). Its units are
  ``seconds since 1970-01-01 00:00:00`` (:data:`TIME_UNITS`): the values are the simulated seconds of
  the scenario clock (``time.start`` .. ``time.end``, 0 by default at the scenario's start), and the date
  is nominal, not the wall-clock time of the run (that is in ``provenance.json`` and ``history``).
  CF tools need a reference date; a fixed one keeps runs, resumed runs and sweep variants comparable.
- **Grid fields** of a component sit in its group on dims ``(time, x, y, z[, xyz])``, with the cell
  centres as coordinate variables ``x``, ``y``, ``z`` [m] (``z`` has ``positive: up``).
- **Labelled dimensions**: a vector dimension ``xyz`` and any dimension a port labels (``face``) get a
  CF label variable ``<dim>_label`` (char), named in the data variable's ``coordinates``.
- **Particles**: one group per particle set, a CF contiguous ragged array: ``particle_count(time)``
  with ``sample_dimension = "particle"`` and ``particle_offset(time)``, the index of each frame's first
  particle, so frame ``i`` is ``particle_offset[i] : particle_offset[i] + particle_count[i]``.
- **Types**: CF-1.8 allows byte, short, int, float and double. Integer ports wider than 32 bits
  (particle ids) are written as int32; a value beyond 2^31 - 1 stops the run with a SimulationError
  naming the port, as does a particle file whose offsets would pass 2^31 - 1 particles in all. The port's
  own dtype is kept in ``kegon_dtype`` so that a replay publishes what the component declared.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from importlib.metadata import PackageNotFoundError, version
from typing import Any, cast

import netCDF4
import numpy as np

from .core import Display, Grid, Port, SimulationError

CONVENTIONS = "CF-1.8"
EPOCH = "1970-01-01 00:00:00"
TIME_UNITS = f"seconds since {EPOCH}"
TIME_COMMENT = (
    "simulated seconds on the scenario clock (time.start is the scenario's start); the reference "
    "date is nominal, not the wall-clock time of the run"
)
REFERENCES = "Mukai, Hizono and Chang, Waterfall Simulation with Spray Cloud in different Environments"
INT32_MAX = int(np.iinfo(np.int32).max)


def kegon_version() -> str:
    try:
        return version("kegon")
    except PackageNotFoundError:
        return "unknown"


def init_root(ds: netCDF4.Dataset, title: str, history: str) -> None:
    """Global attributes and the shared ``time`` axis of a new file."""
    ds.Conventions = CONVENTIONS
    ds.title = title
    ds.source = f"kegon {kegon_version()}"
    ds.history = history
    ds.references = REFERENCES
    ds.frames_written = np.int32(0)
    ds.createDimension("time", None)
    t = ds.createVariable("time", "f8", ("time",))
    t.units = TIME_UNITS
    t.calendar = "standard"
    t.standard_name = "time"
    t.long_name = "simulated time"
    t.axis = "T"
    t.comment = TIME_COMMENT


def group(ds: netCDF4.Dataset, path: str):
    """The group at ``path`` ("stream/water"), created with its parents where missing."""
    grp = ds
    for part in path.split("/"):
        grp = grp.groups[part] if part in grp.groups else grp.createGroup(part)
    return grp


def walk(grp, prefix: str = ""):
    """(path, group) of every group below ``grp``, depth first."""
    for name, sub in grp.groups.items():
        path = f"{prefix}/{name}" if prefix else name
        yield path, sub
        yield from walk(sub, path)


def time_variable(grp):
    """The ``time`` coordinate a group's frames use: its own (files before the root axis), else the root's."""
    while grp is not None:
        if "time" in grp.variables:
            return grp["time"]
        grp = grp.parent
    raise KeyError("time")


def times(grp) -> np.ndarray:
    return np.asarray(time_variable(grp)[:], float)


def grid_of(grp) -> Grid:
    """The cell-centred Grid of a group from its ``x``, ``y``, ``z`` coordinate variables."""
    x, y, z = (np.asarray(grp[d][:], float) for d in ("x", "y", "z"))
    spacing = cast(tuple[float, float, float], tuple(float(c[1] - c[0]) if len(c) > 1 else 1.0 for c in (x, y, z)))
    lo = cast(tuple[float, float, float], tuple(float(c[0] - h / 2) for c, h in zip((x, y, z), spacing)))
    return Grid((len(x), len(y), len(z)), lo, spacing)


# -- types ---------------------------------------------------------------------------------------------


def file_dtype(dtype) -> np.dtype:
    """The CF-1.8 netCDF type a port's dtype is written as (no unsigned, no 64-bit integers)."""
    dt = np.dtype(dtype)
    if dt.kind == "b":
        return np.dtype("i1")
    if dt.kind == "u":
        return np.dtype("i2") if dt.itemsize == 1 else np.dtype("i4")
    if dt.kind == "i" and dt.itemsize > 4:
        return np.dtype("i4")
    return dt


def to_file(value: np.ndarray, dtype: np.dtype, label: str) -> np.ndarray:
    """``value`` in the file's type; an integer that does not fit is a SimulationError naming ``label``."""
    value = np.asarray(value)
    if value.dtype == dtype:
        return value
    if dtype.kind == "i" and value.size and value.dtype.kind in "iub":
        info = np.iinfo(dtype)
        lo, hi = int(value.min()), int(value.max())
        if lo < info.min or hi > info.max:
            raise SimulationError(
                f"{label}: value {hi if hi > info.max else lo} does not fit the file's {dtype} "
                f"(CF-1.8 has no 64-bit integers; range {info.min}..{info.max})"
            )
    return value.astype(dtype)


# -- coordinates, labels, attributes -------------------------------------------------------------------


def grid_axis(grp, dim: str, values: np.ndarray) -> None:
    c = grp.createVariable(dim, "f8", (dim,))
    c.units = "m"
    c.long_name = f"{dim} of cell centres"
    c.axis = dim.upper()
    if dim == "z":
        c.positive = "up"
    c[:] = values


def label_variable(grp, dim: str, labels) -> str:
    """A CF label variable ``<dim>_label(dim, <dim>_strlen)`` naming the entries of ``dim``."""
    name = f"{dim}_label"
    if name not in grp.variables:
        labels = [str(s) for s in labels]
        strlen = f"{dim}_strlen"
        grp.createDimension(strlen, max(len(s) for s in labels))
        var = grp.createVariable(name, "S1", (dim, strlen))
        var.long_name = f"name of each {dim} entry"
        var._Encoding = "ascii"  # netCDF4 and xarray read the rows as strings
        var[:] = np.array(labels, dtype=f"S{len(grp.dimensions[strlen])}")
    return name


def read_labels(var) -> list[str]:
    """The strings of a label variable, whether or not the reader joined its characters already."""
    values = np.asarray(var[:])
    if values.dtype.kind == "S" and values.ndim == 2:
        values = netCDF4.chartostring(values)
    return [v.decode() if isinstance(v, bytes) else str(v) for v in values.tolist()]


def _labels_of(port: Port, dim: str, last: bool):
    if last and port.labels:
        return port.labels
    return ("x", "y", "z") if dim == "xyz" else None


def define_dims(
    grp, port: Port, names: tuple[str, ...], shape: tuple[int, ...], grid: Grid | None
) -> tuple[tuple[str, ...], list[str]]:
    """The file dimensions ``names`` of a port value's (non-time, non-particle) axes of ``shape``, created
    where missing, and the names of their label variables. A name taken with another size becomes
    ``<dim>_<port>``; ``x``, ``y``, ``z`` get the grid's cell centres as coordinates."""
    dims, coords = [], []
    for axis, (dim, size) in enumerate(zip(names, shape)):
        if dim in grp.dimensions and len(grp.dimensions[dim]) != size:
            dim = f"{dim}_{port.name}"
        if dim not in grp.dimensions:
            grp.createDimension(dim, size)
            if dim in ("x", "y", "z"):
                centres = grid.centers("xyz".index(dim)) if grid is not None else np.arange(size, dtype=float)
                grid_axis(grp, dim, centres)
        labels = _labels_of(port, names[axis], axis == len(shape) - 1)
        if labels is not None and len(labels) == size:
            coords.append(label_variable(grp, dim, labels))
        dims.append(dim)
    return tuple(dims), coords


def set_attrs(var, port: Port, coordinates: Sequence[str] = ()) -> None:
    """CF attributes of a recorded port, and enough of the port to rebuild it (kegon.framework.replay)."""
    var.units = port.units
    var.long_name = port.long_name or port.description or port.name
    if port.standard_name:
        var.standard_name = port.standard_name
    for key, value in port.attrs.items():
        var.setncattr(key, np.asarray(value, var.dtype) if key in ("flag_values", "valid_range") else value)
    if coordinates:
        var.coordinates = " ".join(coordinates)
    var.kegon_kind = port.kind.value
    var.kegon_dims = " ".join(port.dims)
    if np.dtype(port.dtype) != var.dtype:
        var.kegon_dtype = np.dtype(port.dtype).name
    for attr in ("group", "view", "color_by"):
        if getattr(port, attr):
            var.setncattr(f"kegon_{attr}", getattr(port, attr))
    if port.display is not None:
        for key, value in dataclasses.asdict(port.display).items():
            if value is not None:
                var.setncattr(
                    f"kegon_display_{key}",
                    np.asarray(value, float if key != "log" else np.int8) if key != "label" else value,
                )


def display_of(var) -> Display | None:
    """The viewer metadata a recorded port declared (``kegon_display_*`` attributes), or None."""
    found = {a[len("kegon_display_") :]: var.getncattr(a) for a in var.ncattrs() if a.startswith("kegon_display_")}
    if not found:
        return None
    conv: dict[str, Callable[[Any], Any]] = {
        "label": str,
        "radius": float,
        "log": bool,
        "opacity": float,
        "color": lambda v: tuple(int(c) for c in np.ravel(v)),
        "value_range": lambda v: tuple(float(c) for c in np.ravel(v)),
    }
    return Display(**{k: conv[k](v) for k, v in found.items() if k in conv})


# -- particles -----------------------------------------------------------------------------------------


def particle_group(grp) -> None:
    """The ragged-array bookkeeping of a particle set's group."""
    if "particle" in grp.dimensions:
        return
    grp.createDimension("particle", None)
    cnt = grp.createVariable("particle_count", "i4", ("time",))
    cnt.sample_dimension = "particle"
    cnt.long_name = "number of particles in this frame"
    cnt.units = "1"
    off = grp.createVariable("particle_offset", "i4", ("time",))
    off.long_name = "index along the particle dimension of this frame's first particle"
    off.units = "1"
    off.comment = "frame i holds particles particle_offset[i] to particle_offset[i] + particle_count[i] - 1"


def frame_ranges(grp) -> tuple[np.ndarray, np.ndarray]:
    """(offsets, counts) of every frame of a particle group (int64; files without offsets are summed)."""
    counts = np.asarray(grp["particle_count"][:], np.int64)
    if "particle_offset" in grp.variables:
        offsets = np.asarray(grp["particle_offset"][:], np.int64)
    else:
        offsets = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    return offsets, counts


def port_dtype(var) -> np.dtype:
    """The dtype the recorded port declared (the file may hold it narrower)."""
    return np.dtype(getattr(var, "kegon_dtype", var.dtype))


# HDF5 keeps the chunks it wrote in a cache per variable, 64 MiB each by default: a paper-scale run
# grew by 45 MB a frame until the caches were full (15 grid fields: up to 1 GB). A frame is written
# once, so a field's chunk larger than this goes straight to the file; a particle variable keeps the
# one chunk that the next frame appends to.
FIELD_CACHE = 1 << 20


def bounded_cache(var) -> None:
    """Limit the HDF5 chunk cache of ``var``: one chunk for a variable along ``particle`` (the next
    frame appends to it), FIELD_CACHE bytes for the others."""
    size = chunk_bytes(var) if "particle" in var.dimensions else FIELD_CACHE
    var.set_var_chunk_cache(size=int(size), nelems=7, preemption=1.0)


def chunk_bytes(var) -> int:
    """The bytes of one chunk of ``var`` (FIELD_CACHE for a contiguous one)."""
    chunks = var.chunking()
    return FIELD_CACHE if chunks in (None, "contiguous") else int(np.prod(chunks)) * var.dtype.itemsize
