"""The stream's particle data: structure of arrays in float32 with room for more particles.

Vectors are (3, capacity) arrays, one contiguous row per component; ``n`` particles are live, in the
first n slots. Capacity grows geometrically (up to the particle cap) when parcels are added, so a step
allocates nothing. The data that outlive a step (position, velocity, id) and this step's wall terms have
a second buffer each: the cell sort gathers into it and the two are swapped.
"""

from __future__ import annotations

import numpy as np

from . import kernels

_F32 = np.float32

# name: (dtype, rows); rows 3 is a (3, capacity) vector
FIELDS = {
    "pos": (_F32, 3),
    "vel": (_F32, 3),
    "acc": (_F32, 3),
    "rho": (_F32, 1),
    "cls": (np.int8, 1),
    "ids": (np.int64, 1),
    "n_neighbours": (np.int32, 1),
    "a_drag": (_F32, 3),
    "drag_rate": (_F32, 1),
}
WORK = {
    "wall_d": (_F32, 1),
    "wall_n": (_F32, 3),
    "fate": (np.int8, 1),
    "inv_rho": (_F32, 1),
    "pressure": (_F32, 1),
    "band": (np.int64, 1),
}
SORTED = ("pos", "vel", "ids", "wall_d", "wall_n")  # moved by the cell sort (kernels.reorder's order)


def _empty(dtype, rows, capacity):
    return np.zeros((3, capacity) if rows == 3 else capacity, dtype)


class ParcelStore:
    """Arrays of :data:`FIELDS` and :data:`WORK` with ``capacity`` slots; ``n`` live particles."""

    def __init__(self, capacity: int, limit: int):
        self.limit = int(limit)  # the particle cap: capacity never grows beyond max(limit, n)
        self.n = 0
        self.capacity = 0
        self.points = np.zeros((0, 3))  # float64 rows of the particles queried exactly (terrain input)
        self._allocate(max(0, int(capacity)))

    def _allocate(self, capacity):
        old, n = (self.__dict__.copy(), self.n) if self.capacity else ({}, 0)
        for name, (dtype, rows) in {**FIELDS, **WORK}.items():
            a = _empty(dtype, rows, capacity)
            if name in old:
                a[..., :n] = old[name][..., :n]
            setattr(self, name, a)
        for name in SORTED:
            dtype, rows = {**FIELDS, **WORK}[name]
            setattr(self, name + "_to", _empty(dtype, rows, capacity))
        self.points = np.zeros((capacity, 3))
        self.capacity = capacity

    def reserve(self, n: int) -> None:
        """Room for n particles: grows by half at least, up to the cap (or n, if more)."""
        if n > self.capacity:
            grown = min(max(self.capacity + self.capacity // 2, 256), max(self.limit, n))
            self._allocate(max(n, grown))

    def live(self, name: str) -> np.ndarray:
        """A view of the live particles' entries of ``name``."""
        return getattr(self, name)[..., : self.n]

    def append(self, pos, vel, first_id: int, acc, rho) -> None:
        """Add particles at positions (k, 3) [m] with velocities (k, 3) [m s-1], ids first_id.., the
        acceleration ``acc`` (3,) and density ``rho`` until their own are computed."""
        k = len(pos)
        self.reserve(self.n + k)
        s = slice(self.n, self.n + k)
        self.pos[:, s] = pos.T
        self.vel[:, s] = vel.T
        self.acc[:, s] = np.asarray(acc, _F32)[:, None]
        self.rho[s] = rho
        self.cls[s] = 0
        self.ids[s] = np.arange(first_id, first_id + k, dtype=np.int64)
        self.n_neighbours[s] = 0
        self.a_drag[:, s] = 0.0
        self.drag_rate[s] = 0.0
        self.n += k

    def sort_buffers(self) -> tuple[np.ndarray, ...]:
        """The arrays of :data:`SORTED`, then their targets: kernels.reorder's arguments after the order."""
        return (*(getattr(self, f) for f in SORTED), *(getattr(self, f + "_to") for f in SORTED))

    def reorder(self, order, n_keep: int) -> None:
        """Gather :data:`SORTED` by ``order`` (particle k of the new order is order[k]) and keep n_keep."""
        kernels.reorder(n_keep, order, n_keep, *self.sort_buffers())
        for f in SORTED:
            a, b = getattr(self, f), getattr(self, f + "_to")
            setattr(self, f, b)
            setattr(self, f + "_to", a)
        self.n = n_keep

    def state(self) -> dict[str, np.ndarray]:
        """Copies of the live entries of :data:`FIELDS`."""
        return {name: self.live(name).copy() for name in FIELDS}

    def restore(self, state) -> None:
        n = len(state["ids"])
        self.n = 0
        self.reserve(n)
        for name in FIELDS:
            getattr(self, name)[..., :n] = state[name]
        self.n = n
