"""Tiny analytic solids satisfying core.SolidGeometry, for the stream's tests and benchmark only.

The real terrain is another component; these stand-ins let the stream be tested alone.
``WallAndFloor``: a floor (solid below z = 0) and a wall block behind the fall (solid for x < 0 up to
z = height), lip at (0, 0, height), flow towards +x. ``BoxCavity``: water inside an open-top box
[0, size] (solid everywhere outside it, sides and floor), for resting columns.
"""

from __future__ import annotations

import numpy as np

from kegon.framework.core import Grid


def box_sdf(p: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Signed distance to an axis-aligned box, negative inside it."""
    c = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo)
    q = np.abs(p - c) - half
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    inside = np.minimum(q.max(axis=1), 0.0)
    return outside + inside


def box_mesh(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (8, 3), triangles (12, 3)) of the axis-aligned box lo..hi, outward-facing."""
    v = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    t = [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1]]
    t += [[2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]
    return v, np.array(t)


class AnalyticSolid:
    """A solid given by its signed distance ``_sdf`` (subclasses): normals by central differences, the
    distance on grids, occupancy, the domain box as its mesh."""

    lo: np.ndarray
    hi: np.ndarray

    def _sdf(self, p: np.ndarray) -> np.ndarray:  # pragma: no cover - overridden
        raise NotImplementedError

    def signed_distance(self, points):
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        d = self._sdf(p)
        eps = 1e-5
        grad = np.empty_like(p)
        for a in range(3):
            e = np.zeros(3)
            e[a] = eps
            grad[:, a] = (self._sdf(p + e) - self._sdf(p - e)) / (2 * eps)
        norm = np.linalg.norm(grad, axis=1, keepdims=True)
        normal = grad / np.where(norm > 0, norm, 1.0)
        return d, normal

    def sdf_on(self, grid: Grid):
        x, y, z = (grid.centers(a) for a in range(3))
        pts = np.stack(np.meshgrid(x, y, z, indexing="ij"), axis=-1).reshape(-1, 3)
        return self._sdf(pts).reshape(grid.shape)

    def occupancy(self, grid: Grid):
        return self.sdf_on(grid) < 0

    def mesh(self):
        return box_mesh(self.lo, self.hi)


class WallAndFloor(AnalyticSolid):
    """Floor z < 0 and a wall x < 0 up to ``height``; domain [-depth, length] x [-w/2, w/2] x [floor, top]."""

    def __init__(self, height=20.0, length=40.0, width=20.0, depth=5.0, pool_level=1.0, floor=-10.0, top=None):
        self.height = float(height)
        self.lo = np.array([-depth, -width / 2, floor], float)
        self.hi = np.array([length, width / 2, top if top is not None else height + 10.0], float)
        self.lip = np.array([0.0, 0.0, self.height])
        self.pool_level = float(pool_level)
        self.floor_level, self.wall_face_x, self.rock = 0.0, 0.0, None  # the landmarks of SolidGeometry
        self._wall_lo = np.array([-depth - 10.0, -width, -10.0 + floor])
        self._wall_hi = np.array([0.0, width, self.height])

    def _sdf(self, p):
        d_floor = p[:, 2]
        d_wall = box_sdf(p, self._wall_lo, self._wall_hi)
        return np.minimum(d_floor, d_wall)


class BoxCavity(AnalyticSolid):
    """Solid everywhere outside the box [0, size] (open far above): a tank for resting columns."""

    def __init__(self, size=(1.0, 1.0, 2.0), pool_level=-1.0, margin=0.5):
        self.size = np.asarray(size, float)
        self.lo = np.array([-margin, -margin, -margin])
        self.hi = self.size + np.array([margin, margin, margin])
        self.lip = np.array([0.0, 0.5 * self.size[1], self.size[2]])
        self.pool_level = float(pool_level)
        self.floor_level, self.wall_face_x, self.rock = 0.0, 0.0, None  # the tank's floor and its wall at x = 0
        self._cav_hi = self.size + np.array([0.0, 0.0, 100.0 * self.size[2]])

    def _sdf(self, p):
        return -box_sdf(p, np.zeros(3), self._cav_hi)

    def signed_distance(self, points):
        """The distance and its gradient in closed form (the generic central differences evaluate the
        distance 7 times: the stream bench's resting block spent more time here than in its SPH)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        centre = 0.5 * self._cav_hi
        side = np.where(p >= centre, 1.0, -1.0)  # the half of the box a point is in, per axis
        q = np.abs(p - centre) - centre  # < 0 inside the cavity along that axis
        out = np.maximum(q, 0.0)
        gap = np.sqrt((out * out).sum(axis=1))  # > 0: in the solid, that far from the cavity
        rows = np.arange(len(p))
        nearest = q.argmax(axis=1)  # inside: the axis of the nearest wall
        d = np.where(gap > 0.0, -gap, -q[rows, nearest])
        normal = np.zeros_like(p)  # the gradient of d, towards the cavity's inside
        normal[rows, nearest] = -side[rows, nearest]
        solid = gap > 0.0
        normal[solid] = -(out[solid] * side[solid]) / gap[solid, None]
        return d, normal
