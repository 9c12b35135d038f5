"""Write OpenVDB (.vdb) fog volumes from numpy arrays with OpenVDB's own Python bindings.

This module imports nothing of kegon, only numpy and the bindings (``openvdb``, or ``pyopenvdb`` as
OpenVDB 10 and older, Debian's python3-openvdb and Blender's bundled Python name them), so that it
also runs as a script under another interpreter that has them::

    python vdb_writer.py JOBS.json

``JOBS.json`` is a list of ``{"npz": ..., "out": ...}``; each ``.npz`` holds the grids to write, by
name, as (nx, ny, nz) arrays indexed (x, y, z), and ``__lo__`` and ``__spacing__``: the corner of the
first cell and the cell size [m]. Voxel (i, j, k) is centred at ``lo + (i + 1/2, j + 1/2, k + 1/2) *
spacing`` in world space (metres, z up), which is where kegon's cell centres are.
"""

from __future__ import annotations

import json
import sys

import numpy as np


def bindings():
    """OpenVDB's Python module, under either of its names; ImportError when this Python has neither."""
    try:
        import openvdb as vdb
    except ImportError:
        import pyopenvdb as vdb
    return vdb


def write_vdb(path: str, grids: dict[str, np.ndarray], lo, spacing, vdb=None) -> None:
    """One .vdb file holding each array of ``grids`` as a float fog volume named by its key."""
    vdb = vdb or bindings()
    sx, sy, sz = (float(h) for h in spacing)
    centre = [float(a) + h / 2 for a, h in zip(lo, (sx, sy, sz))]
    matrix = [[sx, 0.0, 0.0, 0.0], [0.0, sy, 0.0, 0.0], [0.0, 0.0, sz, 0.0], [*centre, 1.0]]
    out = []
    for name, values in grids.items():
        grid = vdb.FloatGrid()
        grid.copyFromArray(np.ascontiguousarray(values, dtype=np.float32))
        grid.name = name
        grid.transform = vdb.createLinearTransform(matrix)
        grid.gridClass = vdb.GridClass.FOG_VOLUME
        out.append(grid)
    vdb.write(str(path), grids=out)


def run_jobs(jobs: list[dict]) -> None:
    vdb = bindings()
    for job in jobs:
        with np.load(job["npz"]) as data:
            grids = {k: data[k] for k in data.files if not k.startswith("__")}
            write_vdb(job["out"], grids, data["__lo__"], data["__spacing__"], vdb)


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: python vdb_writer.py JOBS.json", file=sys.stderr)
        return 2
    try:
        bindings()
    except ImportError:
        print(f"{sys.executable}: no OpenVDB Python bindings (module openvdb or pyopenvdb)", file=sys.stderr)
        return 3
    with open(argv[0]) as f:
        run_jobs(json.load(f))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
