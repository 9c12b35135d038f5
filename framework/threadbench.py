"""``kegon bench threads``: one kernel thread against two, the measurement behind numerics' thresholds.

For a memory-streaming kernel (``numerics.cg_step``: x += a p, r -= a q and |r|²) and a 7-point stencil
sweep (``numerics.jacobi_sweep`` in float32), at several sizes: the median time of ``--calls`` calls on
one thread and split in two chunks on the kernel threads (:func:`kegon.framework.workers.run_chunks`,
what a threaded kernel does above its threshold), and the cost of handing over a chunk (a two-chunk
call on 64 items). Where two threads win is where ``numerics.STREAMING_FROM`` and ``STENCIL_FROM`` belong.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from .bench import median_seconds
from .numerics import cg_step, jacobi_sweep
from .workers import run_chunks


def _one_and_two(kernel, rows: int, args: tuple, calls: int) -> tuple[float, float]:
    """Median µs of the kernel's rows on one thread, then in two chunks on two."""
    build = kernel.build
    one = median_seconds(lambda: build(0, rows, *args), calls)
    two = median_seconds(lambda: run_chunks(build, [0, rows // 2, rows], args), calls)
    return 1e6 * one, 1e6 * two


def run(calls: int = 300) -> dict:
    rng = np.random.default_rng(0)
    small = tuple(np.zeros(64) for _ in range(4))
    handoff = 1e6 * median_seconds(lambda: run_chunks(cg_step.build, [0, 32, 64], (*small, 0.0)), calls)
    streaming = {}
    for n in (100_000, 300_000, 550_000, 1_000_000):
        arrays = tuple(rng.random(n) for _ in range(4))
        streaming[n] = _one_and_two(cg_step, n, (*arrays, 1e-9), calls)
    stencil = {}
    for side in (42, 52, 66, 82):
        a = rng.random((side, side, side)).astype(np.float32)
        c = np.float32(0.2)
        stencil[a.size] = _one_and_two(jacobi_sweep, side - 2, (a, a.copy(), 0.1 * a, c, c, c, np.zeros_like(a)), calls)
    return {"handoff_us": handoff, "streaming_us": streaming, "stencil_us": stencil}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="kegon bench threads", description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=300, help="calls per median")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args(argv)
    result = run(args.calls)
    if args.json:
        keyed = {k: {str(n): v for n, v in d.items()} if isinstance(d, dict) else d for k, d in result.items()}
        print(json.dumps(keyed))
        return 0
    print(f"two-chunk call on 64 items (the handover): {result['handoff_us']:.1f} µs")
    for name in ("streaming", "stencil"):
        for n, (one, two) in result[f"{name}_us"].items():
            print(f"{name:9s} {n:>9,} items: one thread {one:7.1f} µs, two {two:7.1f} µs")
    return 0
