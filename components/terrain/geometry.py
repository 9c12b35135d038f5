"""The solid of the basin-rock terrain: extruded convex polygons, their signed distance and a mesh.

Side view (x to the right, z up; every piece spans the whole domain in y)::

      z
      |                              top, `width` wide
  lip +----+                     ___________________
      |wall|                    / slope_deg         |  vertical back face
      |    |     pool          /   rock             |
  pool|    |~~~~~~~~~~~~~~~~~~/                     |
 floor+----+-----------------+----------------------+-------  basin floor
      |_________________________________________________|  floor slab
      0   wall_thickness    toe_x                  back_x    domain_size[0]

For the signed distance every piece is extended beyond the domain on its open sides (the wall
backwards and down, the floor sideways and down, the rock down into the floor, all of them in ±y),
so that the domain faces are no faces of the solid: the terrain continues beyond the domain. The
union's distance is the minimum over the pieces (exact outside; inside a bound, see kernels.py).
The mesh shows the pieces clipped to the domain.
"""

from __future__ import annotations

import math

import numpy as np

from kegon.framework.core import Grid, Rock

from . import kernels


class Piece:
    """A convex polygon in (x, z), counter-clockwise, extruded over y in [y_lo, y_hi] [m]."""

    def __init__(self, name: str, polygon: list[tuple[float, float]], y_lo: float, y_hi: float):
        self.name = name
        self.polygon = np.asarray(polygon, dtype=np.float64)
        self.y_lo = float(y_lo)
        self.y_hi = float(y_hi)


def build_pieces(params) -> tuple[list[Piece], list[Piece]]:
    """(pieces for the distance, extended beyond the domain; the same clipped to the domain, for the mesh)."""
    lx, ly, lz = (float(v) for v in params.domain_size)
    pad = 2.0 * max(lx, ly, lz)
    floor = params.floor_height
    lip_z = floor + params.lip_height
    wall_x = params.wall_thickness
    rock = params.rock

    sdf: list[Piece] = []
    view: list[Piece] = []
    y0, y1 = -pad, ly + pad
    # the wall behind the fall: everything at x < wall_x up to the lip (the river bed continues at -x)
    sdf.append(Piece("wall", [(-pad, -pad), (wall_x, -pad), (wall_x, lip_z), (-pad, lip_z)], y0, y1))
    view.append(Piece("wall", [(0.0, 0.0), (wall_x, 0.0), (wall_x, lip_z), (0.0, lip_z)], 0.0, ly))
    # the basin floor: a slab under the whole domain, top at z = floor_height
    sdf.append(Piece("floor", [(-pad, -pad), (lx + pad, -pad), (lx + pad, floor), (-pad, floor)], y0, y1))
    if floor > 0.0:
        view.append(Piece("floor", [(0.0, 0.0), (lx, 0.0), (lx, floor), (0.0, floor)], 0.0, ly))
    # the rock: front face from the toe up at slope_deg, flat top `width` wide, vertical back face
    if rock.height > 0.0:
        toe, top = rock.toe_x, floor + rock.height
        front_top = toe + rock_run(rock)
        back = front_top + rock.width
        # extended down into the floor slab with a vertical drop under the toe (still convex)
        sdf.append(Piece("rock", [(toe, -pad), (back, -pad), (back, top), (front_top, top), (toe, floor)], y0, y1))
        view.append(Piece("rock", [(toe, floor), (back, floor), (back, top), (front_top, top)], 0.0, ly))
    return sdf, view


def rock_run(rock) -> float:
    """Horizontal extent [m] of the rock's sloped front face (0 for a vertical face)."""
    if rock.slope_deg >= 90.0:
        return 0.0
    return rock.height / math.tan(math.radians(rock.slope_deg))


def _pack(pieces: list[Piece]) -> tuple[np.ndarray, ...]:
    """(edges (n_edges, 7), first, count, y_lo, y_hi): the pieces as the kernels take them."""
    rows, first, count = [], [], []
    for piece in pieces:
        a = piece.polygon
        e = np.roll(a, -1, axis=0) - a
        length = np.hypot(e[:, 0], e[:, 1])
        if np.any(length <= 0.0):
            raise ValueError(f"terrain piece {piece.name!r} has a degenerate edge")
        # outward normal of a counter-clockwise polygon in (x, z): (e_z, -e_x) / |e|
        rows.append(
            np.column_stack([a[:, 0], a[:, 1], e[:, 0], e[:, 1], 1.0 / length**2, e[:, 1] / length, -e[:, 0] / length])
        )
        first.append(sum(count))
        count.append(len(a))
    return (
        np.ascontiguousarray(np.concatenate(rows)),
        np.array(first, dtype=np.int64),
        np.array(count, dtype=np.int64),
        np.array([p.y_lo for p in pieces]),
        np.array([p.y_hi for p in pieces]),
    )


class BasinRockSolid:
    """The terrain solid (a :class:`kegon.framework.core.SolidGeometry`).

    Attributes: ``lo``, ``hi`` (3,) domain corners [m]; ``lip`` (3,) centre of the lip edge [m];
    ``pool_level`` z of the pool surface [m]; ``floor_level`` z of the basin floor [m];
    ``wall_face_x`` x of the wall face the water falls along [m]; ``lip_span`` (y_min, y_max) of the lip
    edge [m]; ``basin_x`` (x_min, x_max) of the basin between the wall and the rock's toe [m];
    ``rock`` the rock's landmarks (a :class:`kegon.framework.core.Rock`; None when there is no rock) and
    ``rock_volume`` [m3].
    Distances are float64 [m], negative inside the solid; normals are unit vectors out of the solid.
    """

    def __init__(self, params):
        lx, ly, lz = (float(v) for v in params.domain_size)
        self.lo = _frozen(np.zeros(3))
        self.hi = _frozen(np.array([lx, ly, lz]))
        self.floor_level = float(params.floor_height)
        self.pool_level = float(params.floor_height + params.pool_depth)
        self.wall_face_x = float(params.wall_thickness)
        self.lip = _frozen(np.array([params.wall_thickness, 0.5 * ly, params.floor_height + params.lip_height]))
        self.lip_span = (0.0, ly)  # the lip edge runs along y over the whole domain
        rock = params.rock
        self.rock: Rock | None = None
        self.rock_volume = 0.0
        if rock.height > 0.0:
            run = rock_run(rock)
            self.rock = Rock(
                toe_x=rock.toe_x,
                crest_x=rock.toe_x + run,
                back_x=rock.toe_x + run + rock.width,
                top_z=self.floor_level + rock.height,
                slope_deg=rock.slope_deg,
            )
            self.rock_volume = rock.height * (rock.width + 0.5 * run) * ly
        # the basin: the pool between the wall face and the rock's toe (or the domain end)
        self.basin_x = (self.wall_face_x, float(rock.toe_x) if rock.height > 0.0 else lx)
        sdf_pieces, self._view_pieces = build_pieces(params)
        self._pieces = _pack(sdf_pieces)

    # -- SolidGeometry ----------------------------------------------------------------------------
    def signed_distance(
        self, points: np.ndarray, out: tuple[np.ndarray, np.ndarray] | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """(n, 3) points [m] -> signed distances (n,) [m] and outward unit normals (n, 3), float64.

        ``out`` optionally gives preallocated float64 arrays (n,) and (n, 3) to fill (no allocation
        per call, for callers that query every substep).
        """
        pts = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        if out is None:
            dist, normal = np.empty(pts.shape[0]), np.empty((pts.shape[0], 3))
        else:
            dist, normal = out
            if (
                dist.shape != (pts.shape[0],)
                or normal.shape != (pts.shape[0], 3)
                or dist.dtype != np.float64
                or normal.dtype != np.float64
            ):
                raise ValueError(
                    f"signed_distance: out arrays must be float64 of shapes ({pts.shape[0]},) "
                    f"and ({pts.shape[0]}, 3), got {dist.shape} {dist.dtype}, "
                    f"{normal.shape} {normal.dtype}"
                )
        kernels.signed_distance_points(pts.shape[0], pts, *self._pieces, dist, normal)
        return dist, normal

    def compile(self) -> None:
        """Compile (or load from numba's cache) the point query: one build, for one thread or several."""
        pts, dist, normal = np.zeros((1, 3)), np.empty(1), np.empty((1, 3))
        kernels.signed_distance_points(0, pts, *self._pieces, dist, normal)

    def sdf_on(self, grid: Grid) -> np.ndarray:
        """Signed distance [m] at the cell centres of ``grid``, float64 (nx, ny, nz)."""
        out = np.empty(tuple(grid.shape))
        lo, spacing = np.asarray(grid.lo, float), np.asarray(grid.spacing, float)
        kernels.signed_distance_grid(out.size, lo, spacing, *self._pieces, out)
        return out

    def occupancy(self, grid: Grid) -> np.ndarray:
        """bool (nx, ny, nz): True where the cell centre lies inside the solid (distance < 0)."""
        return self.sdf_on(grid) < 0.0

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """(vertices (nv, 3) [m], triangles (nt, 3) int64) of the pieces clipped to the domain,
        wound counter-clockwise seen from outside (right-hand normals point out of the solid)."""
        vertices, triangles = [], []
        offset = 0
        for piece in self._view_pieces:
            poly = piece.polygon
            m = len(poly)
            front = np.column_stack([poly[:, 0], np.full(m, piece.y_lo), poly[:, 1]])
            back = np.column_stack([poly[:, 0], np.full(m, piece.y_hi), poly[:, 1]])
            vertices += [front, back]
            f = offset + np.arange(m)  # y = y_lo cap, faces -y: the polygon's own order
            b = offset + m + np.arange(m)  # y = y_hi cap, faces +y: reversed
            for i in range(1, m - 1):
                triangles.append((f[0], f[i], f[i + 1]))
                triangles.append((b[0], b[i + 1], b[i]))
            for i in range(m):  # side quads, one per polygon edge
                j = (i + 1) % m
                triangles.append((f[i], b[j], f[j]))
                triangles.append((f[i], b[i], b[j]))
            offset += 2 * m
        return np.concatenate(vertices), np.asarray(triangles, dtype=np.int64)

    def __setstate__(self, state) -> None:  # unpickled arrays come back writeable: freeze them again
        self.__dict__.update(state)
        for name in ("lo", "hi", "lip"):
            _frozen(getattr(self, name))

    def __repr__(self) -> str:
        return (
            f"BasinRockSolid(lo={self.lo.tolist()}, hi={self.hi.tolist()}, lip={self.lip.tolist()}, "
            f"pool_level={self.pool_level}, rock={self.rock})"
        )


def _frozen(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array
