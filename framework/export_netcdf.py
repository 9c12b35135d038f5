"""Flat netCDF files from the groups of a run's netCDF: for VTK's CF reader (ParaView) and CF checkers.

VTK's netCDF CF reader, the one ParaView uses, reads no arrays from netCDF-4 groups, and the IOOS
compliance checker cannot check a file whose groups share dimension names; both read a flat file.
:func:`flatten_group` writes one group, with the root's global attributes and shared ``time``, into a
file of its own. ``for_vtk`` makes it what VTK's reader maps onto image data: grid fields in CF's
recommended order ``(time, z, y, x)`` (VTK reads the last dimension as its X axis) and vector fields
split into one variable per component (``air_velocity_x``, ...), since the reader takes at most three
spatial dimensions. Particle sets stay CF contiguous ragged arrays (VTK's CF reader does not make points
of them; use the VTK poly data export for ParaView).
"""

from __future__ import annotations

from pathlib import Path

import netCDF4
import numpy as np

from . import cfnetcdf as cfnc

GRID = ("x", "y", "z")


def flatten_group(
    src: netCDF4.Dataset, path: str, dst_path: Path, frames: list[int] | None = None, for_vtk: bool = False
) -> Path:
    """Write group ``path`` of ``src`` (with the root's time) into the flat file ``dst_path``.

    ``frames``: the frame indices to keep (default all written frames)."""
    grp = src[path] if path else src
    n_written = int(getattr(src, "frames_written", len(src.dimensions["time"])))
    frames = list(range(n_written)) if frames is None else list(frames)
    with netCDF4.Dataset(dst_path, "w", format="NETCDF4") as dst:
        dst.setncatts({k: src.getncattr(k) for k in src.ncattrs()})
        dst.title = f"{src.getncattr('title')} ({path})" if "title" in src.ncattrs() else path
        dst.kegon_group = path
        dst.frames_written = np.int32(len(frames))
        dst.createDimension("time", None)
        _copy_var(cfnc.time_variable(grp), dst, "time", ("time",), cfnc.times(grp)[frames])
        selection = _particle_selection(grp, frames)
        for name, dim in grp.dimensions.items():
            if name != "time" and not (for_vtk and name.endswith("_strlen")):
                size = len(selection) if name == "particle" else len(dim)
                dst.createDimension(name, None if dim.isunlimited() else size)
        for name, var in grp.variables.items():
            if name != "time":
                _flat_variable(var, dst, frames, selection, for_vtk)
    return dst_path


def _particle_selection(grp, frames: list[int]) -> np.ndarray:
    """Indices along ``particle`` of the kept frames (empty for a group without particles)."""
    if "particle_count" not in grp.variables:
        return np.zeros(0, np.int64)
    offsets, counts = cfnc.frame_ranges(grp)
    parts = [np.arange(offsets[i], offsets[i] + counts[i]) for i in frames]
    return np.concatenate(parts).astype(np.int64) if parts else np.zeros(0, np.int64)


def _flat_variable(var, dst, frames: list[int], selection: np.ndarray, for_vtk: bool) -> None:
    var.set_auto_chartostring(False)
    var.set_auto_mask(False)
    dims = var.dimensions
    if var.name == "particle_count":
        counts = np.asarray(var[:], np.int64)[frames]
        _copy_var(var, dst, var.name, dims, counts.astype(np.int32))
        return
    if var.name == "particle_offset":
        counts = np.asarray(var.group()["particle_count"][:], np.int64)[frames]
        offsets = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int32)
        _copy_var(var, dst, var.name, dims, offsets)
        return
    if dims[:1] == ("time",):
        data = np.asarray(var[:])[frames]
    elif dims[:1] == ("particle",):
        data = np.asarray(var[:])[selection] if len(selection) else np.zeros((0, *var.shape[1:]), var.dtype)
    else:
        data = np.asarray(var[:])
    if for_vtk and var.dtype.kind == "S":
        return  # label variables: VTK's reader takes them for data on other dimensions
    if for_vtk and var.name in ("x", "y"):
        # VTK's CF reader takes axis X and Y for longitude and latitude and would wrap the box onto a sphere
        _copy_var(var, dst, var.name, dims, data, skip=("axis",))
        return
    lead = 1 if dims[:1] == ("time",) else 0
    if not for_vtk or dims[lead : lead + 3] != GRID:
        _copy_var(var, dst, var.name, dims, data, skip=("coordinates",) if for_vtk else ())
        return
    # (time,) x, y, z (, rest) -> (time,) z, y, x (, rest): VTK's X is the last dimension
    order = list(range(lead)) + [lead + 2, lead + 1, lead] + list(range(lead + 3, data.ndim))
    data = data.transpose(order)
    new_dims = dims[:lead] + ("z", "y", "x") + dims[lead + 3 :]
    if dims[lead + 3 :] and len(dims) == lead + 4 and data.shape[-1] == 3:
        for i, axis in enumerate("xyz"):
            out = _copy_var(var, dst, f"{var.name}_{axis}", new_dims[:-1], data[..., i], skip=("coordinates",))
            out.long_name = f"{getattr(var, 'long_name', var.name)} ({axis} component)"
        return
    _copy_var(var, dst, var.name, new_dims, data, skip=("coordinates",))


def _copy_var(var, dst, name: str, dims, data: np.ndarray, skip: tuple[str, ...] = ()):
    out = dst.createVariable(name, var.dtype, dims, zlib=True, complevel=1, shuffle=True)
    out.set_auto_chartostring(False)
    out.setncatts({k: var.getncattr(k) for k in var.ncattrs() if k not in skip and k != "_FillValue"})
    if data.size:
        out[:] = data
    return out


def flatten_file(path: Path, out_dir: Path, frames: list[int] | None = None, for_vtk: bool = False) -> list[Path]:
    """Every group of ``path`` that holds variables, as ``<stem>-<group>.nc`` files in ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    with netCDF4.Dataset(path) as src:
        for gpath, grp in cfnc.walk(src):
            if grp.variables:
                dst = out_dir / f"{Path(path).stem}-{gpath.replace('/', '-')}.nc"
                written.append(flatten_group(src, gpath, dst, frames, for_vtk))
    return written
