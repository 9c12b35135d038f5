"""``kegon bench scene SCENARIO``: seconds per coupled window of a whole scene, by component.

The scene runs without output (no netCDF, rerun or checkpoints: pure compute plus the scheduler),
warms up (``--warmup`` windows, or ``--from RUN_DIR`` to start from a run's last checkpoint, e.g. a
stream that has filled), then times ``--steps`` windows. Printed: the median seconds per window, each
component's median, the scheduler's own overhead (window time minus the components' time), and how
long the calling thread waited for the other kernel threads after its own chunk (by kernel: chunks
of unequal work, or a thread slow to wake).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from . import api, workers
from .checkpoint import read_checkpoint
from .scheduler import Simulation
from .text import first_paragraph

# a bench's scene writes nothing: no netCDF, no rerun recording, no checkpoints
NO_OUTPUT = ("output.netcdf=false", "output.rerun=false", "output.checkpoint=false")


def bench_scene(
    scenario: str,
    steps: int,
    warmup: int = 3,
    overrides: Sequence[str] = (),
    start_from: str | None = None,
    progress: bool = True,
) -> dict:
    overrides = [*overrides, *NO_OUTPUT]
    state = None
    source: str | Path = scenario
    if start_from:
        state = read_checkpoint(start_from, flag="--from")  # plain arrays and JSON, checked against the manifest
        source = Path(start_from) / "scenario.yaml"
    # the run lasts exactly the bench's windows: time.end set like any other override
    time_cfg = api.load(source, overrides).scenario.time
    k0 = 0 if state is None else int(state["sim"]["k"])
    overrides.append(f"time.end={time_cfg.start + (k0 + warmup + steps) * time_cfg.window!r}")
    setup = api.load(source, overrides)
    sim = Simulation(setup.scenario, setup.plan)
    t0 = time.perf_counter()
    sim.setup()
    setup_s = time.perf_counter() - t0
    if state is not None:
        sim.set_state(state["sim"])
    for _ in range(warmup):
        sim.step_window()
    phases0 = {n: c.timings() for n, c in sim.components.items()}
    windows, per, overhead, waits = _time_windows(sim, steps, progress)
    med = statistics.median(windows)
    return {
        "scenario": setup.scenario.name,
        "window_s": setup.scenario.time.window,
        "steps": steps,
        "warmup": warmup,
        "setup_s": setup_s,
        "median_s_per_window": med,
        "components_median_s": {n: statistics.median(v) for n, v in per.items()},
        "scheduler_overhead_median_s": statistics.median(overhead),
        "scheduler_overhead_share": statistics.median(overhead) / med if med else 0.0,
        "phases_mean_s": _phase_means(sim, phases0, steps),
        "threaded_wait_s_per_window": sum(w[2] for w in waits.values()) / steps,
        "threaded_wait_by_kernel_s": {
            name: w[2] / steps for name, w in sorted(waits.items(), key=lambda kv: -kv[1][2]) if w[2] / steps >= 1e-4
        },
        "substeps_last": dict(sim.record.substeps),
        "diagnostics_last": {
            n: {k: v for k, v in d.items() if k in ("present", "iterations", "residual")}
            for n, d in sim.record.diagnostics.items()
        },
    }


def _time_windows(sim: Simulation, steps: int, progress: bool):
    """``steps`` windows timed: (wall [s] each, each component's wall per window, the scheduler's
    overhead per window, the threaded kernels' waits (:data:`.workers.WAITS`) over them all)."""
    windows: list[float] = []
    per: dict[str, list[float]] = {n: [] for n in sim.plan.step_order}
    overhead: list[float] = []
    waits: dict[str, list] = {}
    workers.WAITS = waits  # the kernels' chunks timed: where the other cores wait for the caller's
    try:
        for i in range(steps):
            t0 = time.perf_counter()
            rec = sim.step_window()
            wall = time.perf_counter() - t0
            windows.append(wall)
            for n in per:
                per[n].append(rec.wall.get(n, 0.0))
            overhead.append(wall - sum(rec.wall.values()))
            if progress:
                print(f"\r  window {i + 1}/{steps}: {wall:.3f} s", end="", file=sys.stderr)
    finally:
        workers.WAITS = None
    if progress:
        print(file=sys.stderr)
    return windows, per, overhead, waits


def median_seconds(fn, repeats: int) -> float:
    """The median wall time of ``repeats`` calls of ``fn()`` [s], after one untimed call (which may
    compile or load kernels)."""
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _phase_means(sim: Simulation, before: dict[str, dict[str, float]], steps: int) -> dict:
    """Each component's :meth:`timings` phases over the timed windows, in seconds per window."""
    return {
        n: {k: (v - before[n].get(k, 0.0)) / steps for k, v in c.timings().items()}
        for n, c in sim.components.items()
        if c.timings()
    }


def scene_main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="kegon bench scene", description=first_paragraph(__doc__))
    ap.add_argument("scenario", nargs="?", default=None, help="scenario file (default: the built-in scene)")
    ap.add_argument("--steps", type=int, default=10, help="timed windows")
    ap.add_argument("--warmup", type=int, default=3, help="windows before timing")
    ap.add_argument(
        "--from",
        dest="start_from",
        default=None,
        metavar="RUN_DIR",
        help="start from the last checkpoint of this run (its scenario is used)",
    )
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="PATH=VALUE")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    r = bench_scene(a.scenario, a.steps, a.warmup, a.overrides, a.start_from, progress=not a.json)
    if a.json:
        print(json.dumps(r, indent=2))
        return 0
    print(
        f"scene {r['scenario']}: {r['median_s_per_window']:.4f} s per {r['window_s'] * 1e3:g} ms window "
        f"(median of {r['steps']}, after {r['warmup']} warm-up; setup {r['setup_s']:.1f} s)"
    )
    for n, v in sorted(r["components_median_s"].items(), key=lambda kv: -kv[1]):
        print(
            f"  {n:<12} {v:.4f} s  {100 * v / r['median_s_per_window']:5.1f} %  substeps {r['substeps_last'].get(n, 1)}"
        )
    print(f"  {'scheduler':<12} {r['scheduler_overhead_median_s']:.4f} s  {100 * r['scheduler_overhead_share']:5.1f} %")
    top = ", ".join(f"{k} {1e3 * v:.2f}" for k, v in list(r["threaded_wait_by_kernel_s"].items())[:6])
    print(
        f"  threaded kernels: the calling thread waited {1e3 * r['threaded_wait_s_per_window']:.2f} ms a window"
        f" after its own chunk" + (f" (ms: {top})" if top else "")
    )
    return 0
