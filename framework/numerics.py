"""Physics-free numerical building blocks shared by the components' numba kernels.

One way to write a kernel:

- ``JIT`` holds the flags every kernel compiles with (numba's on-disk cache), ``FAST`` the one set of
  fastmath flags (reassociation and contraction, so that sums vectorise; no flag that assumes finite
  values, so NaN and inf still reach the run's guards);
- a kernel whose loop may run on threads is written over a range of rows of its outer index, ``for i in
  range(r0, r1)``, and decorated with :func:`threaded`: it is compiled once (serial, releasing the GIL)
  and called with the size of its work first, ``kernel(work, *args)``; from its ``parallel_from`` items
  (``PARALLEL_FROM`` by default; ``STREAMING_FROM`` for kernels that stream through memory and
  ``STENCIL_FROM`` for stencil sweeps, each measured: below it handing a chunk to a thread costs more
  than it saves on a loaded 2-core machine) the range is split into one chunk per thread
  (``numba.get_num_threads()``; equal rows, or equal work where the kernel's ``split`` says) and the
  chunks run at the same time on the kernel threads of :mod:`kegon.framework.workers` (the calling
  thread takes the first). Chunks write disjoint rows; a kernel that returns a value returns its
  chunk's part, and the parts are combined in chunk order by the decorator's ``reduce`` (``SUM``,
  ``MAX``), so a result depends on the thread count only through that order. A flat loop that could
  vectorise runs over the chunk's views, ``a = a[r0:r1]`` then ``for n in range(a.size)``: numba tests
  an index of unknown sign for wraparound (a negative index counts from the end) on every access, so a
  loop over ``range(r0, r1)`` stays scalar (a dot product of 551k items 10x slower, measured 20 Dec
  2026); an index that starts at 0 needs no test, and neither does an unsigned one (the samplers here
  index with ``np.uint64`` indices they know to be in range: the cloud's advection 10-30 % faster; a
  particle loop ``for i in range(np.uint64(r0), np.uint64(r1))``, when ``i`` only indexes). One build
  per kernel, and no parallel build: numba's parallel passes cost seconds of compilation per loop;
- shared operators (trilinear sampling, cells of a point) are helpers here. A helper is a function of
  its own (``njit``: compiled once, and LLVM inlines it where it pays) unless it must be inlined by
  numba (``inline="always"``): where a call cost time in a per-particle loop (``sample_vector`` and
  its ``point_weights``: the drag's loop 30 % slower as calls), or where it must take its caller's
  fastmath flags to round as it did (``lerp_xy``, ``sample_index_bounds``, ``stencil7``). numba types
  and lowers an inlined helper anew at each call site, and the helpers it inlines with it: keep them
  flat (a cold run of the default scene spent 30 s of its 86 s compiling such copies, measured 22 Dec
  2026);
- a loop meant to vectorise has no condition around a store or a load: LLVM masks them, and AMD Zen 1
  microcodes a masked store (the cloud's red-black half sweep ran at half speed with one). Compute
  every item and select the value, and where the select would keep the old value of the array being
  written (``x[k] = new if c else x[k]``, which LLVM turns back into a masked store), select into a
  scratch line and copy the line whole; to keep one of two computed values without the select that
  moves their loads into its arms, weight them by 1 and 0 in a helper without fastmath (reassociated,
  the weighted sum is not exact). ``kegon bench compile --rounds 1 --asm`` lists the kernels whose
  machine code still has masked stores or loads, gathers or divisions.

With ``NUMBA_DISABLE_JIT=1`` every kernel is the plain Python function (a threaded kernel
is the Python function, run in one chunk): the logic can be tested and debugged without compiling
(``pytest -m jit_off``).

Cell-centred grids: a field of shape (nx, ny, nz[, 3]) has its samples at the cell centres of a
:class:`kegon.framework.core.Grid` with corner ``lo`` [m] and inverse spacing ``inv_h`` [m-1]. A flat cell
index is C order, ``(i * ny + j) * nz + k``; -1 means outside the grid.
"""

from __future__ import annotations

from typing import TypedDict

import numpy as np
from llvmlite import ir
from numba import config, get_num_threads, njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from .workers import run_chunks


class _JitFlags(TypedDict):
    """The type of ``JIT``: a plain dict[str, bool] matches none of njit's typed keyword overloads."""

    cache: bool


JIT: _JitFlags = {"cache": True}
FAST = frozenset({"nsz", "reassoc", "contract"})
PARALLEL_FROM = 16_384
# Handing a chunk to the other kernel thread (``workers``) costs 16-35 µs; where a second thread pays,
# measured through the kernels' own dispatch (medians of 300 calls, one thread against two, 20 Dec
# 2026; ``kegon bench threads`` times the chunks alone, a few µs less, and on a quieter host later that
# night found two threads ahead from 100k items and 141k cells: the thresholds are on the safe side):
# a kernel that streams through memory (a few ns per item: elementwise updates, sums, one-pass face or
# cell loops) gains from about 300k items (CG's update 167 -> 122 µs at 300k, 52 -> 58 µs at 100k);
# such kernels pass parallel_from=STREAMING_FROM.
STREAMING_FROM = 300_000
# A 7-point stencil sweep gains from 200k-400k cells: a Jacobi sweep (0.3 ns per cell) 185 -> 142 µs at
# 551k but not at 287k (91 -> 96 µs), the cloud's red-black sweep (0.7 ns per cell) 143 -> 109 µs at
# 262k and 96 -> 80 µs at 141k.
STENCIL_FROM = 200_000


class Threaded:
    """A kernel ``fn(r0, r1, *args)`` over the rows [r0, r1) of its outer index (module docstring).

    ``rows(*args)`` gives the outer extent from the arguments; ``reduce`` combines the chunks' returns
    (None: the kernel returns nothing); ``split(threads, *args)``, if given, the threads + 1 bounds of
    the chunks, for rows of unequal work (by default, equal numbers of rows). ``threaded(work, *args)``
    runs it; ``.build`` is the compiled function (the Python function with the JIT off)."""

    def __init__(self, fn, rows, reduce=None, parallel_from: int = PARALLEL_FROM, split=None, **flags):
        self.build = fn if config.DISABLE_JIT else njit(**JIT, nogil=True, **flags)(fn)  # type: ignore[attr-defined]
        self.rows, self.reduce, self.parallel_from, self.split = rows, reduce, parallel_from, split
        self.__doc__, self.__name__, self.__wrapped__ = fn.__doc__, fn.__name__, fn

    def cuts(self, work: int, *args) -> list[int]:
        """The bounds of the chunks a call with these arguments runs: [0, rows] for one chunk."""
        n = self.rows(*args)
        threads = 1 if work < self.parallel_from or config.DISABLE_JIT else min(get_num_threads(), n)  # type: ignore[attr-defined]
        if threads <= 1:
            return [0, n]
        return [n * c // threads for c in range(threads + 1)] if self.split is None else self.split(threads, *args)

    def run(self, cuts: list[int], *args):
        """The kernel on the chunks between the given bounds (as :meth:`cuts` gives them)."""
        if len(cuts) == 2:
            return self.build(cuts[0], cuts[1], *args)
        parts = run_chunks(self.build, cuts, args)
        return self.reduce(parts) if self.reduce is not None else None

    def __call__(self, work: int, *args):
        return self.run(self.cuts(work, *args), *args)


def threaded(fn=None, *, rows, reduce=None, parallel_from: int = PARALLEL_FROM, split=None, **flags):
    """Decorator: ``@threaded(rows=lambda q, *_: q.shape[0])``, with ``reduce=SUM`` or ``MAX`` for a
    kernel that returns a number or a tuple of numbers, ``split`` for rows of unequal work,
    ``fastmath=FAST`` etc.; see the module docstring and :class:`Threaded`."""
    if fn is None:
        return lambda f: Threaded(f, rows, reduce, parallel_from, split, **flags)
    return Threaded(fn, rows, reduce, parallel_from, split, **flags)


def _combine(parts, op):
    if isinstance(parts[0], tuple):
        return tuple(_combine([p[a] for p in parts], op) for a in range(len(parts[0])))
    out = parts[0]
    for p in parts[1:]:
        out = op(out, p)
    return out


def SUM(parts):
    """The chunks' returns added in chunk order (tuples element by element)."""
    return _combine(parts, lambda a, b: a + b)


def MAX(parts):
    """The largest of the chunks' returns (tuples element by element)."""
    return _combine(parts, max)


def rows_with_bits(*arrays: np.ndarray) -> np.ndarray:
    """Ascending indices of the rows (the first axis) where any of ``arrays`` holds a value with a bit set
    (−0 too): the cells that an accumulator restored from a state lists as touched, so that clearing
    them gives the fresh +0 of the run that was not restored."""
    rows = arrays[0].shape[0]
    hit = np.zeros(rows, bool)
    for a in arrays:
        a = np.ascontiguousarray(a)
        hit |= a.view(f"u{a.itemsize}").reshape(rows, -1).any(axis=1)
    return np.flatnonzero(hit)


def as_input(array, dtype) -> np.ndarray:
    """``array`` as kernels take an input: C-contiguous, of ``dtype``, read-only (a view, so the caller's
    array keeps its flags). The scheduler hands components read-only arrays, and to numba a read-only
    array is another type than a writeable one; a component that passes inputs, or its own stand-ins
    for them, to kernels in this form compiles one signature, in compile() as in the run."""
    out = np.ascontiguousarray(array, dtype=dtype).view()
    out.flags.writeable = False
    return out


@njit(**JIT)
def axis_weights(s, n, clamp):
    """Lower index, upper index and weight of the upper one along an axis of ``n`` centres.

    ``s`` is the position in cell units measured from the first centre. With ``clamp`` the value is
    held beyond the outer centres; otherwise the outer cells' slope is extended (linear).
    """
    if n == 1:
        return 0, 0, 0.0
    fl = np.floor(s)  # a float: NaN and inf compare, never become an integer (compiled, that is undefined)
    if fl >= n - 2:
        i0 = n - 2
    elif fl >= 0.0:
        i0 = int(fl)
    else:  # below the first centre, or NaN
        i0 = 0
    t = s - i0
    if clamp:
        if t < 0.0:
            t = 0.0
        elif t > 1.0:
            t = 1.0
    return i0, i0 + 1, t


@njit(inline="always", **JIT)
def point_weights(field, x, y, z, lo, inv_h, clamp):
    """:func:`axis_weights` on each axis of a cell-centred field (corner ``lo``, inverse spacing ``inv_h``)
    at the point (x, y, z): (i0, i1, tx, j0, j1, ty, k0, k1, tz)."""
    i0, i1, tx = axis_weights((x - lo[0]) * inv_h[0] - 0.5, field.shape[0], clamp)
    j0, j1, ty = axis_weights((y - lo[1]) * inv_h[1] - 0.5, field.shape[1], clamp)
    k0, k1, tz = axis_weights((z - lo[2]) * inv_h[2] - 0.5, field.shape[2], clamp)
    return i0, i1, tx, j0, j1, ty, k0, k1, tz


# -- prefetching
# A loop over particles that reads or writes a grid at their cells misses the caches at each access,
# and the particle's chain of operations waits for it. A hint PREFETCH_AHEAD particles ahead brings the
# lines in while the core works on those between (llvm.prefetch; values unchanged, it cannot fault).
PREFETCH_AHEAD = 16

_I8P = ir.IntType(8).as_pointer()
_PREFETCH = ir.FunctionType(ir.VoidType(), [_I8P, ir.IntType(32), ir.IntType(32), ir.IntType(32)])


@intrinsic
def _prefetch_compiled(typingctx, array, offset):
    """Hint: fetch the cache line ``offset`` bytes into ``array``'s data (a read, kept in every level)."""
    if not isinstance(array, types.Array) or not isinstance(offset, types.Integer):
        return None

    def codegen(context, builder, signature, args):
        data = context.make_array(signature.args[0])(context, builder, args[0]).data
        address = builder.gep(builder.bitcast(data, _I8P), [args[1]])
        flags = [ir.Constant(ir.IntType(32), v) for v in (0, 3, 1)]  # read, high locality, data cache
        builder.call(cgutils.get_or_insert_function(builder.module, _PREFETCH, "llvm.prefetch.p0"), [address, *flags])
        return context.get_dummy_value()

    return types.void(array, offset), codegen


def _prefetch_python(array, offset):  # the JIT off: a hint has nothing to do
    return None


prefetch = _prefetch_python if config.DISABLE_JIT else _prefetch_compiled  # type: ignore[attr-defined]


@intrinsic
def _float_bits_compiled(typingctx, x):
    """The 64 bits of a float64 as a uint64 (a bitcast: no instruction of its own)."""
    if not isinstance(x, types.Float) or x.bitwidth != 64:
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return types.uint64(x), codegen


def _float_bits_python(x):
    return np.float64(x).view(np.uint64)


# float_bits(x): the bits of a float64 (sign, 11 exponent bits, 52 mantissa bits) as an unsigned integer;
# for x > 0 they grow with x, linearly within each octave: a table of a function of x can be indexed by
# the top bits and interpolated by the low ones, without a logarithm (the spray's drag law)
float_bits = _float_bits_python if config.DISABLE_JIT else _float_bits_compiled  # type: ignore[attr-defined]


@njit(inline="always", **JIT)
def prefetch_row(array, row):
    """Prefetch the start of ``array[row]`` (a row of a C-ordered array, e.g. a cell's items)."""
    prefetch(array, np.uint64(row) * np.uint64(array.strides[0]))


@njit(inline="always", **JIT)
def prefetch_sample(field, x, y, z, lo, inv_h):
    """Prefetch what a trilinear sample of the cell-centred ``field`` (nx, ny, nz[, items]) at (x, y, z)
    reads: the two nodes along z at each of the four (i, j) columns around the point."""
    i0, _, _, j0, _, _, k0, _, _ = point_weights(field, x, y, z, lo, inv_h, True)
    s0, s1, s2 = field.strides[0], field.strides[1], field.strides[2]
    base = i0 * s0 + j0 * s1 + k0 * s2
    last = 2 * s2 - 1  # the last byte of the upper node along z
    for offset in (base, base + s0, base + s1, base + s0 + s1):
        prefetch(field, offset)
        prefetch(field, offset + last)


@njit(inline="always", **JIT)
def sample_vector(field, x, y, z, lo, inv_h, clamp):
    """Trilinear sample of a cell-centred (nx, ny, nz, 3) field at one point: a tuple of 3."""
    i0, i1, tx, j0, j1, ty, k0, k1, tz = point_weights(field, x, y, z, lo, inv_h, clamp)
    i0, i1, j0, j1, k0, k1 = np.uint64(i0), np.uint64(i1), np.uint64(j0), np.uint64(j1), np.uint64(k0), np.uint64(k1)
    w000 = (1.0 - tx) * (1.0 - ty) * (1.0 - tz)
    w100 = tx * (1.0 - ty) * (1.0 - tz)
    w010 = (1.0 - tx) * ty * (1.0 - tz)
    w110 = tx * ty * (1.0 - tz)
    w001 = (1.0 - tx) * (1.0 - ty) * tz
    w101 = tx * (1.0 - ty) * tz
    w011 = (1.0 - tx) * ty * tz
    w111 = tx * ty * tz
    out0 = 0.0
    out1 = 0.0
    out2 = 0.0
    for a in range(3):
        v = (
            w000 * field[i0, j0, k0, a]
            + w100 * field[i1, j0, k0, a]
            + w010 * field[i0, j1, k0, a]
            + w110 * field[i1, j1, k0, a]
            + w001 * field[i0, j0, k1, a]
            + w101 * field[i1, j0, k1, a]
            + w011 * field[i0, j1, k1, a]
            + w111 * field[i1, j1, k1, a]
        )
        if a == 0:
            out0 = v
        elif a == 1:
            out1 = v
        else:
            out2 = v
    return out0, out1, out2


@njit(**JIT)
def sample_scalar(field, x, y, z, lo, inv_h, clamp):
    """Trilinear sample of a cell-centred (nx, ny, nz) field at one point."""
    i0, i1, tx, j0, j1, ty, k0, k1, tz = point_weights(field, x, y, z, lo, inv_h, clamp)
    i0, i1, j0, j1, k0, k1 = np.uint64(i0), np.uint64(i1), np.uint64(j0), np.uint64(j1), np.uint64(k0), np.uint64(k1)
    c00 = field[i0, j0, k0] * (1.0 - tx) + field[i1, j0, k0] * tx
    c10 = field[i0, j1, k0] * (1.0 - tx) + field[i1, j1, k0] * tx
    c01 = field[i0, j0, k1] * (1.0 - tx) + field[i1, j0, k1] * tx
    c11 = field[i0, j1, k1] * (1.0 - tx) + field[i1, j1, k1] * tx
    c0 = c00 * (1.0 - ty) + c10 * ty
    c1 = c01 * (1.0 - ty) + c11 * ty
    return c0 * (1.0 - tz) + c1 * tz


@njit(**JIT)
def flat_cell(x, y, z, lo, inv_h, nx, ny, nz):
    """Flat index of the cell holding (x, y, z), -1 outside the grid [lo, hi) (and for NaN)."""
    # np.floor, not math.floor: the latter is an integer, and NaN or inf made one is undefined compiled (an
    # int64 minimum on x86, which happened to give -1) and an error in Python
    fi = np.floor((x - lo[0]) * inv_h[0])
    fj = np.floor((y - lo[1]) * inv_h[1])
    fk = np.floor((z - lo[2]) * inv_h[2])
    if not (0.0 <= fi < nx and 0.0 <= fj < ny and 0.0 <= fk < nz):
        return -1
    return (int(fi) * ny + int(fj)) * nz + int(fk)


# -- cloud
# Shared by the cloud's kernels, generic enough for any other: the 7-point stencil on a padded grid, and
# trilinear sampling at fractional indices (the form an advection scheme traces in), with the bounds of
# the blended samples for a limiter.


@njit(inline="always", **JIT)
def stencil7(s, x, i, j, k, cx, cy, cz):
    """s + cx (x[i-1,j,k] + x[i+1,j,k]) + cy (x[i,j-1,k] + x[i,j+1,k]) + cz (x[i,j,k-1] + x[i,j,k+1]),
    added in this order: the 7-point stencil's neighbour terms added to ``s`` (a Jacobi or Gauss-Seidel
    update reads ``b + N x``). ``x`` needs the neighbours of (i, j, k): a padded array, or an interior
    cell."""
    return (
        s
        + cx * (x[i - 1, j, k] + x[i + 1, j, k])
        + cy * (x[i, j - 1, k] + x[i, j + 1, k])
        + cz * (x[i, j, k - 1] + x[i, j, k + 1])
    )


@njit(inline="always", **JIT)
def poisson7(x, d, i, j, k, cx, cy, cz):
    """(A x) at cell (i, j, k) for the 7-point operator with diagonal ``d`` and couplings -cx, -cy, -cz:
    d x - cx (x₋ + x₊) - cy (...) - cz (...), subtracted in this order (A = -∇² with c = 1/h²).
    Negating a coupling is exact, so this is :func:`stencil7` with the couplings negated."""
    return stencil7(d * x[i, j, k], x, i, j, k, -cx, -cy, -cz)


# -- two kernels of iterative solvers (the cloud's pressure solve; ``kegon bench threads`` times them) ------


@threaded(rows=lambda x, *_: x.shape[0] - 2, parallel_from=STENCIL_FROM)
def jacobi_sweep(r0, r1, x, b, inv_diag, cx, cy, cz, out):
    """out = D⁻¹ (b + off-diagonal x) on the interior of padded arrays: one Jacobi sweep of the 7-point
    operator (:func:`stencil7`; inv_diag = 0 keeps solid cells at 0). Rows: interior x planes."""
    _, py, pz = x.shape
    for i in range(r0 + 1, r1 + 1):
        for j in range(1, py - 1):
            for k in range(1, pz - 1):
                out[i, j, k] = inv_diag[i, j, k] * stencil7(b[i, j, k], x, i, j, k, cx, cy, cz)


@threaded(rows=lambda x, *_: x.size, reduce=SUM, fastmath=set(FAST), parallel_from=STREAMING_FROM)
def cg_step(r0, r1, x, r, p, q, alpha):
    """Conjugate gradients' update of flat arrays, x += α p, r -= α q; returns |r|²."""
    x, r, p, q = x[r0:r1], r[r0:r1], p[r0:r1], q[r0:r1]
    acc = 0.0
    for n in range(x.size):
        x[n] += alpha * p[n]
        rn = r[n] - alpha * q[n]
        r[n] = rn
        acc += rn * rn
    return acc


# -- stream ------------------------------------------------------------------------------------------


@njit(**JIT)
def corners(field, i0, i1, j0, j1, k0, k1):
    """The 8 samples a trilinear blend of a (nx, ny, nz) field reads, x fastest:
    (f000, f100, f010, f110, f001, f101, f011, f111). The indices (never negative: :func:`axis_weights`)
    are taken as unsigned, so that numba indexes without its wraparound test (module docstring)."""
    i0, i1, j0, j1, k0, k1 = np.uint64(i0), np.uint64(i1), np.uint64(j0), np.uint64(j1), np.uint64(k0), np.uint64(k1)
    return (
        field[i0, j0, k0],
        field[i1, j0, k0],
        field[i0, j1, k0],
        field[i1, j1, k0],
        field[i0, j0, k1],
        field[i1, j0, k1],
        field[i0, j1, k1],
        field[i1, j1, k1],
    )


@njit(inline="always", **JIT)
def lerp_xy(g, tx, ty):
    """The blend of :func:`corners` by lerps a + (b - a) t along x, then y: (c00, c10, c01, c11, c0, c1),
    c0 and c1 on the low and high z plane; the value is ``c0 + (c1 - c0) * tz``."""
    c00 = g[0] + (g[1] - g[0]) * tx
    c10 = g[2] + (g[3] - g[2]) * tx
    c01 = g[4] + (g[5] - g[4]) * tx
    c11 = g[6] + (g[7] - g[6]) * tx
    return c00, c10, c01, c11, c00 + (c10 - c00) * ty, c01 + (c11 - c01) * ty


@njit(inline="always", **JIT)
def sample_index_bounds(field, fx, fy, fz):
    """Trilinear value of a (nx, ny, nz) field at fractional indices (fx, fy, fz) (0 at the first sample,
    held beyond the outer ones), with the min and max of the 8 samples it blends (a limiter's bounds):
    (value, min, max)."""
    i0, i1, tx = axis_weights(fx, field.shape[0], True)
    j0, j1, ty = axis_weights(fy, field.shape[1], True)
    k0, k1, tz = axis_weights(fz, field.shape[2], True)
    g = corners(field, i0, i1, j0, j1, k0, k1)
    _, _, _, _, c0, c1 = lerp_xy(g, tx, ty)
    lo = min(min(min(g[0], g[1]), min(g[2], g[3])), min(min(g[4], g[5]), min(g[6], g[7])))
    hi = max(max(max(g[0], g[1]), max(g[2], g[3])), max(max(g[4], g[5]), max(g[6], g[7])))
    return c0 + (c1 - c0) * tz, lo, hi


@njit(**JIT)
def sample_scalar_gradient(field, x, y, z, lo, inv_h):
    """Trilinear sample of a cell-centred (nx, ny, nz) field at one point with the gradient of the
    interpolant: a tuple (value, d/dx, d/dy, d/dz), the gradient in field units per metre.

    The value is held beyond the outer centres (as ``sample_scalar`` with ``clamp``); the gradient there
    is that of the outer cell's trilinear polynomial, so that a direction (a wall normal from a signed
    distance) is defined up to the grid's faces. An axis of one centre has no gradient (0).
    """
    i0, i1, tx, j0, j1, ty, k0, k1, tz = point_weights(field, x, y, z, lo, inv_h, True)
    g = corners(field, i0, i1, j0, j1, k0, k1)
    c00, c10, c01, c11, c0, c1 = lerp_xy(g, tx, ty)
    dx0 = (g[1] - g[0]) * (1.0 - ty) + (g[3] - g[2]) * ty
    dx1 = (g[5] - g[4]) * (1.0 - ty) + (g[7] - g[6]) * ty
    d_dx = (dx0 * (1.0 - tz) + dx1 * tz) * inv_h[0]
    d_dy = ((c10 - c00) * (1.0 - tz) + (c11 - c01) * tz) * inv_h[1]
    d_dz = (c1 - c0) * inv_h[2]
    return c0 + (c1 - c0) * tz, d_dx, d_dy, d_dz
