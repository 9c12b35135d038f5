"""The stream's ports: the terrain in; the parcels, the isolated ones and the impacts on the pool out; with
``air_coupling: two-way`` also the cloud's grid and air in and the curtain's drag on the air out."""

from __future__ import annotations

import numpy as np

from kegon.framework.core import Display, geometry, grid_field, particles, readonly

from . import kernels
from .params import ISOLATED, MAIN, SURFACE

_F32 = np.float32

INPUTS = (geometry("solid", "terrain: signed distance, lip, pool level"),)
OUTPUTS = (
    particles("water_id", "1", group="water", dtype="int64", description="stable parcel id"),
    particles(
        "water_position",
        "m",
        group="water",
        vector=True,
        dtype="float32",
        view="points",
        color_by="water_class",
        display=Display(label="water parcels", color=(74, 144, 226), opacity=0.6),
    ),
    particles("water_velocity", "m s-1", group="water", vector=True, dtype="float32"),
    particles("water_density", "kg m-3", group="water", dtype="float32", description="eq 11"),
    particles(
        "water_class",
        "1",
        group="water",
        dtype="int8",
        description="eqs 1-3: 0 main, 1 free surface, 2 isolated",
        attrs={"flag_values": (MAIN, SURFACE, ISOLATED), "flag_meanings": "main free_surface isolated"},
    ),
    particles("isolated_id", "1", group="isolated", dtype="int64"),
    particles(
        "isolated_position",
        "m",
        group="isolated",
        vector=True,
        dtype="float32",
        view="points",
        display=Display(label="isolated parcels", color=(255, 160, 40)),
    ),
    particles("isolated_velocity", "m s-1", group="isolated", vector=True, dtype="float32"),
    particles("isolated_mass", "kg", group="isolated", dtype="float32", description="water mass of the parcel"),
    particles(
        "impact_position",
        "m",
        group="impacts",
        vector=True,
        dtype="float32",
        view="points",
        description="where a parcel reached the pool this window (on the removal level)",
        display=Display(label="impacts on the pool", color=(230, 80, 80)),
    ),
    particles(
        "impact_velocity",
        "m s-1",
        group="impacts",
        vector=True,
        dtype="float32",
        description="its velocity as it reached the pool",
    ),
    particles("impact_mass", "kg", group="impacts", dtype="float32", description="its water mass"),
)
COUPLING_INPUTS = (
    geometry("cloud_grid", "the cloud's grid: air_velocity lives there and curtain_drag is deposited there"),
    grid_field(
        "air_velocity",
        "m s-1",
        vector=True,
        lag=True,
        initial=0.0,
        required=False,
        description="u_a of eq 16 at the cloud's cell centres (still air when not connected)",
    ),
)
COUPLING_OUTPUTS = (
    grid_field(
        "curtain_drag",
        "N m-3",
        vector=True,
        long_name="force of the falling water on the air per volume",
        description="the reaction of eq 16, averaged over the window",
    ),
    grid_field(
        "curtain_drag_rate",
        "kg m-3 s-1",
        long_name="sensitivity of curtain_drag to the air velocity",
        description="Σ m 2 k_d |u − u_a| / V: the cloud applies curtain_drag implicitly with it",
    ),
)


def class_buffers(m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fresh ids (m,), positions and velocities (m, 3) for :func:`kernels.gather_class`."""
    return np.empty(m, np.int64), np.empty((m, 3), _F32), np.empty((m, 3), _F32)


def values(stream, names=None) -> dict:
    """The output ports' values from a stream's state: fresh read-only arrays; the parcels' copies
    (``water_*``) only when ``names`` is None or names one of them (:meth:`Component.get_outputs`)."""
    s = stream.store  # the whole arrays, so that the kernel's argument types are those of compile()
    m = int(np.count_nonzero(stream.cls == ISOLATED))
    iso_id, iso_pos, iso_vel = class_buffers(m)
    kernels.gather_class(s.pos, s.vel, s.ids, s.cls, s.n, ISOLATED, iso_id, iso_pos, iso_vel)

    def rows(a):  # (3, n) -> a fresh (n, 3), a column at a time (6x faster than copying the transpose)
        out = np.empty((a.shape[1], 3), a.dtype)
        for axis in range(3):
            out[:, axis] = a[axis]
        return readonly(out, copy=False)

    water = {}
    if names is None or any(name.startswith("water_") for name in names):
        water = {
            "water_id": readonly(stream.ids),
            "water_position": rows(stream.pos),
            "water_velocity": rows(stream.vel),
            "water_density": readonly(stream.rho),
            "water_class": readonly(stream.cls),
        }
    return {
        **water,
        "isolated_id": readonly(iso_id, copy=False),
        "isolated_position": readonly(iso_pos, copy=False),
        "isolated_velocity": readonly(iso_vel, copy=False),
        "isolated_mass": readonly(np.full(m, stream.mass, _F32), copy=False),
        "impact_position": readonly(stream.impacts["position"]),
        "impact_velocity": readonly(stream.impacts["velocity"]),
        "impact_mass": readonly(np.full(len(stream.impacts["position"]), stream.mass, _F32), copy=False),
        **_air_values(stream),
    }


def _air_values(stream) -> dict:
    """curtain_drag [N m-3] and curtain_drag_rate [kg m-3 s-1]: the window's means per cell volume."""
    if not stream.coupled:
        return {}
    per = 1.0 / (max(stream.window_time, 1e-300) * stream.air_grid.cell_volume)
    drag, rate = (readonly(a, copy=False) for a in stream.reaction.means(per))
    return {"curtain_drag": drag, "curtain_drag_rate": rate}
