"""Speed of the basin-rock solid: occupancy on a grid and signed-distance queries at points.

    python -m kegon.components.terrain.bench [--grid 80] [--points 262144] [--repeats 9] [--json]

Prints the median wall time of each query over the repeats (after one warm-up call that compiles
or loads the numba kernels), and the number of numba threads used.
"""

from __future__ import annotations

import argparse
import json

import numba
import numpy as np

from kegon.framework.bench import median_seconds
from kegon.framework.core import Context, Grid

from . import BasinRockTerrain


def _median_ms(fn, repeats: int) -> float:
    return 1e3 * median_seconds(fn, repeats)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="kegon bench terrain", description=__doc__.splitlines()[0])
    parser.add_argument("--grid", type=int, default=80, help="cells per axis of the occupancy grid")
    parser.add_argument("--points", type=int, default=262144, help="points per signed-distance query")
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)

    terrain = BasinRockTerrain()
    terrain.setup(Context("terrain", np.random.default_rng(0), 0.01))
    solid = terrain.get_outputs()["solid"]
    grid = Grid.over_box(solid.lo, solid.hi, (args.grid,) * 3)
    rng = np.random.default_rng(1)
    uniform = rng.uniform(solid.lo, solid.hi, size=(args.points, 3))
    # a stream-like cloud of points: a sheet along the wall face from the lip to the pool
    near = np.column_stack(
        [
            rng.uniform(solid.lip[0], solid.lip[0] + 30.0, args.points),
            rng.uniform(0.3 * solid.hi[1], 0.7 * solid.hi[1], args.points),
            rng.uniform(solid.pool_level, solid.lip[2], args.points),
        ]
    )
    buffers = (np.empty(args.points), np.empty((args.points, 3)))
    result = {
        "threads": numba.get_num_threads(),
        f"occupancy_{args.grid}^3_ms": _median_ms(lambda: solid.occupancy(grid), args.repeats),
        f"signed_distance_{args.points}_uniform_ms": _median_ms(
            lambda: solid.signed_distance(uniform, out=buffers), args.repeats
        ),
        f"signed_distance_{args.points}_near_fall_ms": _median_ms(
            lambda: solid.signed_distance(near, out=buffers), args.repeats
        ),
    }
    if args.json:
        print(json.dumps(result))
    else:
        width = max(len(k) for k in result)
        for key, value in result.items():
            print(f"{key:<{width}}  {value:10.2f}" if isinstance(value, float) else f"{key:<{width}}  {value:>10}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
