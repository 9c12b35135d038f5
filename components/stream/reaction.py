"""The falling water's push on the air over a coupling window: eq 16's reaction summed on the cloud's cells.

Each half kick deposits −m a_d dt/2 and m · rate · dt/2 of every parcel on its cell
(:func:`.kernels.deposit_reaction`); the window's means per cell volume are the stream's
``curtain_drag`` and ``curtain_drag_rate``. A falling sheet covers few of the grid's cells (1,111 of
512,000 at paper scale), so the sums are kept from window to window and only the cells deposited on
are cleared and averaged: rewriting the whole grid (16 MB of float64) took 3.6 ms a window.
"""

from __future__ import annotations

import numpy as np

from kegon.framework.numerics import rows_with_bits

from . import kernels


class WindowReaction:
    """The window's sums on a grid of ``shape`` cells: ``momentum`` (*shape, 3) [kg m s-1] and ``rate``
    (*shape) [kg], zero outside the listed cells."""

    def __init__(self, shape: tuple[int, ...]):
        self.momentum = np.zeros((*shape, 3))
        self.rate = np.zeros(shape)
        self._list()

    def _list(self) -> None:
        """Flag and list every cell with a bit set in its sums (−0 too): what :meth:`reset` clears."""
        momentum, rate = self._flat()
        listed = rows_with_bits(momentum, rate)
        self.touched = np.zeros(rate.size, np.int8)
        self.touched[listed] = 1
        self.cells = np.zeros(rate.size, np.int64)
        self.cells[: len(listed)] = listed
        self.count = len(listed)

    def _flat(self) -> tuple[np.ndarray, np.ndarray]:
        return self.momentum.reshape(-1, 3), self.rate.reshape(-1)

    def reset(self) -> None:
        """Zero the sums (a new window)."""
        self.count = kernels.clear_cells(self.cells, self.count, self.touched, *self._flat())

    def deposit(self, pos, n: int, a_drag, drag_rate, weight: float, lo, inv_h) -> None:
        """One half kick of the first n parcels, ``weight`` = parcel mass x the kick's time [kg s]."""
        self.count = kernels.deposit_reaction(
            pos, n, a_drag, drag_rate, weight, lo, inv_h, self.momentum, self.rate, self.touched, self.cells, self.count
        )

    def means(self, per: float) -> tuple[np.ndarray, np.ndarray]:
        """Fresh float32 arrays of the sums x ``per`` (1 / (window x cell volume)), rounded once."""
        out = np.zeros(self.momentum.shape, np.float32), np.zeros(self.rate.shape, np.float32)
        for total, mean in zip(self._flat(), out):
            kernels.cell_means(
                self.cells, self.count, total.reshape(self.cells.size, -1), per, mean.reshape(self.cells.size, -1)
            )
        return out

    def state(self) -> dict:
        return {"reaction": self.momentum.copy(), "reaction_rate": self.rate.copy()}

    def restore(self, state: dict) -> None:
        self.momentum = np.array(state["reaction"], copy=True)
        self.rate = np.array(state["reaction_rate"], copy=True)
        self._list()

    def compile(self, pos, a_drag, drag_rate, lo, inv_h) -> None:
        """Every kernel on no parcels and no cells, with these arrays' types."""
        self.deposit(pos, 0, a_drag, drag_rate, 0.0, lo, inv_h)
        kernels.clear_cells(self.cells, 0, self.touched, *self._flat())
        kernels.cell_means(self.cells, 0, self._flat()[0], 1.0, np.zeros((0, 3), np.float32))
