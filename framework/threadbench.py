"""``kegon bench threads``: one kernel thread against two, the measurement behind numerics' thresholds.

For a memory-streaming kernel (x += a p, r -= a q and |r|², CG's update) and a 7-point stencil sweep
(a Jacobi sweep in float32), at several sizes: the median time of ``--calls`` calls on one thread and
on two (:mod:`kegon.framework.workers`), and the cost of handing over a chunk (a two-chunk call on 64
items). Where two threads win is where ``numerics.STREAMING_FROM`` and ``STENCIL_FROM`` belong.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from .numerics import FAST, SUM, stencil7, threaded


@threaded(rows=lambda x, *_: x.size, reduce=SUM, fastmath=set(FAST), parallel_from=0)
def _update(r0, r1, x, r, p, q, alpha):
    x, r, p, q = x[r0:r1], r[r0:r1], p[r0:r1], q[r0:r1]
    acc = 0.0
    for n in range(x.size):
        x[n] += alpha * p[n]
        rn = r[n] - alpha * q[n]
        r[n] = rn
        acc += rn * rn
    return acc


@threaded(rows=lambda x, *_: x.shape[0] - 2, parallel_from=0)
def _sweep(r0, r1, x, b, inv_diag, c, out):
    _, py, pz = x.shape
    for i in range(r0 + 1, r1 + 1):
        for j in range(1, py - 1):
            for k in range(1, pz - 1):
                out[i, j, k] = inv_diag[i, j, k] * stencil7(b[i, j, k], x, i, j, k, c, c, c)


def _median_us(call, calls: int) -> float:
    call()
    times = []
    for _ in range(calls):
        t0 = time.perf_counter()
        call()
        times.append(time.perf_counter() - t0)
    return 1e6 * statistics.median(times)


def _one_and_two(kernel, work: int, args: tuple, calls: int) -> tuple[float, float]:
    """Median µs of ``kernel(work, *args)`` on one thread, then on two."""
    try:
        kernel.parallel_from = 10**18
        one = _median_us(lambda: kernel(work, *args), calls)
        kernel.parallel_from = 0
        return one, _median_us(lambda: kernel(work, *args), calls)
    finally:
        kernel.parallel_from = 0


def run(calls: int = 300) -> dict:
    rng = np.random.default_rng(0)
    x = np.zeros(64)
    handoff = _median_us(lambda: _update(64, x, x.copy(), x.copy(), x.copy(), 0.0), calls)
    streaming = {}
    for n in (100_000, 300_000, 550_000, 1_000_000):
        arrays = tuple(rng.random(n) for _ in range(4))
        streaming[n] = _one_and_two(_update, n, (*arrays, 1e-9), calls)
    stencil = {}
    for side in (42, 52, 66, 82):
        a = rng.random((side, side, side)).astype(np.float32)
        args = (a, a.copy(), 0.1 * a, np.float32(0.2), np.zeros_like(a))
        stencil[a.size] = _one_and_two(_sweep, a.size, args, calls)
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
