"""The Python API: load a scenario, change it, run it, get the results back as xarray Datasets.

    from kegon.framework import api
    setup = api.load("scenarios/kegon-falls.yaml", overrides=["time.end=2.0"])
    results = api.run(setup, out="runs/quick")
    ds = results.fields("cloud")            # xarray.Dataset of the cloud's grid fields over time
    water = results.particles("stream", "water")

The CLI is a thin wrapper over these functions.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import os
import platform
import shlex
import signal
import socket
import subprocess
import sys
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from . import checkpoint, registry, rundir
from . import scenario as scen
from .checkpoint import Checkpointer
from .core import Context, Interrupted, KegonError, KegonWarning, Parameters, ScenarioError, SimulationError
from .graph import Node, Plan, build_plan
from .interrupt import stop_on_signals
from .output import DiagnosticsCSV, NetCDFWriter, Progress, write_summary
from .scheduler import Simulation

SCENARIO_FILE = rundir.SCENARIO


@dataclasses.dataclass(frozen=True)
class Setup:
    """A validated scenario with each component's parameters and the checked graph."""

    scenario: scen.Scenario
    params: dict[str, Parameters]
    plan: Plan
    source: str = "<dict>"

    def resolved(self) -> dict:
        return scen.resolved(self.scenario, self.params)

    def describe(self) -> str:
        p = self.plan
        lines = [
            f"scenario {self.scenario.name}: {self.scenario.time.n_windows} windows of "
            f"{self.scenario.time.window:g} s, scheme {self.scenario.coupling.scheme}",
            f"  setup order: {', '.join(p.setup_order)}",
            f"  step order:  {', '.join(p.step_order)}",
        ]
        for e in p.edges:
            lines.append(f"  edge {e.label()}{' (lagged)' if e.lag else ''}")
        lines += [f"  note: {n}" for n in p.notes]
        return "\n".join(lines)


def load(source: str | Path | dict | None = None, overrides: Sequence[str] = (), scheme: str | None = None) -> Setup:
    """Validate a scenario (file path, dict, or None for the default scene) and check its graph."""
    overrides = list(overrides)
    if scheme is not None:
        if scheme not in scen.SCHEMES:
            raise ScenarioError(f"--scheme: {scheme!r} is not a coupling scheme; allowed: {', '.join(scen.SCHEMES)}")
        overrides.append(f"coupling.scheme={scheme}")
    if source is None:
        source = scen.default_path()
    scenario, params = scen.load(source, overrides)
    nodes, notes = {}, []
    for name, cfg in scenario.components.items():
        kind = scenario.kind_of(name)
        cls = registry.lookup(kind, cfg.impl)
        try:
            inputs, outputs = cls.ports(params[name])
            notes += [f"{name}: {n}" for n in cls.port_notes(params[name])]
        except ScenarioError as exc:
            raise ScenarioError([f"components.{name}: {p}" for p in exc.problems]) from None
        except Exception as exc:  # a component's ports read a file (fmu, replay): never a traceback
            raise ScenarioError(f"components.{name}: its ports cannot be read: {type(exc).__name__}: {exc}") from None
        nodes[name] = Node(name, kind, cfg.impl, cls, params[name], inputs, outputs)
    try:
        plan = build_plan(
            nodes, scenario.connections, scenario.output.record, scenario.coupling.order, scenario.coupling.scheme
        )
    except ScenarioError:
        raise
    except Exception as exc:
        raise ScenarioError(scen._internal("the component graph", exc)) from None
    plan = dataclasses.replace(plan, notes=plan.notes + tuple(notes))
    check_components(plan, scenario)
    return Setup(scenario, params, plan, str(source) if not isinstance(source, dict) else "<dict>")


def check_components(plan: Plan, scenario: scen.Scenario) -> None:
    """Every component's ``check`` with the geometry of the components that need no inputs (the terrain,
    built here: cheap and static); all problems are raised together as one ScenarioError."""
    built: dict[str, dict] = {}
    problems: list[str] = []
    for name in plan.setup_order:
        node = plan.nodes[name]
        static = {
            e.dst_port: built[e.src][e.src_port]
            for e in plan.inputs_of(name)
            if e.static and e.src in built and e.src_port in built[e.src]
        }
        try:
            problems += [f"components.{name}: {p}" for p in node.cls.check(node.params, static)]
            if not node.inputs and any(p.is_static for p in node.outputs) and not problems:
                comp = node.cls(node.params, name)
                comp.setup(Context(name, np.random.default_rng(0), scenario.time.window))
                built[name] = {
                    k: v
                    for k, v in comp.get_outputs().items()
                    if any(p.name == k and p.is_static for p in node.outputs)
                }
        except ScenarioError as exc:
            problems += [f"components.{name}: {p}" for p in exc.problems]
        except Exception as exc:
            problems.append(scen._internal(f"components.{name} (its check)", exc))
    if problems:
        raise ScenarioError(problems)


# ---------------------------------------------------------------------------------------------------


def _git_revision() -> str | None:
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5)
        return out.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def _threads() -> int:
    try:
        import numba

        return int(numba.get_num_threads())
    except Exception:  # numba is a dependency, but provenance must never fail a run
        return 1


def provenance(setup: Setup) -> dict[str, Any]:
    from importlib.metadata import PackageNotFoundError, version

    def ver(pkg):
        try:
            return version(pkg)
        except PackageNotFoundError:
            return None

    return {
        "kegon_version": ver("kegon"),
        "git_revision": _git_revision(),
        "seed": setup.scenario.seed,
        "source": setup.source,
        "started": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "machine": {
            "host": socket.gethostname(),
            "platform": platform.platform(),
            "python": sys.version.split()[0],
            "cpus": os.cpu_count(),
            "numba_threads": _threads(),
        },
        "packages": {p: ver(p) for p in ("numpy", "numba", "xarray", "netCDF4", "rerun-sdk", "fmpy", "pydantic")},
        "command": sys.argv,
    }


def default_run_dir(name: str) -> Path:
    """``runs/<name>-<timestamp>``: always inside ``runs/``."""
    return rundir.default_run_dir(name)


def resume_command(run_dir: str | Path) -> str:
    return f"kegon run --resume {shlex.quote(str(run_dir))}"


def _write_start(run_dir: Path, setup: Setup) -> None:
    rundir.atomic_write(run_dir / SCENARIO_FILE, yaml.safe_dump(setup.resolved(), sort_keys=False).encode())
    rundir.atomic_write(run_dir / rundir.PROVENANCE, json.dumps(provenance(setup), indent=2).encode())


def observers_for(
    setup: Setup,
    run_dir: Path,
    *,
    rerun: bool | None,
    spawn_viewer: bool,
    progress: bool,
    resume: dict | None = None,
    recording_id: str | None = None,
) -> list:
    out = setup.scenario.output
    obs: list = []
    frames = resume["frames"] if resume else None
    if out.netcdf:
        from .meshes import MeshWriter

        obs.append(MeshWriter(run_dir, out.record))
        obs.append(NetCDFWriter(run_dir, out.record, resume_frames=frames))
    if out.exchange:
        from .replay import ExchangeRecorder

        ports = out.exchange if isinstance(out.exchange, list) else None
        obs.append(ExchangeRecorder(run_dir, ports, resume_k=resume["sim"]["k"] if resume else None))
    obs.append(DiagnosticsCSV(run_dir, resume_k=resume["sim"]["k"] if resume else None))
    if out.rerun if rerun is None else rerun:
        from .rerun_log import RerunLogger

        # an .rrd cannot be appended to: a resumed run's frames go to a second file of the same recording
        name = f"run-resumed-{resume['sim']['k']}.rrd" if resume else "run.rrd"
        obs.append(
            RerunLogger(run_dir, out.record, spawn_viewer=spawn_viewer, filename=name, recording_id=recording_id)
        )
    if out.checkpoint:
        writers = [o for o in obs if isinstance(o, NetCDFWriter)]
        obs.append(Checkpointer(run_dir, _threads(), writers, frames=frames or 0, k=resume["k"] if resume else None))
    from .liveprogress import ProgressFile

    obs.append(ProgressFile(run_dir))
    obs.append(Progress(enabled=progress))
    return obs


def _restore(sim: Simulation, state: dict) -> None:
    try:
        sim.set_state(state["sim"])
    except SimulationError:
        raise
    except Exception as exc:
        raise SimulationError(
            f"the checkpoint does not fit the components of this kegon "
            f"({type(exc).__name__}: {exc}); run the scenario again"
        ) from None


def _summary(run_dir: Path, sim: Simulation, status: str, wall: float, error: str | None) -> None:
    """Write summary.json; if that fails, a completed run fails with it, any other keeps its own error."""
    try:
        write_summary(run_dir, sim, status, wall, error)
    except OSError as exc:
        if status == "completed":
            raise SimulationError(f"{rundir.os_error_text(exc)}; every frame and the checkpoint are written") from None
        warnings.warn(rundir.os_error_text(exc), KegonWarning, stacklevel=2)


def _execute(
    setup: Setup, run_dir: Path, shown: Path, observers: list, state: dict | None, quiet: bool = False
) -> Results:
    """Run in ``run_dir`` (absolute); ``shown`` is the directory as the user named it, for messages."""
    sim = Simulation(setup.scenario, setup.plan, observers, fork_compile=True)
    t0 = time.perf_counter()
    status, error = "running", None
    try:
        with stop_on_signals(sim, quiet=quiet):
            sim.setup()
            if state is not None:
                _restore(sim, state)
            sim.run()
        status = "completed"
        _export_after_run(setup, run_dir)
    except KeyboardInterrupt as exc:
        stop = exc if isinstance(exc, Interrupted) else Interrupted(signal.SIGINT)
        stop.run_dir = str(shown)
        status, error = "interrupted", f"interrupted by {stop.signal_name}; resume with: {resume_command(shown)}"
        if stop is not exc:
            raise stop from None
        raise
    except SimulationError as exc:
        status, error = "failed", str(exc)
        raise
    except OSError as exc:
        status, error = "failed", rundir.os_error_text(exc)
        raise SimulationError(error) from None
    finally:
        sim.close()
        _summary(run_dir, sim, status, time.perf_counter() - t0, error)
    return Results(shown)


def _export_after_run(setup: Setup, run_dir: Path) -> None:
    """``output.export``: the formats of ``kegon export``, written once the run has completed. A failed
    export is reported; the run's own files are complete and stay so."""
    formats = list(setup.scenario.output.export)
    if not formats:
        return
    from .export import export

    try:
        export(run_dir, formats)
    except KegonError as exc:
        warnings.warn(f"output.export failed (the run itself completed): {exc}", KegonWarning, stacklevel=2)


def run(
    setup: Setup | str | Path | dict | None = None,
    *,
    out: str | Path | None = None,
    overrides: Sequence[str] = (),
    scheme: str | None = None,
    rerun: bool | None = None,
    spawn_viewer: bool = False,
    progress: bool = True,
    force: bool = False,
) -> Results:
    """Run a scenario into a new run directory (locked for the run) and return its results."""
    if not isinstance(setup, Setup):
        setup = load(setup, overrides, scheme)
    elif overrides or scheme:
        setup = load(setup.resolved(), list(overrides), scheme)
    shown = Path(out) if out is not None else default_run_dir(setup.scenario.name)
    wants_rerun = setup.scenario.output.rerun if rerun is None else rerun
    lock, marker = rundir.claim_new(shown, force, rerun=wants_rerun)
    try:
        run_dir = shown.absolute()  # a component that changes the working directory cannot move the run
        _write_start(run_dir, setup)
        obs = observers_for(
            setup,
            run_dir,
            rerun=wants_rerun,
            spawn_viewer=spawn_viewer,
            progress=progress,
            recording_id=marker["recording_id"],
        )
        return _execute(setup, run_dir, shown, obs, None, quiet=not progress)
    finally:
        lock.release()


def _complete(run_dir: Path, setup: Setup, state: dict) -> bool:
    try:
        status = json.loads((run_dir / "summary.json").read_text()).get("status")
    except (OSError, ValueError, AttributeError):
        status = None
    return status == "completed" or state["sim"]["k"] >= setup.scenario.time.n_windows


def _tidy(run_dir: Path) -> None:
    """What a killed writer can leave: temporary files (the manifest names no stray state file)."""
    for p in run_dir.glob("*.tmp"):
        p.unlink(missing_ok=True)


def resume(run_dir: str | Path, *, progress: bool = True, rerun: bool | None = None) -> Results:
    """Continue a killed or interrupted run from its last checkpoint, in the same directory.

    Nothing is written until the directory is locked and every file the checkpoint lists is there and
    matches its checksum. ``rerun`` (default: as the run was started) writes ``run-resumed-<k>.rrd``.
    """
    shown = Path(run_dir)
    lock, marker = rundir.claim_existing(shown)
    try:
        manifest = checkpoint.read_manifest(shown)
        problems = checkpoint.verify(shown, manifest)
        if problems:
            raise ScenarioError(
                [f"--resume {shown}: {p}" for p in problems]
                + [
                    f"--resume {shown}: nothing was changed; the run cannot continue from this "
                    f"directory (run the scenario again)"
                ]
            )
        setup = load(shown / SCENARIO_FILE)
        state = checkpoint.load_state(shown, manifest)
        if _complete(shown, setup, state):
            if progress:
                print(f"kegon: {shown} is already complete; nothing to resume", file=sys.stderr)
            return Results(shown)
        if state["threads"] != _threads():
            warnings.warn(
                f"the checkpoint was written with {state['threads']} numba threads, this process "
                f"has {_threads()}; results may differ in the last digits "
                f"(set NUMBA_NUM_THREADS={state['threads']})",
                KegonWarning,
                stacklevel=2,
            )
        _tidy(shown)
        run_dir = shown.absolute()
        obs = observers_for(
            setup,
            run_dir,
            rerun=marker.get("rerun", True) if rerun is None else rerun,
            spawn_viewer=False,
            progress=progress,
            resume=state,
            recording_id=marker.get("recording_id"),
        )
        return _execute(setup, run_dir, shown, obs, state, quiet=not progress)
    finally:
        lock.release()


class Results:
    """A run directory, read back."""

    def __init__(self, run_dir: str | Path):
        self.run_dir = Path(run_dir)

    @property
    def summary(self) -> dict:
        return json.loads((self.run_dir / "summary.json").read_text())

    @property
    def scenario(self) -> dict:
        return yaml.safe_load((self.run_dir / SCENARIO_FILE).read_text())

    def fields(self, component: str):
        """xarray.Dataset of a component's recorded grid fields and scalars over time.

        ``time`` is in simulated seconds (not decoded to dates; its units name a nominal epoch)."""
        return _group_dataset(self.run_dir / "fields.nc", component)

    def particles(self, component: str, group: str):
        """xarray.Dataset of a particle set's ragged snapshots (``particle_count``, ``particle_offset``)."""
        return _group_dataset(self.run_dir / "particles.nc", f"{component}/{group}")

    def snapshot(self, component: str, group: str, frame: int) -> dict[str, np.ndarray]:
        """The particle arrays of one frame (negative frames count from the end)."""
        ds = self.particles(component, group)
        start = int(ds["particle_offset"].values[frame])
        n = int(ds["particle_count"].values[frame])
        return {
            name: var.values[start : start + n]
            for name, var in ds.data_vars.items()
            if var.dims and var.dims[0] == "particle"
        }

    def diagnostics(self):
        """pandas.DataFrame of the per-window diagnostics."""
        import pandas as pd

        return pd.read_csv(self.run_dir / "diagnostics.csv")


def _group_dataset(path: Path, group: str):
    """One group of a run's netCDF file with the root's shared ``time`` attached as its coordinate."""
    import xarray as xr

    ds = xr.load_dataset(path, group=group, decode_times=False)
    if "time" in ds.dims and "time" not in ds.variables:
        with xr.open_dataset(path, decode_times=False) as root:
            ds = ds.assign_coords(time=root["time"].load())
    return ds
