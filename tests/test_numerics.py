"""framework.numerics: threaded kernels split their rows over threads by the work, and are the Python
function with the JIT off;
the cell and axis helpers at the grid's edges."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from kegon.framework import numerics

pytestmark = pytest.mark.jit_off


@numerics.threaded(rows=lambda a, f: a.shape[0], reduce=numerics.SUM, parallel_from=100)
def _scaled_sum(r0, r1, a, f):
    s = 0.0
    for i in range(r0, r1):
        s += a[i] * f
    return s


@numerics.threaded(rows=lambda a, out: a.shape[0], reduce=numerics.MAX, parallel_from=100)
def _double_and_max(r0, r1, a, out):
    m = -np.inf
    for i in range(r0, r1):
        out[i] = 2.0 * a[i]
        m = max(m, a[i])
    return m, -a[r0]  # the MAX of the second: the first chunk's, -a[0]


def test_a_threaded_kernel_gives_one_result_on_one_chunk_and_on_threads(monkeypatch):
    a = np.arange(1000.0)
    assert _scaled_sum(0, a, 2.0) == _scaled_sum(10**6, a, 2.0) == 999_000.0
    assert _scaled_sum.__name__ == "_scaled_sum"
    out = np.zeros_like(a)
    assert _double_and_max(10**6, a, out) == (999.0, 0.0)  # MAX elementwise over the chunks' tuples
    np.testing.assert_array_equal(out, 2.0 * a)  # every row written by exactly one chunk
    # more threads than rows: one chunk per row at most, none empty
    monkeypatch.setattr(numerics, "get_num_threads", lambda: 8)
    small = np.arange(3.0)
    assert _scaled_sum(10**6, small, 1.0) == 3.0
    if numba.config.DISABLE_JIT:  # the Python function itself, run in one chunk
        assert _scaled_sum.build is _scaled_sum.__wrapped__
    else:
        assert _scaled_sum.build.signatures


@numerics.threaded(rows=lambda a: a.shape[0], parallel_from=1)
def _fails_on_the_last_row(r0, r1, a):
    for i in range(r0, r1):
        if i == a.shape[0] - 1:
            raise ValueError("last row")
        a[i] = 1.0


@pytest.mark.skipif(numba.config.DISABLE_JIT, reason="with the JIT off a kernel runs in one chunk")
def test_a_chunk_that_raises_raises_in_the_caller_after_every_chunk_ended():
    a = np.zeros(1000)
    with pytest.raises(ValueError, match="last row"):
        _fails_on_the_last_row(10**6, a)
    assert a[: a.size // 2].all()  # the caller's chunk ran to its end


def test_flat_cell_and_axis_weights_at_the_edges():
    lo, inv_h = np.zeros(3), np.ones(3)
    assert numerics.flat_cell(0.0, 0.0, 0.0, lo, inv_h, 2, 3, 4) == 0
    assert numerics.flat_cell(1.5, 2.5, 3.5, lo, inv_h, 2, 3, 4) == (1 * 3 + 2) * 4 + 3
    for x in (-1e-12, math.nan, math.inf, -math.inf, 1e300):  # outside, or no position at all
        assert numerics.flat_cell(x, 0.0, 0.0, lo, inv_h, 2, 3, 4) == -1
        assert numerics.flat_cell(0.0, 0.0, x, lo, inv_h, 2, 3, 4) == -1
    assert numerics.flat_cell(2.0, 0.0, 0.0, lo, inv_h, 2, 3, 4) == -1
    assert numerics.flat_cell(0.0, 0.0, 4.0, lo, inv_h, 2, 3, 4) == -1
    assert numerics.axis_weights(0.3, 1, False) == (0, 0, 0.0)
    assert numerics.axis_weights(-0.5, 4, True) == (0, 1, 0.0)
    assert numerics.axis_weights(-0.5, 4, False) == (0, 1, -0.5)
    assert numerics.axis_weights(3.5, 4, True) == (2, 3, 1.0)
    assert numerics.axis_weights(math.inf, 4, True) == (2, 3, 1.0)
    assert numerics.axis_weights(-math.inf, 4, True) == (0, 1, 0.0)
    i0, i1, t = numerics.axis_weights(math.nan, 4, True)
    assert (i0, i1) == (0, 1) and math.isnan(t)


def _hinted_copy(field, points, lo, inv_h, hint, out):
    """out[i] = field.flat[i], hinting the lines a trilinear sample at points[i + 3] reads."""
    flat = field.reshape(-1)
    for i in range(points.shape[0]):
        if hint and i + 3 < points.shape[0]:
            numerics.prefetch_sample(field, points[i + 3, 0], points[i + 3, 1], points[i + 3, 2], lo, inv_h)
            numerics.prefetch(out, np.int64(1) << 40)  # a terabyte past the array: a hint never faults
            numerics.prefetch_row(out, i + 3)
        out[i] = flat[i]


@pytest.mark.skipif(numba.config.DISABLE_JIT, reason="the machine code of a compiled kernel")
def test_a_prefetch_reaches_the_machine_code_and_changes_no_value():
    rng = np.random.default_rng(3)
    field = rng.normal(size=(6, 7, 8, 3)).astype(np.float32)
    before = field.copy()
    points = rng.uniform(-1.0, 9.0, (50, 3))  # some outside the grid: the sample's clamped corners
    lo, inv_h = np.zeros(3), np.ones(3)
    kernel = numba.njit(cache=False)(_hinted_copy)
    hinted, plain = np.empty(50), np.empty(50)
    kernel(field, points, lo, inv_h, True, hinted)
    kernel(field, points, lo, inv_h, False, plain)
    assert np.array_equal(hinted, plain) and np.array_equal(plain, field.reshape(-1)[:50])
    assert np.array_equal(field, before)
    assert "prefetcht0" in kernel.inspect_asm(kernel.signatures[0])


def test_rows_with_bits_finds_every_row_with_a_bit_set_negative_zero_too():
    """The cells a restored accumulator lists (the stream's curtain sums, the spray's window): a row
    counts when any of the arrays has any bit set in it, so −0 counts and +0 does not."""
    from kegon.framework.numerics import rows_with_bits

    a, b = np.zeros((6, 3)), np.zeros(6, np.float32)
    a[1, 2], a[4, 0], b[3] = -0.0, 2.5, 1e-45
    assert rows_with_bits(a).tolist() == [1, 4]
    assert rows_with_bits(a, b).tolist() == [1, 3, 4]
    assert rows_with_bits(np.zeros((5, 2))).size == 0
