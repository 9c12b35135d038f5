"""Numba kernels of the basin-rock terrain: signed distance of a union of extruded convex polygons.

Every piece of the terrain is a convex polygon in the (x, z) plane, extruded along y over
[y_lo, y_hi]. The polygons' edges are the rows of one table ``edges`` (n_edges, 7):
(a_x, a_z, e_x, e_z, 1/|e|², n_x, n_z) with a the start vertex, e the edge vector and n the outward
unit normal, vertices counter-clockwise in the (x, z) plane; piece k owns the rows
first[k] .. first[k] + count[k] - 1 and spans y_lo[k] .. y_hi[k].

Per piece the signed distance is exact (inside and outside): the 2-D distance of a convex polygon
(max of the edge half-plane distances inside, distance to the nearest edge segment outside) combined
with the slab |y - y_c| - h_y as for any extrusion. The union takes the minimum over the pieces: exact
outside the solid, and inside a bound (|d| never more than the true depth; it can be less near a
face shared by two overlapping pieces). The normal is the gradient of the piece that gives the minimum.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from kegon.framework.numerics import JIT, threaded


@njit(**JIT)
def _union_sdf(x, y, z, edges, first, count, y_lo, y_hi):
    """Minimum over the pieces of the extruded-polygon distance; returns (d, gx, gy, gz). One flat helper:
    with the polygon's distance in a helper of its own, the grid query took 30 % longer."""
    d_best = np.inf
    gx_b = 0.0
    gy_b = 0.0
    gz_b = 1.0
    for k in range(first.shape[0]):
        # the polygon's distance in (x, z) and its unit gradient (d2, gu, gv): inside, or on the boundary,
        # the nearest edge line is the nearest edge; outside, the largest edge half-plane distance is a
        # lower bound: a piece it puts beyond the best so far is not searched further
        e0, e1 = first[k], first[k] + count[k]
        d2 = -np.inf
        i_max = e0
        for i in range(e0, e1):
            s = (x - edges[i, 0]) * edges[i, 5] + (z - edges[i, 1]) * edges[i, 6]
            if s > d2:
                d2 = s
                i_max = i
        gu, gv = edges[i_max, 5], edges[i_max, 6]
        if d2 >= d_best:
            gu = gv = 0.0
        elif d2 > 0.0:  # outside: the nearest edge segment
            best, bu, bv = np.inf, 0.0, 0.0
            for i in range(e0, e1):
                du = x - edges[i, 0]
                dv = z - edges[i, 1]
                t = min(max((du * edges[i, 2] + dv * edges[i, 3]) * edges[i, 4], 0.0), 1.0)
                qu = du - t * edges[i, 2]
                qv = dv - t * edges[i, 3]
                if qu * qu + qv * qv < best:
                    best, bu, bv = qu * qu + qv * qv, qu, qv
            d2 = math.sqrt(best)  # > 0 (an edge line with s > 0 separates the point from the polygon) ...
            if best == 0.0:  # ... unless on a vertex, outside only by rounding: the boundary itself
                d2 = 0.0
            else:
                gu, gv = bu / d2, bv / d2
        yc = 0.5 * (y_lo[k] + y_hi[k])
        hy = 0.5 * (y_hi[k] - y_lo[k])
        sy = 1.0 if y >= yc else -1.0
        dy = abs(y - yc) - hy
        if d2 > 0.0 and dy > 0.0:  # outside, beyond an edge between a side and an end face
            d = math.sqrt(d2 * d2 + dy * dy)
            gx, gy, gz = d2 * gu / d, dy * sy / d, d2 * gv / d
        elif d2 > 0.0 or (dy <= 0.0 and d2 >= dy):  # a side face (from outside, or nearest inside)
            d, gx, gy, gz = d2, gu, 0.0, gv
        else:  # an end face y = y_lo or y_hi
            d, gx, gy, gz = dy, 0.0, sy, 0.0
        if d < d_best:
            d_best, gx_b, gy_b, gz_b = d, gx, gy, gz
    return d_best, gx_b, gy_b, gz_b


@threaded(rows=lambda points, *_: points.shape[0])
def signed_distance_points(r0, r1, points, edges, first, count, y_lo, y_hi, dist, normal):
    """Signed distance [m] and outward unit normal of the union at (n, 3) points, into dist, normal.
    Called ``signed_distance_points(n, points, ...)``: threads from ``PARALLEL_FROM`` points."""
    for p in range(r0, r1):
        d, gx, gy, gz = _union_sdf(points[p, 0], points[p, 1], points[p, 2], edges, first, count, y_lo, y_hi)
        dist[p] = d
        normal[p, 0] = gx
        normal[p, 1] = gy
        normal[p, 2] = gz


@threaded(rows=lambda lo, spacing, edges, first, count, y_lo, y_hi, out: out.shape[0])
def signed_distance_grid(r0, r1, lo, spacing, edges, first, count, y_lo, y_hi, out):
    """Signed distance [m] at the cell centres of a grid (shape of ``out``), into out; rows are x slices.
    Called ``signed_distance_grid(cells, lo, ...)``: threads from ``PARALLEL_FROM`` cells."""
    _, n1, n2 = out.shape
    for i in range(r0, r1):
        x = lo[0] + (i + 0.5) * spacing[0]
        for j in range(n1):
            y = lo[1] + (j + 0.5) * spacing[1]
            for k in range(n2):
                z = lo[2] + (k + 0.5) * spacing[2]
                d, _gx, _gy, _gz = _union_sdf(x, y, z, edges, first, count, y_lo, y_hi)
                out[i, j, k] = d
