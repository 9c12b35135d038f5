"""VTK XML files through the ``vtk`` package: image data (.vti), poly data (.vtp), and .pvd time series.

- Grid fields become *point data* of a ``vtkImageData`` whose points are the cell centres (origin the
  first centre, spacing the cell size): Contour, Volume, Slice and Glyph work on them in ParaView
  without a Cell Data to Point Data step. Vectors are 3-component arrays.
- Particles become ``vtkPolyData`` points with one vertex cell each (so every representation draws
  them), their other arrays as point data. The terrain becomes a triangulated ``vtkPolyData``.
- Files are binary, zlib-compressed, in VTK's appended-data layout.
- A ``.pvd`` is VTK's collection index (``<DataSet timestep=... part=... file=...>``). The ``vtk``
  package has readers for it only through ParaView and pyvista, and no writer, so it is written here
  with ElementTree: it holds nothing but that index.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray
from vtkmodules.vtkCommonCore import vtkPoints
from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkImageData, vtkPolyData
from vtkmodules.vtkIOXML import vtkXMLImageDataWriter, vtkXMLPolyDataWriter

from .core import Grid


def _vtk_array(name: str, values: np.ndarray):
    values = np.ascontiguousarray(values)
    if values.dtype.kind == "b":
        values = values.astype(np.uint8)
    arr = numpy_to_vtk(values, deep=True)
    arr.SetName(name)
    return arr


def image_data(grid: Grid, arrays: dict[str, np.ndarray]):
    """A vtkImageData on the cell centres of ``grid``; ``arrays`` are (nx, ny, nz) or (nx, ny, nz, k)."""
    img = vtkImageData()
    img.SetDimensions(*grid.shape)
    img.SetSpacing(*grid.spacing)
    img.SetOrigin(*(lo + h / 2 for lo, h in zip(grid.lo, grid.spacing)))
    n = int(np.prod(grid.shape))
    for name, values in arrays.items():
        values = np.asarray(values)
        k = values.shape[3] if values.ndim == 4 else 1
        # VTK's point index runs x fastest: i + nx (j + ny k)
        flat = values.transpose(2, 1, 0, 3).reshape(n, k) if values.ndim == 4 else values.ravel(order="F")
        img.GetPointData().AddArray(_vtk_array(name, flat))
    return img


def _cells(connectivity: np.ndarray, per_cell: int):
    cells = vtkCellArray()
    offsets = (
        np.arange(0, len(connectivity) + 1, per_cell, dtype=np.int64) if len(connectivity) else np.zeros(1, np.int64)
    )
    cells.SetData(
        numpy_to_vtkIdTypeArray(offsets, deep=True),
        numpy_to_vtkIdTypeArray(np.ascontiguousarray(connectivity, np.int64), deep=True),
    )
    return cells


def point_cloud(positions: np.ndarray, arrays: dict[str, np.ndarray]):
    """vtkPolyData of ``positions`` (n, 3) [m], a vertex per point, ``arrays`` (n,) or (n, k) as point data."""
    poly = vtkPolyData()
    points = vtkPoints()
    points.SetData(_vtk_array("position", np.asarray(positions, np.float32).reshape(-1, 3)))
    poly.SetPoints(points)
    poly.SetVerts(_cells(np.arange(len(positions), dtype=np.int64), 1))
    for name, values in arrays.items():
        poly.GetPointData().AddArray(_vtk_array(name, values))
    return poly


def triangle_mesh(vertices: np.ndarray, triangles: np.ndarray):
    """vtkPolyData of a triangle mesh."""
    poly = vtkPolyData()
    points = vtkPoints()
    points.SetData(_vtk_array("position", np.asarray(vertices, np.float64)))
    poly.SetPoints(points)
    poly.SetPolys(_cells(np.asarray(triangles, np.int64).ravel(), 3))
    return poly


def write(data, path: Path) -> Path:
    """Write vtkImageData (.vti) or vtkPolyData (.vtp), binary and zlib-compressed."""
    writer = vtkXMLImageDataWriter() if isinstance(data, vtkImageData) else vtkXMLPolyDataWriter()
    writer.SetFileName(str(path))
    writer.SetInputData(data)
    writer.SetDataModeToAppended()
    writer.EncodeAppendedDataOff()
    writer.SetCompressorTypeToZLib()
    if not writer.Write():
        raise OSError(f"VTK could not write {path}")
    return Path(path)


def write_pvd(path: Path, entries: list[tuple[float, int, str]]) -> Path:
    """A .pvd collection: ``entries`` of (time [s], part, file relative to the .pvd's folder)."""
    root = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
    coll = ET.SubElement(root, "Collection")
    for t, part, file in entries:
        ET.SubElement(coll, "DataSet", timestep=repr(float(t)), group="", part=str(part), file=file)
    ET.indent(root)
    ET.ElementTree(root).write(path, xml_declaration=True, encoding="utf-8")
    return Path(path)
