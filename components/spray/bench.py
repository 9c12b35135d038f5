"""Benchmark of spray.drag-particles: ``kegon bench spray --particles N --steps S [--json]``.

The scene: an 80³ cloud grid over a 160 m box with a swirling air velocity field, a floor plane as the
terrain (grid-sampled signed distance), N droplets filled at the start, and each step a trickle of new
isolated particles (1 % of N droplets) shed into the full capacity (cap policy drop-oldest), so the
step does generation, drag with trilinear air sampling and the point-implicit exchange with the air,
removal, compaction and the deposit. By default
the sources are spread uniformly over the box (8 droplets each, stored together): memory access is far
less coherent than in real spray, so this is a pessimistic case; ``--sources sheet`` puts them in a
falling sheet 10 m x 40 m x 140 m instead.
The time per step covers set_inputs + do_step + get_outputs of the ports the cloud reads (as a coupled
window asks for them: the droplets' float32 copies are built only for frames); the median over the steps
is reported, with the CPU time of the process (all threads) and the load average, since the machine may
be shared.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import numba
import numpy as np

from kegon.framework.core import Context, Grid

from . import DragParticleSpray

CLOUD_READS = ("spray_count", "spray_velocity", "spray_drag")  # the spray's ports a coupled window exchanges


class _Floor:
    """A floor plane standing in for the terrain."""

    def __init__(self, lo, hi, floor):
        self.lo, self.hi = np.asarray(lo, float), np.asarray(hi, float)
        self.lip = np.array([self.lo[0], 0.5 * (self.lo[1] + self.hi[1]), self.hi[2]])
        self.pool_level = -math.inf
        self.floor = floor
        self.floor_level, self.wall_face_x, self.rock = float(floor), float(self.lo[0]), None

    def signed_distance(self, points):
        normal = np.zeros_like(points)
        normal[:, 2] = 1.0
        return points[:, 2] - self.floor, normal


def _air(grid: Grid) -> np.ndarray:
    x, y, z = np.meshgrid(grid.centers(0), grid.centers(1), grid.centers(2), indexing="ij")
    c = 0.5 * (np.asarray(grid.lo) + grid.hi)
    return np.stack([-(y - c[1]) * 0.05 + 2.0, (x - c[0]) * 0.05, 0.5 * np.sin(z / 20.0)], -1).astype(np.float32)


def _sources(rng, ids, lo, hi, layout="uniform"):
    """Isolated particles: spread over the box, or in a falling sheet 10 m thick and 40 m wide."""
    n = len(ids)
    if layout == "sheet":
        position = rng.uniform(lo + (10.0, 60.0, 10.0), lo + (20.0, 100.0, 150.0), (n, 3))
    else:
        position = rng.uniform(lo + 10.0, hi - 10.0, (n, 3))
    # 8 kg: the paper-scale stream's 0.2 m parcels, so that the droplets' push on the air is of that scale
    return {
        "isolated_id": ids,
        "isolated_position": position,
        "isolated_velocity": rng.normal(0.0, 5.0, (n, 3)),
        "isolated_mass": np.full(n, 8.0),
    }


def _make(particles: int, k: int, grid_n: int, dt: float, seed: int) -> tuple[DragParticleSpray, Grid]:
    """The spray over a 160 m box of grid_n³ voxels with a floor, k droplets per shed parcel."""
    grid = Grid.over_box((0.0, 0.0, 0.0), (160.0, 160.0, 160.0), (grid_n,) * 3)
    spray = DragParticleSpray(
        DragParticleSpray.Parameters(droplets_per_particle=k, max_particles=particles, lifetime=1e6), "spray"
    )
    solid = _Floor(np.asarray(grid.lo), grid.hi, 1.0)
    spray.setup(Context("spray", np.random.default_rng(seed), dt, inputs={"cloud_grid": grid, "solid": solid}))
    return spray, grid


def run(
    particles: int, steps: int, grid_n: int = 80, dt: float = 0.002, seed: int = 0, layout: str = "uniform"
) -> dict:
    k = 8
    spray, grid = _make(particles, k, grid_n, dt, seed)
    lo, hi = np.asarray(grid.lo), grid.hi
    rng = np.random.default_rng(seed + 1)
    air = _air(grid)
    next_id = 0

    def inputs(m):
        nonlocal next_id
        ids = np.arange(next_id, next_id + m, dtype=np.int64)
        next_id += m
        return {**_sources(rng, ids, lo, hi, layout), "air_velocity": air}

    t0 = time.perf_counter()
    spray.set_inputs(inputs(math.ceil(particles / k)))
    spray.do_step(0.0, dt)
    spray.get_outputs()
    first = time.perf_counter() - t0  # includes loading (or compiling) the kernels

    trickle = max(1, particles // (100 * k))
    step_s, cpu_s, do_s, out_s, present = [], [], [], [], []
    load_before = os.getloadavg()[0]
    for j in range(steps):
        values = inputs(trickle)
        cpu = time.process_time()
        a = time.perf_counter()
        spray.set_inputs(values)
        spray.do_step((j + 1) * dt, dt)
        b = time.perf_counter()
        spray.get_outputs(CLOUD_READS)
        c = time.perf_counter()
        cpu_s.append(time.process_time() - cpu)
        step_s.append(c - a)
        do_s.append(b - a)
        out_s.append(c - b)
        present.append(spray.n)
    d = spray.diagnostics()
    return {
        "particles": particles,
        "steps": steps,
        "grid": [grid_n] * 3,
        "dt_s": dt,
        "sources": layout,
        "threads": numba.get_num_threads(),
        "first_step_s": first,
        "median_step_s": float(np.median(step_s)),
        "min_step_s": float(np.min(step_s)),
        "max_step_s": float(np.max(step_s)),
        "median_do_step_s": float(np.median(do_s)),
        "median_get_outputs_s": float(np.median(out_s)),
        "median_cpu_step_s": float(np.median(cpu_s)),
        "load_average_1min": [load_before, os.getloadavg()[0]],
        "mean_present": float(np.mean(present)),
        "shed_per_step": trickle * k,
        "diagnostics": d,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="kegon bench spray", description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, default=262_144, help="droplet count (and capacity)")
    parser.add_argument("--steps", type=int, default=50, help="timed steps")
    parser.add_argument("--grid", type=int, default=80, help="cells per axis of the cloud grid")
    parser.add_argument("--dt", type=float, default=0.002, help="step [s]")
    parser.add_argument(
        "--sources",
        choices=["uniform", "sheet"],
        default="uniform",
        help="isolated particles spread over the box (pessimistic) or in a falling sheet",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    result = run(args.particles, args.steps, args.grid, args.dt, layout=args.sources)
    if args.json:
        print(json.dumps(result))
        return 0
    rows = [
        ("particles", f"{result['particles']:,}"),
        ("grid", "x".join(map(str, result["grid"]))),
        ("sources", result["sources"]),
        ("steps timed", result["steps"]),
        ("numba threads", result["threads"]),
        ("first step (load/compile) [s]", f"{result['first_step_s']:.3f}"),
        ("median step [ms]", f"{1e3 * result['median_step_s']:.2f}"),
        ("  of which do_step [ms]", f"{1e3 * result['median_do_step_s']:.2f}"),
        ("  of which get_outputs [ms]", f"{1e3 * result['median_get_outputs_s']:.2f}"),
        ("median CPU time per step, all threads [ms]", f"{1e3 * result['median_cpu_step_s']:.2f}"),
        ("load average (1 min) before / after", "{:.2f} / {:.2f}".format(*result["load_average_1min"])),
        ("min / max step [ms]", f"{1e3 * result['min_step_s']:.2f} / {1e3 * result['max_step_s']:.2f}"),
        ("mean droplets present", f"{result['mean_present']:,.0f}"),
        ("droplets shed per step", result["shed_per_step"]),
    ]
    width = max(len(r[0]) for r in rows)
    for name, value in rows:
        print(f"{name:<{width}}  {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
