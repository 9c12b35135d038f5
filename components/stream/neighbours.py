"""The stream's neighbour search: particles sorted by cell, and for each occupied cell its *block*, the
particles of the 27 cells around it (every particle that may lie within r_e of one of its own), read by
both pair passes (density, then forces).

Cells are cubes of side r_e on a lattice anchored at a fixed origin (the domain's corner), so that cell
faces stay put from step to step. A step's cell grid spans the lattice cells its particles occupy:
grid cell (i, j, k) is lattice cell ``c_lo + (i, j, k)``, its key is i + nx (j + ny k) (x fastest).

Sorting is a stable counting sort by key. It starts from the previous step's order, so it is the
identity except for the particles that changed cell; when it is the identity (and none was removed)
the particle data are not moved at all.

Sorted by key, the 27 cells around a cell are 9 runs of up to 3 consecutive cells, each contiguous in
memory (:func:`block_run` walks them for the counts, :func:`line_runs` for the passes' copies: a test
checks that the two agree), in ascending order. The search only
counts each occupied cell's block (:func:`block_counts`: the pair passes' work and the widest block).
The pair passes take the occupied cells a *line* at a time: consecutive cells of one x-row, each within
two cells of the one before (:func:`line_end`). A line's blocks are made of its x-layers (layer i: the
9 cells (i, j ± 1, k ± 1)); the passes copy each layer once (:func:`line_runs`, :func:`copy_positions`,
:func:`copy_particles`), each padded to whole vectors by far particles whose terms are exact zeros
(:func:`pad_to_lanes`), into a scratch buffer of float32 rows (allocated once per chunk of cells), and a
cell's block is then three consecutive layers there (:func:`layer_range`): each particle of the cell
loops over it in one long, branch-free float32 loop that vectorises, with no scalar remainder. Every
particle gathers its own sum in a fixed order (the layers, each in walk order), whatever the lines and
the chunks, so the results do not depend on the thread count. At paper scale a cell holds 4.2
particles and its block 86: copied cell by cell, each particle was copied 20 times a pass, and the
copy took about half of each pass; by lines (3.3 cells, 5.4 layers), 8.7 times (22 Dec 2026).

Until 22 Dec 2026 the search also kept, per cell, only the block's particles within r_e of the cell's
box (about 4/5 of them, a vectorised test and a compaction) and the passes gathered those by index:
the pair loops ran over 20-25 % fewer particles, but the list cost more than it saved (README,
eleventh part).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from kegon.framework.core import SimulationError
from kegon.framework.numerics import JIT, MAX, threaded

# A particle's work in a pair pass beyond its loop over the block, counted in pairs: the chunks of
# :func:`pair_cuts` balance cells x (block + PER_PARTICLE). At paper scale the upper half of the
# occupied cells holds 62 % of the pairs but took 56 % of the time; 64 balanced the two chunks of the
# density pass within the noise (6.5 and 6.3 ms; equal cells: 5.6 and 7.0 ms). Over the blocks (22 Dec
# 2026, each chunk alone on one thread): density 10.5 and 10.5 ms, forces 27.3 and 25.6 ms.
PER_PARTICLE = 64


@njit(**JIT)
def cell_of(key, nx, ny):
    """(i, j, k) of a cell key."""
    i = key % nx
    r = key // nx
    return i, r % ny, r // ny


@njit(**JIT)
def block_run(i, j, k, r, cell_start, nx, ny, nz):
    """[start, end) in sorted order of run r (0..8) of the 27 cells around cell (i, j, k): the x-run of up
    to 3 cells at (j + r % 3 − 1, k + r // 3 − 1); an empty range where that row leaves the grid. The
    caller splits the key once (:func:`cell_of`: two integer divisions, which per run took most of the
    candidate count's time)."""
    cy = j + r % 3 - 1
    cz = k + r // 3 - 1
    if cy < 0 or cy >= ny or cz < 0 or cz >= nz:
        return 0, 0
    base = nx * (cy + ny * cz)
    return cell_start[base + max(i - 1, 0)], cell_start[base + min(i + 1, nx - 1) + 1]


@njit(**JIT)
def cell_range(pos, n, fate, origin, inv_cell, c_lo, c_hi):
    """Lowest and highest lattice cell (c_lo, c_hi: int64 (3,)) of the kept particles (fate 0) among
    the first n of ``pos`` (3, capacity); returns how many are kept."""
    kept = 0
    for a in range(3):
        c_lo[a] = 2**62
        c_hi[a] = -(2**62)
    for i in range(n):
        if fate[i] != 0:
            continue
        kept += 1
        for a in range(3):
            c = int((pos[a, i] - origin[a]) * inv_cell)
            c_lo[a] = min(c_lo[a], c)
            c_hi[a] = max(c_hi[a], c)
    return kept


@threaded(rows=lambda pos, n, *_: n)
def cell_keys(r0, r1, pos, n, fate, origin, inv_cell, c_lo, dims, keys):
    """Key of each of the first n particles on the step's grid; removed ones (fate ≠ 0) get n_cells."""
    nx, ny, nz = dims[0], dims[1], dims[2]
    for i in range(r0, r1):
        if fate[i] != 0:
            keys[i] = nx * ny * nz
            continue
        ix = min(max(int((pos[0, i] - origin[0]) * inv_cell) - c_lo[0], 0), nx - 1)
        iy = min(max(int((pos[1, i] - origin[1]) * inv_cell) - c_lo[1], 0), ny - 1)
        iz = min(max(int((pos[2, i] - origin[2]) * inv_cell) - c_lo[2], 0), nz - 1)
        keys[i] = ix + nx * (iy + ny * iz)


@njit(**JIT)
def counting_sort(keys, n, n_cells, order, cell_start):
    """Stable counting sort of the first n keys (0..n_cells, n_cells = removed): ``order`` lists them by
    cell and ``cell_start[c]`` is the first sorted slot of cell c (n_cells + 3 entries; c = n_cells is
    where the removed ones start). Returns (kept, moved): moved is False when the kept particles are
    already in sorted order in front of the removed ones, so that nothing needs to move."""
    for c in range(n_cells + 3):
        cell_start[c] = 0
    for i in range(n):
        cell_start[keys[i] + 2] += 1
    for c in range(n_cells + 2):
        cell_start[c + 1] += cell_start[c]
    moved = False
    for i in range(n):  # cell_start[k + 1] is the next free slot of cell k; afterwards the start of k + 1
        slot = cell_start[keys[i] + 1]
        order[slot] = i
        cell_start[keys[i] + 1] = slot + 1
        moved |= slot != i and keys[i] != n_cells
    return cell_start[n_cells], moved


@njit(**JIT)
def occupied_cells(cell_start, n_cells, cells):
    """The keys of the cells holding particles, ascending, into ``cells``; returns their count."""
    m = 0
    for c in range(n_cells):
        if cell_start[c + 1] > cell_start[c]:
            cells[m] = c
            m += 1
    return m


@threaded(rows=lambda cells, n_occ, *_: n_occ, reduce=MAX)
def block_counts(r0, r1, cells, n_occ, cell_start, dims, counts):
    """``counts[q]``: the particles of occupied cell q's block (its 27 cells); returns the largest (the
    widest block)."""
    nx, ny, nz = dims[0], dims[1], dims[2]
    widest = 0
    for q in range(r0, r1):
        m = 0
        i, j, k = cell_of(cells[q], nx, ny)
        for r in range(9):
            a, b = block_run(i, j, k, r, cell_start, nx, ny, nz)
            m += b - a
        widest = max(widest, m)
        counts[q] = m
    return widest


LANES = 8  # float32 lanes of the pair loops' vectors (AVX2)
FAR = np.float32(1e15)  # a padding particle's coordinates: r² 3e30 is finite in float32, its terms zero
MAX_LAYERS = 32  # x-layers a line of cells copies at once (the buffers: MAX_LAYERS x (widest + LANES))


@njit(**JIT)
def line_end(cells, q, r1, nx):
    """The end (exclusive) of the line of occupied cells that starts at ``cells[q]``: the cells after it
    among cells[q:r1] in the same x-row, each within 2 cells of the one before (so that their blocks
    share x-layers), spanning with their neighbours at most MAX_LAYERS layers."""
    row, first = cells[q] // nx, cells[q] % nx
    last = first
    end = q + 1
    while end < r1 and cells[end] // nx == row:
        i = cells[end] % nx
        if i - last > 2 or i - first + 3 > MAX_LAYERS:
            break
        last = i
        end += 1
    return end


@njit(**JIT)
def line_runs(first_key, last_key, cell_start, dims, runs):
    """The x-layers of a line of cells (``first_key`` .. ``last_key``, one x-row): layer l is the 9 cells
    (i_lo + l, j + dy, k + dz), dy, dz in -1..1 (row ``9 l + r`` of ``runs`` (MAX_LAYERS * 9, 2) is the
    [start, end) of its cell r in sorted order, empty off the grid), for the layers i - 1 .. i + 1 of
    the line's cells within the grid. Returns (i_lo, number of layers)."""
    nx, ny, nz = dims[0], dims[1], dims[2]
    i_lo, i_hi = max(first_key % nx - 1, 0), min(last_key % nx + 1, nx - 1)
    j, k = (first_key // nx) % ny, first_key // (nx * ny)
    for i in range(i_lo, i_hi + 1):
        for r in range(9):
            cy, cz = j + r % 3 - 1, k + r // 3 - 1
            row = 9 * (i - i_lo) + r
            runs[row, 0] = runs[row, 1] = 0
            if 0 <= cy < ny and 0 <= cz < nz:
                c = i + nx * (cy + ny * cz)
                runs[row, 0], runs[row, 1] = cell_start[c], cell_start[c + 1]
    return i_lo, i_hi - i_lo + 1


@njit(inline="always", **JIT)
def layer_range(key, i_lo, nx, layer_start):
    """[start, end) in a line's buffer of cell ``key``'s block, unsigned (a loop over it indexes without
    numba's wraparound test): its layers i - 1 .. i + 1 (clamped to the grid), as :func:`copy_positions`
    and :func:`copy_particles` laid them out."""
    i = key % nx
    a, b = layer_start[max(i - 1, 0) - i_lo], layer_start[min(i + 1, nx - 1) - i_lo + 1]
    return np.uint64(a), np.uint64(a) + np.uint64((b - a) & ~(LANES - 1))  # b - a is whole vectors: say so


@njit(**JIT)
def copy_positions(pos, runs, layers, buf, layer_start):
    """buf[0:3] = the positions of a line's layers (:func:`line_runs`), one after the other, each padded
    to whole vectors (:func:`pad_to_lanes`); layer_start[l] is where layer l starts, layer_start[layers]
    the end: the density pass's buffer."""
    m = np.uint64(0)
    for row in range(9 * layers):
        if row % 9 == 0:
            m = np.uint64(pad_to_lanes(buf, np.int64(m)))
            layer_start[row // 9] = m
        a, b = np.uint64(runs[row, 0]), np.uint64(runs[row, 1])  # unsigned: no wraparound test (numerics)
        for t in range(a, b):
            buf[0, m] = pos[0, t]
            buf[1, m] = pos[1, t]
            buf[2, m] = pos[2, t]
            m += np.uint64(1)
    layer_start[layers] = pad_to_lanes(buf, np.int64(m))


@njit(**JIT)
def copy_particles(pos, vel, inv_rho, pressure, runs, layers, buf, layer_start):
    """buf[0:8] = position, velocity, 1/ρ and p of a line's layers (as :func:`copy_positions`): the force
    pass's buffer. The same walk as copy_positions, written out for its eight rows: one copy over a
    tuple of row arrays indexed at run time made the force pass 1.3 times as slow (22 Dec 2026)."""
    m = np.uint64(0)
    for row in range(9 * layers):
        if row % 9 == 0:
            m = np.uint64(pad_to_lanes(buf, np.int64(m)))
            layer_start[row // 9] = m
        a, b = np.uint64(runs[row, 0]), np.uint64(runs[row, 1])
        for t in range(a, b):
            for c in range(3):
                buf[c, m] = pos[c, t]
                buf[3 + c, m] = vel[c, t]
            buf[6, m] = inv_rho[t]
            buf[7, m] = pressure[t]
            m += np.uint64(1)
    layer_start[layers] = pad_to_lanes(buf, np.int64(m))


@njit(**JIT)
def pad_to_lanes(buf, m):
    """buf[:, m:] up to a whole number of LANES filled by particles far away whose other rows (velocity,
    1/ρ, p) are 0, so that their terms are exact zeros; returns the padded length. Each layer of a line
    is padded, so that a block (three layers) is whole vectors and the pair loops have no scalar
    remainder: in the force pass it (a square root and a division a candidate) took 8-12 % of the time
    at 98-200 candidates a particle (22 Dec 2026)."""
    whole = (m + LANES - 1) // LANES * LANES
    for k in range(m, whole):
        for c in range(3):
            buf[c, k] = FAR
        for c in range(3, buf.shape[0]):
            buf[c, k] = 0.0
    return whole


def work_cuts(prefix, n: int, parts: int) -> np.ndarray:
    """parts + 1 bounds cutting rows 0..n, whose work up to row q is prefix[q] (prefix[0] = 0), into
    runs of about equal work: the first row at which each share of the total is reached."""
    cuts = np.searchsorted(prefix[: n + 1], prefix[n] * np.arange(parts + 1) / parts)
    cuts[-1] = n
    return cuts


@njit(**JIT)
def _pair_work(cells, n_occ, cell_start, counts):
    """The pair passes' work up to each occupied cell (n_occ + 1,): see :func:`pair_cuts`."""
    prefix = np.empty(n_occ + 1, np.int64)
    prefix[0] = 0
    for q in range(n_occ):
        c = cells[q]
        prefix[q + 1] = prefix[q] + (cell_start[c + 1] - cell_start[c]) * (counts[q] + PER_PARTICLE)
    return prefix


def pair_cuts(threads: int, lists: tuple) -> np.ndarray:
    """The chunks of a pair pass over the occupied cells of ``lists`` (:meth:`CellSearch.lists`), of
    about equal work: a cell's particles times its block plus ``PER_PARTICLE``."""
    cells, n_occ, cell_start, _, counts = lists[:5]
    return work_cuts(_pair_work(cells, n_occ, cell_start, counts), n_occ, threads)


class CellSearch:
    """The cell grid, the sort and the blocks of one stream (module docstring).

    ``sort`` computes the order of a step (into ``order``), the caller moves its particle data if needed
    and ``find_blocks`` then counts the blocks of the sorted particles; ``lists()`` is what the pair
    kernels take. Arrays are kept and grown, never reallocated per step.
    """

    def __init__(self, size: float, origin, max_cells: int = 2**31 - 4):
        self.size = float(size)
        self.inv_cell = 1.0 / self.size
        self.origin = np.asarray(origin, np.float64)
        self.max_cells = int(max_cells)
        self.c_lo = np.zeros(3, np.int64)
        self.c_hi = np.zeros(3, np.int64)
        self.dims = np.ones(3, np.int64)
        self.n_cells = 0
        self.n_occ = 0
        self.keys = np.zeros(0, np.int32)
        self.order = np.zeros(0, np.int32)
        self.cells = np.zeros(0, np.int32)
        self.cell_start = np.zeros(3, np.int32)
        self.counts = np.zeros(0, np.int64)  # each occupied cell's block: its particle count
        self.widest = 0  # the largest block of an occupied cell (the pair passes' buffers)

    def reserve(self, capacity: int) -> None:
        """Room for ``capacity`` particles in the per-particle arrays."""
        if self.keys.shape[0] < capacity:
            self.keys = np.zeros(capacity, np.int32)
            self.order = np.zeros(capacity, np.int32)
            self.cells = np.zeros(capacity, np.int32)
            self.counts = np.zeros(capacity, np.int64)

    def sort(self, pos, n: int, fate, name: str = "stream") -> tuple[int, bool]:
        """The step's grid and the sorted order of the first n particles, the removed ones (fate ≠ 0)
        last: returns (kept, moved) as :func:`counting_sort`."""
        self.reserve(n)
        kept = cell_range(pos, n, fate, self.origin, self.inv_cell, self.c_lo, self.c_hi)
        if kept == 0:
            self.c_hi[:] = self.c_lo[:] = 0
        self.dims[:] = self.c_hi - self.c_lo + 1
        n_cells = int(np.prod(self.dims))
        if n_cells > self.max_cells:
            raise SimulationError(
                f"stream '{name}': the particles span {n_cells} cells of r_e = {self.size:.3g} m; "
                "enlarge spacing or shrink the domain"
            )
        self.n_cells = n_cells
        if self.cell_start.shape[0] < n_cells + 3:
            self.cell_start = np.zeros(n_cells + 3 + n_cells // 4, np.int32)
        cell_keys(n, pos, n, fate, self.origin, self.inv_cell, self.c_lo, self.dims, self.keys)
        kept, moved = counting_sort(self.keys, n, n_cells, self.order, self.cell_start)
        return kept, moved

    def find_blocks(self) -> None:
        """The occupied cells of the sorted particles and their blocks' sizes (after :meth:`sort`)."""
        self.n_occ = n_occ = occupied_cells(self.cell_start, self.n_cells, self.cells)
        widest = block_counts(n_occ, self.cells, n_occ, self.cell_start, self.dims, self.counts) if n_occ else 0
        self.widest = int(widest)

    def compile(self, pos) -> None:
        """Every kernel of :meth:`sort` and :meth:`find_blocks` on no particles, with this search's
        arrays: the argument types of a step."""
        self.reserve(1)
        cell_range(pos, 0, self.keys.astype(np.int8), self.origin, self.inv_cell, self.c_lo, self.c_hi)
        cell_keys(0, pos, 0, self.keys.astype(np.int8), self.origin, self.inv_cell, self.c_lo, self.dims, self.keys)
        counting_sort(self.keys, 0, 0, self.order, self.cell_start)
        occupied_cells(self.cell_start, 0, self.cells)
        block_counts(0, self.cells, 0, self.cell_start, self.dims, self.counts)
        pair_cuts(2, self.lists())  # the threads' chunks (called only where the work is threaded)

    def lists(self) -> tuple:
        """(cells, n_occ, cell_start, dims, counts, widest): the pair kernels' view."""
        return (self.cells, self.n_occ, self.cell_start, self.dims, self.counts, self.widest)

    def pairs_total(self) -> int:
        """Σ over particles of their cell's block: the pair evaluations of one pass."""
        q = self.n_occ
        sizes = self.cell_start[self.cells[:q] + 1] - self.cell_start[self.cells[:q]]
        return int(np.dot(sizes.astype(np.int64), self.counts[:q]))


THREADED = (cell_keys, block_counts)  # with kernels.THREADED: all that may thread
