"""framework.numerics: twins pick their build by the work, and are the Python function with the JIT off;
the cell and axis helpers at the grid's edges."""

from __future__ import annotations

import math
import types

import numba
import numpy as np
import pytest

from kegon.framework import numerics

pytestmark = pytest.mark.jit_off


@numerics.twin(parallel_from=100)
def _scaled_sum(a, f):
    s = 0.0
    for i in numba.prange(a.shape[0]):
        s += a[i] * f
    return s


def test_a_twin_picks_its_build_by_the_work():
    a = np.arange(10.0)
    assert _scaled_sum.pick(99) is _scaled_sum.serial and _scaled_sum.pick(100) is _scaled_sum.parallel
    assert _scaled_sum(0, a, 2.0) == _scaled_sum(10**6, a, 2.0) == 90.0
    assert _scaled_sum.__name__ == "_scaled_sum"
    if numba.config.DISABLE_JIT:  # one Python function for both builds, and for serial_twin
        assert _scaled_sum.serial is _scaled_sum.parallel and isinstance(_scaled_sum.serial, types.FunctionType)
        assert numerics.serial_twin(_scaled_sum.parallel) is _scaled_sum.parallel
    else:
        assert _scaled_sum.serial is not _scaled_sum.parallel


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
