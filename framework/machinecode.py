"""What the compiled kernels' machine code does that some CPUs do slowly (``kegon bench compile --asm``).

LLVM vectorises a loop with a condition inside by masking: a conditional store becomes a masked store,
a load needed on one side of a select may become a masked load, a load from a chosen address a gather.
On AMD Zen 1 a masked store (``vmaskmovps`` to memory) is microcoded: the cloud's red–black half sweep
took twice as long with one (README, Performance, eighth part). Divisions are listed too: with fastmath
reassociation LLVM may turn ``x * (1 / y)`` back into a division inside a loop.

:func:`counts` reads x86 assembly (AT&T syntax, as numba's ``inspect_asm`` prints it); :func:`scan`
counts every compiled signature of the kernels under a module prefix. numba disables the inspection of
code it loaded from its cache, so only what this process compiled is seen: the bench scans the cold,
one-process round.
"""

from __future__ import annotations

import gc
import re
import warnings

_REG = r"%[xyz]mm\d+"
_MEM = r"[-\w$.]*\([^)]*\)"
PATTERNS = {
    # AVX/AVX2 vmaskmov/vpmaskmov (memory last: a store) and AVX-512 stores under a {%k} mask
    "masked_stores": re.compile(
        rf"\bv(?:p)?maskmov\w*\s+{_REG},\s*{_REG},\s*{_MEM}|\bvmov\w*\s+{_REG},\s*{_MEM}\s*{{%k"
    ),
    "masked_loads": re.compile(rf"\bv(?:p)?maskmov\w*\s+{_MEM},|\bvmov\w*\s+{_MEM},\s*{_REG}\s*{{%k"),
    "gathers": re.compile(r"\bv(?:p)?gather\w+"),
    "divisions": re.compile(r"\bv?div[ps][sd]\b"),
}


def counts(asm: str) -> dict[str, int]:
    """How many instructions of each kind of :data:`PATTERNS` the assembly text holds."""
    return {kind: len(pattern.findall(asm)) for kind, pattern in PATTERNS.items()}


def scan(prefix: str = "kegon") -> list[dict]:
    """Per compiled signature of every numba dispatcher whose function lives under ``prefix``: its kernel
    (module and name), its signature and :func:`counts`; only signatures with something to count, most
    masked stores first. Signatures loaded from numba's cache cannot be inspected and are left out."""
    from numba.core.dispatcher import Dispatcher

    found = []
    for obj in gc.get_objects():
        try:  # a dead weak proxy among the objects raises on any access
            if not isinstance(obj, Dispatcher) or not getattr(obj.py_func, "__module__", "").startswith(prefix):
                continue
        except ReferenceError:
            continue
        for sig in obj.signatures:
            with warnings.catch_warnings():
                warnings.simplefilter("error")  # numba warns (and returns nothing) for cached code
                try:
                    asm = obj.inspect_asm(sig)
                except UserWarning:
                    continue
            c = counts(asm)
            if any(c.values()):
                kernel = f"{obj.py_func.__module__}.{obj.py_func.__qualname__}"
                found.append({"kernel": kernel, "signature": str(sig), **c})
    return sorted(found, key=lambda f: (-f["masked_stores"], -f["gathers"], -f["masked_loads"], f["kernel"]))
