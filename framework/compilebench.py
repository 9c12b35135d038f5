"""``kegon bench compile [SCENARIO]``: how long a fresh install waits for a scene's kernels.

Each round sets the scene up and compiles its kernels (what ``kegon run`` does before its first window)
in a new process whose numba cache is a new, empty directory, as on a fresh install; then once more in
another new process on the cache that round filled, as every later run starts. Printed per round: the
wait before the first window (the figure ``kegon run`` prints as "kernels ready in"), by component,
and the kernels compiled in the run's process; then the medians. The warm round must compile nothing:
a kernel it compiles is one numba's cache cannot keep, and the bench names it.

By default the run compiles as ``kegon run`` does, part of it in a second process (``compilefork``),
whose compilations this process does not see; ``--one-process`` compiles everything in the run's
process (``KEGON_COMPILE_FORK=0``): slower, but every kernel is timed, and the slowest are listed.
``--asm`` (one process too) also reads the machine code of every kernel the cold round compiled and
lists those with masked stores or loads, gathers or divisions (:mod:`.machinecode`).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence

from .bench import NO_OUTPUT
from .core import ScenarioError, SimulationError
from .text import first_paragraph


def _child(scenario: str | None, overrides: Sequence[str], asm: bool = False) -> dict:
    """In the bench's child process: set up and compile, as a run does before its first window."""
    from . import api
    from .output import compile_line
    from .scheduler import Simulation

    setup = api.load(scenario, [*overrides, *NO_OUTPUT])
    sim = Simulation(setup.scenario, setup.plan, fork_compile=True)  # as kegon run (off: KEGON_COMPILE_FORK=0)
    try:
        sim.setup()
        sim.compile_kernels()
        compiled = [(c.kernel, c.seconds) for c in sim.compilations]
        found = None
        if asm:
            from .machinecode import scan

            found = scan()
        return {
            "ready_s": sim.compile_total,
            "line": compile_line(sim),  # as kegon run prints it
            "by_component": dict(sim.compile_wall),
            "compiled_aside": sim.compiled_aside,
            "kernels_compiled": len(compiled),
            "kernels": sorted({k for k, _ in compiled}),
            "slowest": sorted(compiled, key=lambda kc: -kc[1])[:12],
            "machine_code": found,
        }
    finally:
        sim.close()


def _round(scenario: str | None, overrides: Sequence[str], cache: str, one_process: bool, asm: bool = False) -> dict:
    """One child process on the numba cache directory ``cache``; its result, and its wall time from start."""
    env = {**os.environ, "NUMBA_CACHE_DIR": cache}
    if one_process:
        env["KEGON_COMPILE_FORK"] = "0"
    arg = json.dumps({"scenario": scenario, "overrides": list(overrides), "asm": asm})
    t0 = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "kegon.framework.compilebench", "--child", arg],
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    process_s = time.perf_counter() - t0
    if done.returncode != 0:
        tail = "\n".join(done.stderr.strip().splitlines()[-12:])
        raise SimulationError(f"bench compile: the compiling process failed (exit {done.returncode}):\n{tail}")
    result = json.loads(done.stdout.strip().splitlines()[-1])
    result["process_s"] = process_s  # the interpreter's start and the imports included
    return result


def run(
    scenario: str | None = None,
    rounds: int = 3,
    overrides: Sequence[str] = (),
    one_process: bool = False,
    say=None,
    asm: bool = False,
) -> dict:
    """``rounds`` cold compiles, each followed by a warm start on its cache (module docstring); with
    ``asm`` in one process, and the cold rounds read the compiled machine code."""
    from numba import config

    from . import api

    if config.DISABLE_JIT:  # type: ignore[attr-defined]
        raise ScenarioError("bench compile: NUMBA_DISABLE_JIT=1 is set, so nothing would compile; unset it")
    name = api.load(scenario, [*overrides, *NO_OUTPUT]).scenario.name  # a bad scenario or override: reported here
    if say is not None:
        say(f"compile {name}: {rounds} round(s), each a cold compile in a new process and a warm start after it")
    cold, warm = [], []
    one_process = one_process or asm  # what a second process compiled, this one cannot inspect
    for r in range(rounds):
        with tempfile.TemporaryDirectory(prefix="kegon-numba-cache-") as cache:
            cold.append(_round(scenario, overrides, cache, one_process, asm))
            warm.append(_round(scenario, overrides, cache, one_process))
        if say is not None:
            c, w = cold[-1], warm[-1]
            here = f"{c['kernels_compiled']} compiled here"
            say(f"  round {r + 1}/{rounds}: {c['line']}; {here}; warm {w['ready_s']:.1f} s")
    return {
        "scenario": name,
        "rounds": rounds,
        "one_process": one_process,
        "cold_ready_s": [c["ready_s"] for c in cold],
        "cold_median_s": statistics.median(c["ready_s"] for c in cold),
        "cold_min_s": min(c["ready_s"] for c in cold),
        "warm_ready_s": [w["ready_s"] for w in warm],
        "warm_median_s": statistics.median(w["ready_s"] for w in warm),
        "warm_kernels_compiled": max(w["kernels_compiled"] for w in warm),
        "not_cached": sorted({k for w in warm for k in w["kernels"]}),
        "machine_code": cold[0]["machine_code"],
        "cold": cold,
        "host": _host(),
    }


def _host() -> dict:
    import llvmlite.binding as llvm
    import numba

    return {
        "cpu": llvm.get_host_cpu_name(),
        "cpus": os.cpu_count(),
        "numba": numba.__version__,
        "load_average_1min": os.getloadavg()[0],
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="kegon bench compile", description=first_paragraph(__doc__))
    ap.add_argument("scenario", nargs="?", default=None, help="scenario file (default: the built-in scene)")
    ap.add_argument("--rounds", type=int, default=3, help="cold compiles, each from an empty cache (default 3)")
    ap.add_argument("--one-process", action="store_true", help="no second compiling process; every kernel timed")
    ap.add_argument("--asm", action="store_true", help="list the kernels whose machine code has masked stores, etc.")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="PATH=VALUE")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    a = ap.parse_args(argv)
    if a.rounds < 1:
        ap.error(f"--rounds must be at least 1, not {a.rounds}")
    say = None if a.json else (lambda line: print(line, file=sys.stderr, flush=True))
    r = run(a.scenario, a.rounds, a.overrides, a.one_process, say, a.asm)
    if a.json:
        print(json.dumps(r, indent=2))
        return 0
    h = r["host"]
    print(
        f"compile {r['scenario']} ({'one process' if r['one_process'] else 'as kegon run'}; {h['cpu']}, "
        f"{h['cpus']} CPUs, numba {h['numba']}): kernels ready in {r['cold_median_s']:.1f} s cold "
        f"(median of {r['rounds']}; fastest {r['cold_min_s']:.1f} s), {r['warm_median_s']:.1f} s warm"
    )
    slowest = max(r["cold"], key=lambda c: c["kernels_compiled"])["slowest"]
    if r["one_process"] and slowest:
        print("  slowest kernels: " + ", ".join(f"{k} {s:.1f} s" for k, s in slowest[:8]))
    if r["machine_code"] is not None:
        _print_machine_code(r["machine_code"])
    if r["not_cached"]:
        print(f"  compiled again on a warm cache (numba cannot cache them): {', '.join(r['not_cached'])}")
    return 0


def _print_machine_code(found: list[dict]) -> None:
    kinds = ("masked_stores", "masked_loads", "gathers", "divisions")
    print(f"  machine code: {len(found)} kernel signature(s) with any of {', '.join(kinds)}")
    for f in found:
        what = ", ".join(f"{f[k]} {k.replace('_', ' ')}" for k in kinds if f[k])
        print(f"    {f['kernel']}: {what}")


if __name__ == "__main__":
    if sys.argv[1:2] == ["--child"]:  # a round's process (_round): its result as the last line of stdout
        spec = json.loads(sys.argv[2])
        print(json.dumps(_child(spec["scenario"], spec["overrides"], spec.get("asm", False))))
    else:
        sys.exit(main())
