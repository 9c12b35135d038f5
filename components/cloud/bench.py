"""``kegon bench cloud``: time the Stable Fluids cloud on a synthetic waterfall scene.

    kegon bench cloud --grid 80 --steps 10 --pressure mgpcg [--json]
    kegon bench cloud --all-solvers [--grids 40 80 128]     # each pressure solver: time, iterations, residual
    kegon bench cloud --scaling [--grids 40 80 128]         # the step per voxel on each grid

The scene (built here, so the benchmark needs no other component): a 200 x 100 x 100 m box with the
wall at low x, a floor slab, and a rock block in front of the basin; spray rising at the foot of the
fall and an upward buoyancy near the ground. Steps of 0.05 s (the scheduler's window). Medians of the
per-step wall time are reported (the first steps, which compile or load the kernels, are excluded).
"""

from __future__ import annotations

import os

# On a shared machine OpenMP's default busy-waiting makes every parallel launch wait for a descheduled
# thread (several times slower under load). Set before
# numba starts its OpenMP pool; an explicit setting in the environment wins.
os.environ.setdefault("OMP_WAIT_POLICY", "passive")

import argparse
import json
import statistics
import sys
import time

import numba
import numpy as np

from kegon.framework.core import Context, Grid

from . import StableFluidsCloud


class BenchTerrain:
    """Wall (x < 10 m), floor (z < 8 m) and a rock block (x 120..150 m, z < 40 m), in 200 x 100 x 100 m."""

    def __init__(self):
        self.lo = np.array([0.0, 0.0, 0.0])
        self.hi = np.array([200.0, 100.0, 100.0])
        self.lip = np.array([10.0, 50.0, 95.0])
        self.pool_level = 8.0

    def _solid(self, x, y, z):
        return (x < 10.0) | (z < 8.0) | ((x > 120.0) & (x < 150.0) & (z < 40.0))

    def occupancy(self, grid: Grid) -> np.ndarray:
        x, y, z = np.meshgrid(*(grid.centers(a) for a in range(3)), indexing="ij")
        return self._solid(x, y, z)

    def sdf_on(self, grid: Grid) -> np.ndarray:  # not used by the cloud; a crude stand-in
        return np.where(self.occupancy(grid), -1.0, 1.0)

    def signed_distance(self, points):
        d = np.where(self._solid(*np.asarray(points).T), -1.0, 1.0)
        return d, np.zeros((len(d), 3))

    def mesh(self):
        return np.zeros((0, 3)), np.zeros((0, 3), int)


def scene_inputs(grid: Grid) -> dict[str, np.ndarray]:
    """Spray at the foot of the fall (rising, blown forward) and buoyancy near the ground."""
    x, y, z = np.meshgrid(*(grid.centers(a) for a in range(3)), indexing="ij")
    spray = (x > 10) & (x < 40) & (np.abs(y - 50) < 15) & (z > 8) & (z < 30)
    count = np.where(spray, 4.0, 0.0).astype(np.float32)
    velocity = np.zeros((*grid.shape, 3), np.float32)
    velocity[spray] = (6.0, 0.0, 3.0)
    buoyancy = np.where(z < 40, 0.05, 0.0).astype(np.float32)
    return {"spray_count": count, "spray_velocity": velocity, "buoyancy": buoyancy}


def make(n: int, **params) -> StableFluidsCloud:
    comp = StableFluidsCloud(StableFluidsCloud.Parameters(grid=(n, n, n), **params), "cloud")
    comp.setup(Context(name="cloud", rng=np.random.default_rng(0), window=0.05, inputs={"solid": BenchTerrain()}))
    return comp


def run_steps(n: int, steps: int, warmup: int = 2, dt: float = 0.05, **params) -> dict:
    comp = make(n, **params)
    values = scene_inputs(comp.grid)
    times, diags = [], []
    comp.compile()
    for k in range(warmup + steps):
        if k == warmup:
            phases0 = comp.timings()
        comp.set_inputs(values)
        start = time.perf_counter()
        comp.do_step(k * dt, dt)
        comp.get_outputs()
        elapsed = time.perf_counter() - start
        if k >= warmup:
            times.append(elapsed)
            diags.append(comp.diagnostics())
    return {
        "grid": n,
        "steps": steps,
        "pressure": comp.params.pressure_solver,
        "advection": comp.params.advection,
        "median_step_s": statistics.median(times),
        "min_step_s": min(times),
        "median_pressure_iterations": statistics.median(d["pressure_iterations"] for d in diags),
        "max_pressure_residual": max(d["pressure_residual"] for d in diags),
        "max_divergence": max(d["max_divergence"] for d in diags),
        "cloud_mass": diags[-1]["cloud_mass"],
        "ns_per_voxel": 1e9 * statistics.median(times) / comp.density.size,
        "phase_mean_s": {k: (v - phases0.get(k, 0.0)) / steps for k, v in comp.timings().items()},
    }


def solver_table(grids, tol: float, caps: dict[str, int], repeats: int) -> list[dict]:
    """Each solver on the same right-hand side (a step of the scene, from φ = 0): time, iterations, residual."""
    rows = []
    for n in grids:
        comp = make(n)
        values = scene_inputs(comp.grid)
        for k in range(3):  # a developed flow: the rhs of the next projection
            comp.set_inputs(values)
            comp.do_step(k * 0.05, 0.05)
        comp.set_inputs(values)
        rhs = comp.projector.divergence_rhs(comp.faces).copy()
        poisson = comp.projector.poisson
        for method, cap in caps.items():
            times, result = [], None
            for _ in range(repeats):
                x = np.zeros_like(rhs)
                start = time.perf_counter()
                result = poisson.solve(method, rhs, x, tol, cap)
                times.append(time.perf_counter() - start)
            rows.append(
                {
                    "grid": n,
                    "solver": method,
                    "median_s": statistics.median(times),
                    "iterations": result.iterations,
                    "residual": result.residual,
                    "converged": result.converged,
                    "cap": cap,
                }
            )
    return rows


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="kegon bench cloud", description=__doc__.splitlines()[0])
    ap.add_argument("--grid", type=int, default=80, help="voxels per axis (default 80)")
    ap.add_argument("--steps", type=int, default=10, help="timed steps (default 10)")
    ap.add_argument("--pressure", default="mgpcg", choices=["jacobi", "sor", "cg", "mgpcg"])
    ap.add_argument("--advection", default="semi-lagrangian", choices=["semi-lagrangian", "maccormack"])
    ap.add_argument("--tolerance", type=float, default=1e-5, help="relative pressure residual")
    ap.add_argument("--max-iterations", type=int, default=1000, help="pressure iteration cap")
    ap.add_argument("--all-solvers", action="store_true", help="table of every pressure solver")
    ap.add_argument("--grids", type=int, nargs="+", default=[40, 80, 128], help="grids of --all-solvers and --scaling")
    ap.add_argument("--scaling", action="store_true", help="the step on each of --grids: ns per voxel")
    ap.add_argument("--repeats", type=int, default=3, help="repeats of each solve in --all-solvers")
    ap.add_argument("--threads", type=int, default=None, help="numba threads (default: all)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    return ap


def _all_solvers(args, threads: int) -> None:
    caps = {"jacobi": 5000, "sor": 2000, "cg": 2000, "mgpcg": 200}
    make(8).do_step(0.0, 0.05)  # compile outside the timings
    rows = solver_table(args.grids, args.tolerance, caps, args.repeats)
    if args.json:
        print(json.dumps({"tolerance": args.tolerance, "threads": threads, "solvers": rows}))
        return
    print(
        f"pressure solvers, relative tolerance {args.tolerance:g}, from φ = 0, {threads} threads "
        f"(median of {args.repeats})"
    )
    print(f"{'grid':>6} {'solver':>8} {'time [s]':>10} {'iterations':>11} {'residual':>10}  converged")
    for r in rows:
        print(
            f"{r['grid']:>5}³ {r['solver']:>8} {r['median_s']:>10.4f} {r['iterations']:>11d} "
            f"{r['residual']:>10.2e}  {'yes' if r['converged'] else 'no (cap ' + str(r['cap']) + ')'}"
        )


def _steps(args, n: int) -> dict:
    return run_steps(
        n,
        args.steps,
        pressure_solver=args.pressure,
        advection=args.advection,
        pressure_tolerance=args.tolerance,
        pressure_max_iterations=args.max_iterations,
    )


def _scaling(args, threads: int) -> None:
    rows = [_steps(args, n) for n in args.grids]
    if args.json:
        print(json.dumps({"threads": threads, "scaling": rows}))
        return
    print(f"cloud.stable-fluids, {args.advection}, pressure {args.pressure}, {threads} threads")
    print(f"{'grid':>6} {'median step [s]':>16} {'ns per voxel':>13} {'iterations':>11}")
    for r in rows:
        print(
            f"{r['grid']:>5}³ {r['median_step_s']:>16.4f} {r['ns_per_voxel']:>13.1f} "
            f"{r['median_pressure_iterations']:>11.0f}"
        )


def _one_grid(args, threads: int) -> None:
    result = _steps(args, args.grid)
    result["threads"] = threads
    if args.json:
        print(json.dumps(result))
        return
    print(
        f"cloud.stable-fluids {args.grid}³, {args.advection}, pressure {args.pressure} "
        f"(tolerance {args.tolerance:g}), {args.steps} steps, {threads} threads"
    )
    print(f"  median step      {result['median_step_s']:.4f} s   (min {result['min_step_s']:.4f} s)")
    print(
        f"  pressure         {result['median_pressure_iterations']:.0f} iterations (median), "
        f"residual ≤ {result['max_pressure_residual']:.2e}"
    )
    print(f"  max |div u|      {result['max_divergence']:.2e} s-1 after projection")
    print(f"  per voxel        {result['ns_per_voxel']:.1f} ns (median step / voxels)")
    print("  phases (mean s)  " + ", ".join(f"{k} {v:.4f}" for k, v in result["phase_mean_s"].items()))


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.threads:
        numba.set_num_threads(args.threads)
    threads = numba.get_num_threads()
    if args.all_solvers:
        _all_solvers(args, threads)
    elif args.scaling:
        _scaling(args, threads)
    else:
        _one_grid(args, threads)
    return 0


if __name__ == "__main__":
    sys.exit(main())
