"""The scheduler's guards: no NaN or Inf leaves a component, and a failure names what failed.

Every window the ports other components read are checked (a non-finite value spreads only through
them, so the component it came from is named); before a frame is written, every port. The check reads
each array once: a float32 array by its bits on the kernel threads (a float is NaN or infinite when
every bit of its exponent is set), any other float array by numpy. On the paper-scale scene it reads
11.5 million floats a window, freshly written by the components.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from typing import Any

import numpy as np

from .core import Component, DataKind, Port, SimulationError
from .numerics import STREAMING_FROM, SUM, threaded

F32_EXPONENT = np.uint32(0x7F80_0000)  # the exponent bits of an IEEE 754 single


@threaded(rows=lambda bits, exponent: bits.size, reduce=SUM, parallel_from=STREAMING_FROM)
def count_nonfinite_bits(r0, r1, bits, exponent):
    """How many of the floats whose bit patterns are ``bits[r0:r1]`` have every ``exponent`` bit set
    (NaN or ±inf); an integer test, so the loop vectorises without any flag that assumes finite values."""
    bits = bits[r0:r1]
    n = 0
    for i in range(bits.size):
        n += (bits[i] & exponent) == exponent
    return n


def nonfinite(value: np.ndarray) -> int:
    """How many items of a float array are NaN or infinite."""
    if value.dtype == np.float32 and value.flags.c_contiguous:
        bits = value.reshape(-1).view(np.uint32)
        return int(count_nonfinite_bits(bits.size, bits, F32_EXPONENT))
    return int(value.size - np.count_nonzero(np.isfinite(value)))


def compile() -> None:
    """Compile (or load from numba's cache) the guard's kernel, with the components' kernels."""
    nonfinite(np.zeros(1, np.float32))


def check_outputs(name: str, ports: Sequence[Port], values: Mapping[str, Any], only: Collection[str] | None, when: str):
    """Raise a SimulationError naming the first of ``ports`` (the ``only`` ones; None: all) whose float
    array in ``values`` holds a non-finite value; ``when`` says when (window and time) for the message."""
    for port in ports:
        if port.kind is DataKind.GEOMETRY or (only is not None and port.name not in only):
            continue
        value = values.get(port.name)
        if isinstance(value, np.ndarray) and value.dtype.kind == "f" and (bad := nonfinite(value)):
            raise SimulationError(
                f"{name}.{port.name}: {bad} non-finite values {when}; the last good frame and checkpoint "
                f"are kept. Shorten time.window or check {name}'s parameters"
            )


def terminate_quietly(comp: Component) -> None:
    """Terminate a component that failed in setup: what it set up so far goes; its error is what counts."""
    try:
        comp.terminate()
    except Exception:  # it may not terminate cleanly
        pass


def open_files(observer: object) -> str:
    """The files an observer holds open (netCDF datasets), for messages; else the observer's name."""
    names = []
    for value in vars(observer).values():
        try:
            if callable(getattr(value, "filepath", None)) and value.isopen():
                names.append(value.filepath())
        except Exception:  # a dataset already closed or broken: its name is not essential
            continue
    return ", ".join(names) or f"the output of {type(observer).__name__}"
