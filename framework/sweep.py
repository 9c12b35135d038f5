"""``kegon sweep FILE``: run the variants of a scenario's ``sweep:`` block on dask.distributed.

A LocalCluster by default; ``--scheduler ADDRESS`` uses an existing cluster, so the same command
runs on many machines. The runner is written against ``concurrent.futures.Executor``.

- Variants: every combination (``mode: grid``) or element-wise (``mode: zip``) of the swept values;
  each gets its own run directory ``<out>/<variant>/``. Every variant runs with the scenario's seed
  (``sweep.seeds: shared``), so that they differ only by what is swept; ``seeds: spawn`` gives each
  its own (SeedSequence.spawn), and sweeping ``seed`` itself repeats a variant with other draws.
- Components fed by nothing (sources, e.g. the stream) whose parameters are not swept are computed
  once and replayed in every variant (``sweep.replay: auto``); the runner says so. A source that
  receives static inputs which the sweep changes (the stream sees the terrain) is replayed only
  because its author declared, through ``sweep.replay``, that those changes do not reach it; with
  ``auto`` such a source is recomputed.
- A failed variant is reported and does not lose the others; a rerun skips completed variants.
- Output: ``measures.csv`` (the final value of every recorded 0-d scalar output per variant) and one
  PNG per measure against the first swept parameter, a line per value of the others.
"""

from __future__ import annotations

import argparse
import csv
import itertools
import json
import os
import re
import sys
import time
import traceback
from collections.abc import Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from . import api
from .core import DataKind, KegonError, ScenarioError
from .overrides import set_dotted
from .rundir import name_problem
from .scenario import SweepConfig
from .text import first_paragraph


def _sweep_of(setup: api.Setup) -> SweepConfig:
    """The scenario's sweep: block; a ScenarioError when it has none."""
    sweep = setup.scenario.sweep
    if sweep is None:
        raise ScenarioError(f"{setup.source}: has no sweep: block (sweep: {{parameters: {{path: [values]}}}})")
    return sweep


def variants(setup: api.Setup) -> list[dict[str, Any]]:
    """The swept values of each variant, as {dotted path: value}."""
    sweep = _sweep_of(setup)
    paths = list(sweep.parameters)
    lists = [sweep.parameters[p] for p in paths]
    combos = zip(*lists) if sweep.mode == "zip" else itertools.product(*lists)
    return [dict(zip(paths, c)) for c in combos]


def variant_name(i: int, values: dict[str, Any]) -> str:
    """``v003-height=40.0-slope_deg=60``: a plain directory name (rundir.NAME_PATTERN); the index keeps
    names unique where characters are replaced."""
    parts = [f"{p.split('.')[-1]}={v}" for p, v in values.items()]
    text = re.sub(r"[^A-Za-z0-9._=-]", "_", "-".join(parts).replace(" ", ""))
    return f"v{i:03d}-{text}"[:100]


def _variant_dir(sweep_dir: Path, name: str) -> Path:
    problem = name_problem(name)
    run_dir = sweep_dir / name
    if problem or run_dir.resolve().parent != sweep_dir.resolve():
        raise ScenarioError(f"sweep: variant {problem or repr(name)}: it would not lie in {sweep_dir}")
    return run_dir


def replayed_sources(setup: api.Setup, swept: list[str]) -> list[str]:
    """Sources whose own parameters are not swept and whose static inputs the sweep leaves alone."""
    choice = _sweep_of(setup).replay
    if choice == "none":
        return []
    plan = setup.plan
    sources = plan.sources()
    if choice != "auto":
        unknown = [n for n in choice if n not in sources]
        if unknown:
            raise ScenarioError(
                f"sweep.replay: {', '.join(unknown)} are not sources (fed by nothing) of this "
                f"scenario; sources: {', '.join(sources) or 'none'}"
            )
        sources = list(choice)
    out = []
    for name in sources:
        if any(p.startswith(f"components.{name}.") for p in swept):
            continue
        static = {e.src for e in plan.inputs_of(name) if e.static}
        if choice == "auto" and any(p.startswith(f"components.{s}.") for s in static for p in swept):
            continue
        if not any(e.src == name and not e.static for e in plan.edges):
            continue  # nobody consumes it: replaying gains nothing
        out.append(name)
    return out


def _source_run(setup: api.Setup, sources: list[str]) -> dict:
    """The base scenario recording only the replayed sources: nothing else is built (output.record)."""
    data = setup.resolved()
    data.pop("sweep", None)
    data["name"] = f"{data['name']}-sources"
    consumed = sorted({f"{e.src}.{e.src_port}" for e in setup.plan.edges if e.src in sources and not e.static})
    data["output"].update({"record": list(sources), "exchange": consumed, "rerun": False})
    return data


def _variant_data(
    setup: api.Setup, values: dict[str, Any], seed: int, replay_dir: Path | None, sources: list[str]
) -> dict:
    data = setup.resolved()
    data.pop("sweep", None)
    for path, value in values.items():
        set_dotted(data, path.split("."), value)
    if "seed" not in values:
        data["seed"] = seed
    for name in sources:
        data["components"][name] = {
            "kind": data["components"][name]["kind"],
            "impl": "replay",
            "params": {"path": str(replay_dir), "component": name},
        }
    return data


def run_variant(data: dict, out: str, threads: int | None = None) -> dict:
    """Run one variant (in a worker process); never raises: failures come back as a status."""
    if threads:
        try:
            import numba

            numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]
        except Exception:  # a worker without numba threads still runs, only slower
            pass
    t0 = time.perf_counter()
    try:
        res = api.run(data, out=out, progress=False, force=True)
        return {"status": "completed", "wall_s": time.perf_counter() - t0, "measures": final_scalars(res)}
    except KegonError as exc:
        return {"status": "failed", "wall_s": time.perf_counter() - t0, "error": str(exc)}
    except Exception as exc:  # a bug in a component must not lose the other variants
        return {
            "status": "failed",
            "wall_s": time.perf_counter() - t0,
            "error": f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=5)}",
        }


def final_scalars(res: api.Results) -> dict[str, float]:
    """The last frame of every recorded 0-d scalar output, as {component.port: value}."""
    import netCDF4

    out: dict[str, float] = {}
    path = res.run_dir / "fields.nc"
    if not path.exists():
        return out
    with netCDF4.Dataset(path) as nc:
        for comp, grp in nc.groups.items():
            for name, var in grp.variables.items():
                if (
                    var.dimensions == ("time",)
                    and name != "time"
                    and getattr(var, "kegon_kind", "") == DataKind.SCALAR.value
                    and len(var)
                ):
                    out[f"{comp}.{name}"] = float(var[-1])
    return out


def make_executor(scheduler: str | None, workers: int) -> tuple[Executor, Any]:
    """(executor, handle to close): dask Client on an address, else a dask LocalCluster."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:  # dask is a dependency; fall back so that a broken install still sweeps
        return ProcessPoolExecutor(max_workers=workers), None
    if scheduler:
        client = Client(scheduler)
        return client.get_executor(), client
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0")
    client = Client(cluster)
    return client.get_executor(), (client, cluster)


def _close(handle) -> None:
    if handle is None:
        return
    for h in handle if isinstance(handle, tuple) else (handle,):
        h.close()


def sweep(
    source: str | Path,
    *,
    out: str | Path | None = None,
    overrides: Sequence[str] = (),
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool = True,
) -> Path:
    """Run every variant; returns the sweep directory holding measures.csv and the plots."""
    setup = api.load(source, list(overrides))
    values = variants(setup)
    swept = list(_sweep_of(setup).parameters)
    sweep_dir = Path(out) if out is not None else Path("runs") / f"{setup.scenario.name}-sweep"
    sweep_dir.mkdir(parents=True, exist_ok=True)
    (sweep_dir / "sweep.yaml").write_text(yaml.safe_dump(setup.resolved(), sort_keys=False))
    say = (lambda msg: print(msg, file=sys.stderr)) if progress else (lambda msg: None)

    sources = replayed_sources(setup, swept)
    replay_dir = sweep_dir / "sources"
    if sources:
        _run_sources(setup, sources, replay_dir, progress, say)
    if _sweep_of(setup).seeds == "spawn":
        seeds = [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(setup.scenario.seed).spawn(len(values))]
    else:
        seeds = [setup.scenario.seed] * len(values)
    jobs: list[tuple[str, dict[str, Any], dict | None]] = []  # (name, swept values, scenario data or None: done)
    for i, vals in enumerate(values):
        name = variant_name(i, vals)
        run_dir = _variant_dir(sweep_dir, name)
        summary = run_dir / "summary.json"
        if summary.exists() and json.loads(summary.read_text()).get("status") == "completed":
            say(f"  {name}: already complete, skipped")
            jobs.append((name, vals, None))
            continue
        jobs.append((name, vals, _variant_data(setup, vals, seeds[i], replay_dir if sources else None, sources)))

    todo = [(n, v, d) for n, v, d in jobs if d is not None]
    results = _run_all(todo, sweep_dir, scheduler, workers, progress, say) if todo else {}
    rows = [_row(name, vals, results, sweep_dir) for name, vals, _ in jobs]
    write_table(sweep_dir / "measures.csv", rows)
    plot_measures(sweep_dir, rows, swept, setup)
    failed = [r["variant"] for r in rows if r["status"] != "completed"]
    say(f"{len(rows) - len(failed)} of {len(rows)} variants complete -> {sweep_dir / 'measures.csv'}")
    if failed:
        say(f"failed: {', '.join(failed)} (see their summary.json; rerun the sweep to retry only these)")
    return sweep_dir


def _run_sources(setup, sources: list[str], replay_dir: Path, progress: bool, say) -> None:
    """The components the sweep does not change, run once into ``replay_dir`` (reused when complete)."""
    say(f"computed once and replayed in every variant: {', '.join(sources)} (fed by nothing, not changed by the sweep)")
    summary = replay_dir / "summary.json"
    if summary.exists() and json.loads(summary.read_text())["status"] == "completed":
        say(f"  reusing {replay_dir}")
        return
    api.run(_source_run(setup, sources), out=replay_dir, progress=progress, force=True)


def _row(name: str, vals: dict[str, Any], results: dict, sweep_dir: Path) -> dict[str, Any]:
    """A variant's line of measures.csv: its swept values, status, final measures and first error line."""
    if name in results:
        r = results[name]
    else:  # complete before this sweep ran
        r = {"status": "completed", "measures": final_scalars(api.Results(sweep_dir / name))}
    error = (r.get("error") or "").splitlines()[0] if r.get("error") else ""
    return {"variant": name, **vals, "status": r["status"], **r.get("measures", {}), "error": error}


def _planned(data: dict, fallback: int) -> int:
    try:
        return api.load(data).scenario.time.n_windows
    except KegonError:  # the variant will fail and say why; its windows count for nothing
        return fallback


def _run_all(todo, sweep_dir: Path, scheduler, workers, progress: bool, say) -> dict[str, dict]:
    """Run the variants on the executor; with ``progress``, a bar of the windows done over all variants,
    what each running variant does (from its progress.json), and the dask dashboard's address."""
    n_workers = workers or max(1, min(len(todo), (os.cpu_count() or 1)))
    threads = max(1, (os.cpu_count() or 1) // n_workers)
    executor, handle = make_executor(scheduler, n_workers)
    results: dict[str, dict] = {}
    try:
        say(f"dask dashboard: {dashboard(handle)}")
        futures = {executor.submit(run_variant, d, str(sweep_dir / n), threads): n for n, v, d in todo}
        monitor = SweepMonitor(sweep_dir, {n: _planned(d, 1) for n, v, d in todo}, progress)
        pending = set(futures)
        while pending:
            done, pending = wait(pending, timeout=1.0, return_when=FIRST_COMPLETED)
            for fut in done:
                name = futures[fut]
                results[name] = fut.result()
                monitor.finished(name, results[name])
            monitor.poll()
        monitor.close()
    finally:
        _close(handle)
    return results


class SweepMonitor:
    """The sweep's progress bar (windows over every variant) and a line per variant's change of phase."""

    def __init__(self, sweep_dir: Path, planned: dict[str, int], enabled: bool):
        self.sweep_dir, self.planned, self.enabled = sweep_dir, planned, enabled
        self.seen: dict[str, dict] = {}
        self.done: set[str] = set()
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(
                total=sum(planned.values()),
                unit="window",
                desc=f"sweep ({len(planned)} variants)",
                file=sys.stderr,
                mininterval=0.5,
            )

    def _say(self, text: str) -> None:
        if self.bar is not None:
            self.bar.write(text, file=sys.stderr)

    def poll(self) -> None:
        from .liveprogress import read_progress

        for name in self.planned:
            if name in self.done:
                continue
            info = read_progress(self.sweep_dir / name)
            if info is None:
                continue
            before = self.seen.get(name, {})
            if info.get("phase") != before.get("phase"):
                if info["phase"] == "compiling":
                    self._say(f"  {name}: compiling kernels")
                elif info["phase"] == "running":
                    self._say(
                        f"  {name}: running ({info['windows_planned']} windows; kernels ready in "
                        f"{info.get('compile_s', 0.0):.1f} s)"
                    )
            self.seen[name] = info
        self._show()

    def _show(self) -> None:
        if self.bar is None:
            return
        windows = {
            n: (self.planned[n] if n in self.done else self.seen.get(n, {}).get("windows", 0)) for n in self.planned
        }
        self.bar.update(sum(windows.values()) - self.bar.n)
        running = [
            f"{n.split('-')[0]} {windows[n]}/{self.planned[n]}"
            for n in self.planned
            if n not in self.done and self.seen.get(n, {}).get("phase") in ("running", "compiling")
        ]
        self.bar.set_postfix_str(
            f"{len(self.done)} done" + (f"; {', '.join(running)}" if running else ""), refresh=False
        )

    def finished(self, name: str, result: dict) -> None:
        self.done.add(name)
        error = f": {result['error'].splitlines()[0]}" if result.get("error") else ""
        self._say(f"  {name}: {result['status']} ({result['wall_s']:.1f} s){error}")

    def close(self) -> None:
        self._show()
        if self.bar is not None:
            self.bar.close()


def dashboard(handle) -> str:
    """The address of the dask dashboard, or why there is none."""
    client = handle[0] if isinstance(handle, tuple) else handle
    if client is None:
        return "none (a local process pool: dask.distributed is not installed)"
    try:
        import bokeh  # noqa: F401  (dask serves its dashboard with bokeh)
    except ImportError:
        return "not served (pip install bokeh)"
    return client.dashboard_link or "none"


def write_table(path: Path, rows: list[dict]) -> None:
    columns: list[str] = []
    for r in rows:
        columns += [k for k in r if k not in columns]
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns)
        w.writeheader()
        w.writerows(rows)


def plot_measures(sweep_dir: Path, rows: list[dict], swept: list[str], setup: api.Setup | None = None) -> list[Path]:
    """One PNG per measure against the first swept parameter (:func:`.plots.measure_plot`): in a zip
    sweep one series, in a grid sweep one per combination of the other parameters; units on both axes."""
    from .plots import measure_plot, measure_units, param_units

    done = [r for r in rows if r["status"] == "completed"]
    if not done or not swept:
        return []
    measures = sorted({k for r in done for k in r if "." in k and k not in swept and k != "variant"})
    units = measure_units(sweep_dir / done[0]["variant"] / "fields.nc")
    mode = "grid"
    if setup is not None:
        units.update({p: param_units(setup, p) for p in swept})
        mode = _sweep_of(setup).mode
    return [measure_plot(sweep_dir / f"{m.replace('.', '_')}.png", done, swept, mode, m, units) for m in measures]


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="kegon sweep", description=first_paragraph(__doc__))
    ap.add_argument("scenario", help="scenario YAML with a sweep: block")
    ap.add_argument("--out", default=None, help="sweep directory (default: runs/<name>-sweep)")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="PATH=VALUE")
    ap.add_argument("--scheduler", default=None, metavar="ADDRESS", help="dask scheduler of an existing cluster")
    ap.add_argument("--workers", type=int, default=None, help="local worker processes (default: one per core)")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    sweep(a.scenario, out=a.out, overrides=a.overrides, scheduler=a.scheduler, workers=a.workers, progress=not a.quiet)
    return 0
