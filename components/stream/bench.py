"""Benchmark of the stream: ``kegon bench stream --particles N --steps S [--impl sph] [--json]``.

A dense block of N parcels (a simple cubic lattice of the default spacing: 32 neighbours within r_e)
either rests on the floor of an analytic tank (``--scene resting``, the default for sph: the
boundary treatment is exercised on its floor and walls) or falls freely in a tank, two block heights above its floor
(``--scene falling``, the default for ballistic parcels, which would otherwise pile up on the floor).
S full steps (boundaries, removal, neighbour search, density, forces, integration, classification)
at dt = min(max_dt(), 5 ms). Prints the median seconds per step, parcel-steps per second, mean
neighbours and peak memory (max RSS of the process, numba and numpy included).
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import sys
import time

import numpy as np


def _block(n: int, spacing: float):
    nx = max(1, round(n ** (1.0 / 3.0)))
    ny = nx
    nz = max(1, int(np.ceil(n / (nx * ny))))
    idx = np.stack(np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij"), -1)
    pos = (idx.reshape(-1, 3)[:n] + 0.5) * spacing
    return pos, (nx * spacing, ny * spacing, nz * spacing)


def _scene(particles: int, spacing: float, scene: str):
    """(positions, terrain): a block of parcels resting in a tank, or falling in one from two block heights."""
    from .standin import BoxCavity

    pos, size = _block(particles, spacing)
    if scene == "resting":
        return pos, BoxCavity(size=(size[0], size[1], 2 * size[2]))
    margin = 5.0  # the block 5 m from the side walls of the tank
    solid = BoxCavity(size=(size[0] + 2 * margin, size[1] + 2 * margin, 4 * size[2]))
    return pos + np.array([margin, margin, 2 * size[2]]), solid


def run(
    particles: int,
    steps: int,
    impl: str = "sph",
    threads: int | None = None,
    warmup: int = 2,
    scene: str | None = None,
    max_step: float = 0.005,
) -> dict:
    import numba

    from kegon.framework.core import Context

    from . import BallisticStream, SPHStream

    if threads:
        numba.set_num_threads(threads)
    cls = SPHStream if impl == "sph" else BallisticStream
    scene = scene or ("resting" if impl == "sph" else "falling")
    params = cls.Parameters(flow_rate=0.0, max_particles=max(particles, 1))
    pos, solid = _scene(particles, params.spacing, scene)
    comp = cls(params, "bench")
    comp.setup(Context("bench", np.random.default_rng(0), window=0.01, inputs={"solid": solid}))
    comp.add_particles(pos)
    times = []
    t = 0.0
    for k in range(warmup + steps):
        if k == warmup:
            phases0 = comp.timings()
        dt = min(comp.max_dt() or max_step, max_step)
        start = time.perf_counter()
        comp.do_step(t, dt)
        elapsed = time.perf_counter() - start
        t += dt
        if k >= warmup:
            times.append(elapsed)
    diag = comp.diagnostics()
    median = statistics.median(times)
    peak_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {
        "impl": impl,
        "scene": scene,
        "particles": int(comp.present),
        "steps": steps,
        "threads": numba.get_num_threads(),
        "seconds_per_step_median": median,
        "seconds_per_step_min": min(times),
        "particle_steps_per_second": comp.present / median,
        "mean_neighbours": diag["mean_neighbours"],
        "us_per_particle_step": 1e6 * median / max(comp.present, 1),
        "ns_per_pair": 1e9 * median / max(comp.present * diag["mean_neighbours"], 1.0),
        "phase_mean_s": {k: (v - phases0.get(k, 0.0)) / steps for k, v in comp.timings().items()},
        "peak_memory_mb": peak_kib / 1024.0,
        "density_error_max": diag["density_error_max"],
        "state_bytes_per_particle": sum(
            getattr(comp, a).itemsize * (getattr(comp, a).size // max(comp.present, 1))
            for a in ("pos", "vel", "acc", "rho", "cls", "ids")
        ),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="kegon bench stream", description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, default=262_144)
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--impl", choices=("sph", "ballistic"), default="sph")
    ap.add_argument(
        "--scene",
        choices=("resting", "falling"),
        default=None,
        help="resting block (default for sph) or falling block (default for ballistic)",
    )
    ap.add_argument("--threads", type=int, default=None, help="numba threads (default: all)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args(argv)
    result = run(args.particles, args.steps, args.impl, args.threads, scene=args.scene)
    if args.json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            print(f"{key:28s} {value:.4g}" if isinstance(value, float) else f"{key:28s} {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
