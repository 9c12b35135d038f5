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
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from . import registry
from . import scenario as scen
from .core import KegonError, Parameters, ScenarioError, SimulationError
from .graph import Node, Plan, build_plan
from .output import (Checkpointer, DiagnosticsCSV, NetCDFWriter, Progress, read_checkpoint,
                     write_summary)
from .scheduler import Simulation

SCENARIO_FILE = "scenario.yaml"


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
        lines = [f"scenario {self.scenario.name}: {self.scenario.time.n_windows} windows of "
                 f"{self.scenario.time.window:g} s, scheme {self.scenario.coupling.scheme}",
                 f"  setup order: {', '.join(p.setup_order)}", f"  step order:  {', '.join(p.step_order)}"]
        for e in p.edges:
            lines.append(f"  edge {e.label()}{' (lagged)' if e.lag else ''}")
        lines += [f"  note: {n}" for n in p.notes]
        return "\n".join(lines)


def load(source: str | Path | dict | None = None, overrides: list[str] = (), scheme: str | None = None) -> Setup:
    """Validate a scenario (file path, dict, or None for the default scene) and check its graph."""
    overrides = list(overrides)
    if scheme is not None:
        if scheme not in scen.SCHEMES:
            raise ScenarioError(f"--scheme: {scheme!r} is not a coupling scheme; allowed: {', '.join(scen.SCHEMES)}")
        overrides.append(f"coupling.scheme={scheme}")
    if source is None:
        source = scen.default_path()
    scenario, params = scen.load(source, overrides)
    nodes = {}
    for name, cfg in scenario.components.items():
        kind = scenario.kind_of(name)
        cls = registry.lookup(kind, cfg.impl)
        try:
            inputs, outputs = cls.ports(params[name])
        except ScenarioError as exc:
            raise ScenarioError([f"components.{name}: {p}" for p in exc.problems]) from None
        nodes[name] = Node(name, kind, cfg.impl, cls, params[name], inputs, outputs)
    plan = build_plan(nodes, scenario.connections, scenario.output.record, scenario.coupling.order,
                      scenario.coupling.scheme)
    return Setup(scenario, params, plan, str(source) if not isinstance(source, dict) else "<dict>")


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
        "machine": {"host": socket.gethostname(), "platform": platform.platform(),
                    "python": sys.version.split()[0], "cpus": os.cpu_count(), "numba_threads": _threads()},
        "packages": {p: ver(p) for p in ("numpy", "numba", "xarray", "netCDF4", "rerun-sdk", "fmpy", "pydantic")},
        "command": sys.argv,
    }


def default_run_dir(name: str) -> Path:
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{name}-{stamp}"


def prepare_run_dir(out: str | Path | None, setup: Setup, force: bool) -> Path:
    run_dir = Path(out) if out is not None else default_run_dir(setup.scenario.name)
    if run_dir.exists() and any(run_dir.iterdir()):
        if not force:
            raise ScenarioError(f"--out {run_dir}: the run directory exists and is not empty; "
                                f"choose another --out, or pass --force to overwrite it")
        shutil.rmtree(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / SCENARIO_FILE).write_text(yaml.safe_dump(setup.resolved(), sort_keys=False))
    (run_dir / "provenance.json").write_text(json.dumps(provenance(setup), indent=2))
    return run_dir


def observers_for(setup: Setup, run_dir: Path, *, rerun: bool | None, spawn_viewer: bool, progress: bool,
                  resume: dict | None = None) -> list:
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
        # a resumed run cannot append to run.rrd: its frames go to a second recording beside it
        name = f"run-resumed-{resume['sim']['k']}.rrd" if resume else "run.rrd"
        obs.append(RerunLogger(run_dir, out.record, spawn_viewer=spawn_viewer, filename=name))
    if out.checkpoint:
        obs.append(Checkpointer(run_dir, _threads()))
    obs.append(Progress(enabled=progress))
    return obs


def _execute(setup: Setup, run_dir: Path, observers: list, state: dict | None) -> Results:
    sim = Simulation(setup.scenario, setup.plan, observers)
    t0 = time.perf_counter()
    status, error = "running", None
    try:
        sim.setup()
        if state is not None:
            sim.set_state(state["sim"])
        sim.run()
        status = "completed"
        _export_after_run(setup, run_dir)
    except KeyboardInterrupt:
        status, error = "interrupted", "interrupted by the user; resume with --resume " + str(run_dir)
        raise
    except SimulationError as exc:
        status, error = "failed", str(exc)
        raise
    finally:
        write_summary(run_dir, sim, status, time.perf_counter() - t0, error)
    return Results(run_dir)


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
        print(f"warning: output.export failed (the run itself completed): {exc}", file=sys.stderr)


def run(setup: Setup | str | Path | dict | None = None, *, out: str | Path | None = None,
        overrides: list[str] = (), scheme: str | None = None, rerun: bool | None = None,
        spawn_viewer: bool = False, progress: bool = True, force: bool = False) -> Results:
    """Run a scenario into a new run directory and return its results."""
    if not isinstance(setup, Setup):
        setup = load(setup, overrides, scheme)
    elif overrides or scheme:
        setup = load(setup.resolved(), list(overrides), scheme)
    run_dir = prepare_run_dir(out, setup, force)
    obs = observers_for(setup, run_dir, rerun=rerun, spawn_viewer=spawn_viewer, progress=progress)
    return _execute(setup, run_dir, obs, None)


def resume(run_dir: str | Path, *, progress: bool = True) -> Results:
    """Continue a killed or interrupted run from its last checkpoint, in the same directory."""
    run_dir = Path(run_dir)
    if not (run_dir / SCENARIO_FILE).is_file():
        raise ScenarioError(f"--resume {run_dir}: not a kegon run directory (no {SCENARIO_FILE})")
    if not (run_dir / "checkpoint.pkl").is_file():
        raise ScenarioError(f"--resume {run_dir}: no checkpoint to resume from (output.checkpoint was off, "
                            f"or the run stopped before its first frame)")
    setup = load(yaml.safe_load((run_dir / SCENARIO_FILE).read_text()))
    state = read_checkpoint(run_dir)
    if state["threads"] != _threads():
        print(f"warning: the checkpoint was written with {state['threads']} numba threads, this process has "
              f"{_threads()}; results may differ in the last digits (set NUMBA_NUM_THREADS={state['threads']})",
              file=sys.stderr)
    obs = observers_for(setup, run_dir, rerun=None, spawn_viewer=False, progress=progress, resume=state)
    return _execute(setup, run_dir, obs, state)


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
        return {name: var.values[start:start + n] for name, var in ds.data_vars.items()
                if var.dims and var.dims[0] == "particle"}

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
