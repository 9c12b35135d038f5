"""The run-time guard's count of non-finite values (framework/guard.py) against numpy's, on the values
at the edges of float32: NaN of either sign and payload, ±inf, the largest finite, subnormals, ±0."""

import numpy as np
import pytest

from kegon.framework import guard
from kegon.framework.core import SimulationError, grid_field

pytestmark = pytest.mark.jit_off

EDGES = np.array(
    [np.nan, -np.nan, np.inf, -np.inf, np.finfo(np.float32).max, -np.finfo(np.float32).max, 1e-45, -1e-45, 0.0, -0.0],
    np.float32,
)


def numpy_count(a):
    return int(a.size - np.count_nonzero(np.isfinite(a)))


@pytest.mark.parametrize("chunks", [1, 2, 3])
def test_the_bit_count_is_numpys_in_any_chunks(chunks):
    rng = np.random.default_rng(7)
    a = rng.choice(EDGES, size=1001).astype(np.float32)
    a.view(np.uint32)[::97] = 0x7FC0_1234  # a quiet NaN with a payload
    bits = a.view(np.uint32)
    cuts = [bits.size * c // chunks for c in range(chunks + 1)]
    assert guard.count_nonfinite_bits.run(cuts, bits, guard.F32_EXPONENT) == numpy_count(a) > 0
    assert guard.nonfinite(a) == numpy_count(a)


def test_finite_arrays_and_other_layouts():
    a = np.linspace(-3e38, 3e38, 5000, dtype=np.float32).reshape(50, 100)
    assert guard.nonfinite(a) == 0
    a[3, 7] = np.inf
    assert guard.nonfinite(a) == 1
    assert guard.nonfinite(a[:, ::2]) == numpy_count(a[:, ::2])  # a strided view: numpy's count
    b = a.astype(np.float64)
    b[0, 0] = np.nan
    assert guard.nonfinite(b) == 2


def test_check_outputs_names_the_port_and_skips_those_not_asked():
    ports = (grid_field("good", "1"), grid_field("bad", "1"))
    values = {"good": np.zeros((4, 4, 4), np.float32), "bad": np.zeros((4, 4, 4), np.float32)}
    values["bad"][1, 2, 3] = np.nan
    guard.check_outputs("cloud", ports, values, {"good"}, "after window 3")  # bad is not exchanged
    with pytest.raises(SimulationError, match=r"cloud\.bad: 1 non-finite values after window 3"):
        guard.check_outputs("cloud", ports, values, None, "after window 3")
