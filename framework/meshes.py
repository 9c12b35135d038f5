"""The terrain's surface in the run directory: ``<component>.ply`` for every recorded solid geometry.

Written once when a run starts, as binary PLY (plyfile): vertices ``x, y, z`` [m] (float32) and
triangles as ``vertex_indices`` lists. ParaView, Blender, Houdini and MeshLab open it as it is;
``kegon export`` converts it to OBJ and VTK poly data, and nothing needs to rebuild the terrain
from the scenario.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from plyfile import PlyData, PlyElement

from .core import DataKind
from .scheduler import Observer, Simulation


def write_ply_mesh(path: Path, vertices: np.ndarray, triangles: np.ndarray, comment: str = "") -> Path:
    """A binary little-endian PLY of a triangle mesh (metres)."""
    vertices = np.asarray(vertices, float)
    triangles = np.asarray(triangles, np.int64)
    vert = np.empty(len(vertices), dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")])
    for i, axis in enumerate("xyz"):
        vert[axis] = vertices[:, i]
    face = np.empty(len(triangles), dtype=[("vertex_indices", "i4", (3,))])
    face["vertex_indices"] = triangles
    ply = PlyData(
        [PlyElement.describe(vert, "vertex"), PlyElement.describe(face, "face")],
        text=False,
        byte_order="<",
        comments=[comment] if comment else [],
    )
    tmp = Path(path).with_suffix(".ply.tmp")
    ply.write(str(tmp))
    tmp.replace(path)
    return Path(path)


def read_ply_mesh(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (n, 3) float64 [m], triangles (m, 3) int64) of a PLY triangle mesh."""
    ply = PlyData.read(str(path))
    vert = ply["vertex"]
    vertices = np.column_stack([np.asarray(vert[a], float) for a in "xyz"])
    faces = (
        np.asarray(np.vstack(ply["face"]["vertex_indices"]), np.int64)
        if ply["face"].count
        else np.zeros((0, 3), np.int64)
    )
    return vertices, faces


def solid_meshes(run_dir: Path) -> list[Path]:
    """The terrain meshes a run directory holds."""
    return sorted(Path(run_dir).glob("*.ply"))


class MeshWriter(Observer):
    """At the start of a run: the mesh of every geometry output that offers one, as ``<component>.ply``."""

    def __init__(self, run_dir: Path, record: list[str]):
        self.run_dir = Path(run_dir)
        self.record = record

    def start(self, sim: Simulation) -> None:
        from .output import selected

        for name in sim.plan.setup_order:
            meshes = [
                p
                for p in sim.plan.nodes[name].outputs
                if p.kind is DataKind.GEOMETRY
                and hasattr(sim.published.get(name, {}).get(p.name), "mesh")
                and selected(self.record, name, p.name)
            ]
            for port in meshes:
                path = self.run_dir / (f"{name}.ply" if len(meshes) == 1 else f"{name}-{port.name}.ply")
                if not path.exists():  # a resumed run keeps the mesh it started with
                    vertices, triangles = sim.published[name][port.name].mesh()
                    write_ply_mesh(path, vertices, triangles, comment=f"kegon {name}.{port.name}, metres, z up")
