"""Checkpoints for ``--resume``: plain arrays and JSON, read back without running any code.

After every output frame (and when a run is stopped by a signal) the run directory gets

- ``checkpoint-<window>.npz``: the state's arrays (numpy, ``allow_pickle=False``), and
- ``checkpoint.json``: the manifest: format and version, the window index ``k``, the frames written, the
  numba thread count, the scenario's sha256, the state's structure (:mod:`.statedata`) and a checksum
  of every file the run has written so far.

The ``.npz`` is written first, then the manifest replaces the old one (both atomically), then the old
``.npz`` is removed: at any moment the manifest names a complete state file, so a run killed at any
moment, or one whose disk fills up, keeps its last good checkpoint.

Checksums: files written once (``scenario.yaml``, ``provenance.json``, ``kegon-run.json``, the state)
by their sha256; ``diagnostics.csv`` (append-only) by the sha256 of its first ``bytes``; netCDF files
(written frame by frame) by the sha256 of each variable's values over its first records (``time``) or
particles — values, not file bytes, so that compressing a completed file changes nothing.
:func:`verify` checks them all before a resume writes anything.
"""

from __future__ import annotations

import hashlib
import json
import re
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from . import statedata
from .core import KegonWarning, ScenarioError, SimulationError, StateUnavailable
from .rundir import MARKER, PROVENANCE, SCENARIO, atomic_write, os_error_text
from .scheduler import Observer, Simulation

FORMAT = "kegon-checkpoint"
VERSION = 1
MANIFEST = "checkpoint.json"
LEGACY = "checkpoint.pkl"
DIAGNOSTICS = "diagnostics.csv"
_STATE_FILE = re.compile(r"^checkpoint-\d{8,}\.npz$")
_PLAIN_FILE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9._-]*$")
_CHUNK = 8 << 20  # bytes read at a time when hashing


def sha256_of(path: Path, length: int | None = None) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        left = length
        while left is None or left > 0:
            block = f.read(_CHUNK if left is None else min(_CHUNK, left))
            if not block:
                break
            h.update(block)
            if left is not None:
                left -= len(block)
    return h.hexdigest()


def whole(path: Path) -> dict:
    return {"kind": "whole", "bytes": path.stat().st_size, "sha256": sha256_of(path)}


class PrefixHash:
    """The sha256 of an append-only file's first bytes, read only where it grew since the last call."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.done = 0
        self.h = hashlib.sha256()

    def entry(self) -> dict:
        size = self.path.stat().st_size
        if size < self.done:  # rewritten (a resumed run's first window): start over
            self.done, self.h = 0, hashlib.sha256()
        with open(self.path, "rb") as f:
            f.seek(self.done)
            while self.done < size:
                block = f.read(min(_CHUNK, size - self.done))
                if not block:
                    break
                self.h.update(block)
                self.done += len(block)
        return {"kind": "prefix", "bytes": self.done, "sha256": self.h.hexdigest()}


def _walk(grp, prefix=""):
    yield prefix, grp
    for name, sub in grp.groups.items():
        yield from _walk(sub, f"{prefix}/{name}")


def _extent(grp, var, records: int) -> int | None:
    """How many rows of ``var`` the first ``records`` frames cover (None: not a per-frame variable)."""
    if not var.dimensions or not isinstance(var.dtype, np.dtype):
        return None
    if var.dimensions[0] == "time":
        return records
    if var.dimensions[0] == "particle" and "particle_count" in grp.variables:
        return int(np.sum(np.ma.getdata(grp["particle_count"][:records])))
    return None


def _hash_rows(var, start: int, stop: int, h) -> None:
    row = int(np.prod(var.shape[1:], dtype=np.int64)) * var.dtype.itemsize
    step = max(1, _CHUNK // max(1, row))
    for i in range(start, stop, step):
        h.update(np.ascontiguousarray(np.ma.getdata(var[i : min(stop, i + step)])).tobytes())


class NetCDFHash:
    """Per-variable sha256 of a netCDF file's values over its first records, read where they grew."""

    def __init__(self):
        self.vars: dict[str, list] = {}

    def entry(self, ds) -> dict:
        records = int(getattr(ds, "frames_written", 0))
        out = {}
        for gpath, grp in _walk(ds):
            for name, var in grp.variables.items():
                n = _extent(grp, var, records)
                if n is None:
                    continue
                key = f"{gpath}/{name}"
                done, h = self.vars.get(key, (0, hashlib.sha256()))
                if n < done:
                    done, h = 0, hashlib.sha256()
                _hash_rows(var, done, n, h)
                self.vars[key] = [n, h]
                out[key] = {"n": n, "sha256": h.hexdigest()}
        return {"kind": "netcdf", "records": records, "variables": out}


def _verify_netcdf(path: Path, entry: dict) -> str | None:
    import netCDF4

    try:
        ds = netCDF4.Dataset(path)
    except OSError as exc:
        return f"damaged: not a readable netCDF file ({exc})"
    with ds:
        records = int(getattr(ds, "frames_written", 0))
        if records < entry["records"]:
            return f"damaged: holds {records} complete frames, the checkpoint needs {entry['records']}"
        groups = dict(_walk(ds))
        for key, want in entry["variables"].items():
            gpath, _, name = key.rpartition("/")
            grp = groups.get(gpath)
            if grp is None or name not in grp.variables:
                return f"damaged: the variable {key} is missing"
            var = grp.variables[name]
            if var.shape[0] < want["n"]:
                return f"damaged: {key} holds {var.shape[0]} rows, the checkpoint needs {want['n']}"
            h = hashlib.sha256()
            _hash_rows(var, 0, want["n"], h)
            if h.hexdigest() != want["sha256"]:
                return f"damaged: the values of {key} differ from those the checkpoint recorded"
    return None


def _verify_one(path: Path, entry: dict) -> str | None:
    if not path.is_file():
        return "missing"
    kind = entry.get("kind")
    if kind == "netcdf":
        return _verify_netcdf(path, entry)
    size = path.stat().st_size
    if kind == "whole" and size != entry["bytes"]:
        return f"damaged: {size} bytes, the checkpoint recorded {entry['bytes']}"
    if kind == "prefix" and size < entry["bytes"]:
        return f"damaged: {size} bytes, the checkpoint recorded at least {entry['bytes']}"
    if sha256_of(path, entry["bytes"]) != entry["sha256"]:
        return "damaged: its checksum differs from the one the checkpoint recorded"
    return None


def verify(run_dir: str | Path, manifest: dict, only: tuple[str, ...] | None = None) -> list[str]:
    """Every problem with the files the manifest lists ('fields.nc: missing'); empty when all match."""
    problems = []
    for name, entry in manifest["files"].items():
        if only is not None and name not in only:
            continue
        try:
            problem = _verify_one(Path(run_dir) / name, entry)
        except (OSError, KeyError, TypeError, ValueError, RuntimeError) as exc:
            problem = f"cannot be checked ({type(exc).__name__}: {exc})"
        if problem:
            problems.append(f"{name}: {problem}")
    return problems


def read_manifest(run_dir: str | Path, flag: str = "--resume") -> dict:
    """The checkpoint manifest, its structure checked; ScenarioError for a missing, old or foreign one."""
    run_dir = Path(run_dir)
    path = run_dir / MANIFEST

    def _bad(run_dir, what: str) -> ScenarioError:
        return ScenarioError(f"{flag} {run_dir}: {MANIFEST} {what}")

    if not path.is_file():
        if (run_dir / LEGACY).exists():
            raise ScenarioError(
                f"{flag} {run_dir}: the checkpoint is a Python pickle ({LEGACY}) from an older "
                f"kegon; loading one can run code, so this kegon refuses it. Run the scenario again"
            )
        raise ScenarioError(
            f"{flag} {run_dir}: no checkpoint to resume from (output.checkpoint was off, "
            f"or the run stopped before its first frame)"
        )
    try:
        m = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise _bad(run_dir, f"is damaged (not JSON: {exc})") from None
    if not isinstance(m, dict) or m.get("format") != FORMAT:
        raise _bad(run_dir, f"is not a kegon checkpoint (format {m.get('format') if isinstance(m, dict) else m!r})")
    if m.get("version") != VERSION:
        raise _bad(run_dir, f"has version {m.get('version')!r}; this kegon reads version {VERSION}")
    ints = all(type(m.get(k)) is int and m[k] >= 0 for k in ("k", "frames", "threads"))
    state, files = m.get("state"), m.get("files")
    if not (
        ints
        and isinstance(state, dict)
        and isinstance(files, dict)
        and all(isinstance(e, dict) for e in files.values())
    ):
        raise _bad(run_dir, "is damaged (fields missing or of the wrong type)")
    bad = [n for n in files if not (isinstance(n, str) and _PLAIN_FILE.match(n))]
    if bad or not (isinstance(state.get("file"), str) and _STATE_FILE.match(state["file"]) and state["file"] in files):
        raise _bad(run_dir, f"names files outside the run directory or no state file ({bad or state.get('file')!r})")
    return m


def load_state(run_dir: str | Path, manifest: dict, flag: str = "--resume") -> dict[str, Any]:
    """The checkpoint as {'sim', 'k', 'frames', 'threads'}; the state file's checksum is checked first."""
    problems = verify(run_dir, manifest, only=(manifest["state"]["file"],))
    if problems:
        raise ScenarioError([f"{flag} {run_dir}: {p}" for p in problems])
    try:
        arrays = statedata.load_arrays(Path(run_dir) / manifest["state"]["file"])
        sim = statedata.decode(manifest["state"].get("tree"), arrays)
    except (ValueError, statedata.BadTree) as exc:
        raise ScenarioError(f"{flag} {run_dir}: the checkpoint's state is damaged: {exc}") from None
    if not isinstance(sim, dict) or type(sim.get("k")) is not int:
        raise ScenarioError(f"{flag} {run_dir}: the checkpoint's state is damaged (no window index)")
    return {"sim": sim, "k": manifest["k"], "frames": manifest["frames"], "threads": manifest["threads"]}


def read_checkpoint(run_dir: str | Path, flag: str = "--resume") -> dict[str, Any]:
    """The last checkpoint of a run directory (its scenario and state file checked), for resume and bench."""
    manifest = read_manifest(run_dir, flag)
    problems = verify(run_dir, manifest, only=(SCENARIO,))
    if problems:
        raise ScenarioError([f"{flag} {run_dir}: {p}" for p in problems])
    return load_state(run_dir, manifest, flag)


def _datasets(writer):
    for attr in ("fields", "parts"):  # the NetCDFWriter's open files
        ds = getattr(writer, attr, None)
        if ds is not None and ds.isopen():
            yield Path(ds.filepath()).name, ds


class Checkpointer(Observer):
    """After each frame, and when a run is stopped: the state and the manifest of every file so far."""

    def __init__(self, run_dir: Path, threads: int, writers: Sequence[Any] = (), frames: int = 0, k: int | None = None):
        self.run_dir = Path(run_dir)
        self.threads = threads
        self.writers = list(writers)  # NetCDFWriter observers, whose files are checksummed
        self.frames = frames  # frames written (a resumed run starts from its checkpoint's)
        self.enabled = True
        self.k_written = k  # window of the last good checkpoint (a resumed run's own)
        self.fixed: dict[str, dict] = {}
        self.csv = PrefixHash(self.run_dir / DIAGNOSTICS)
        self.nc: dict[str, NetCDFHash] = {}

    def start(self, sim: Simulation) -> None:
        for name in (SCENARIO, PROVENANCE, MARKER):
            if (self.run_dir / name).is_file():
                self.fixed[name] = whole(self.run_dir / name)

    def on_frame(self, sim: Simulation, frame: int) -> None:
        self.frames = frame + 1
        self.write(sim)

    def on_interrupt(self, sim: Simulation) -> None:
        if self.k_written != sim.k:
            self.write(sim)

    def _files(self) -> dict[str, dict]:
        files = dict(self.fixed)
        if self.csv.path.is_file():
            files[DIAGNOSTICS] = self.csv.entry()
        for writer in self.writers:
            for name, ds in _datasets(writer):
                files[name] = self.nc.setdefault(name, NetCDFHash()).entry(ds)
        return files

    def _state(self, sim: Simulation):
        try:
            state = sim.get_state()
        except StateUnavailable as exc:
            warnings.warn(f"no checkpoints for this run (it cannot be resumed): {exc}", KegonWarning, stacklevel=2)
            self.enabled = False
            return None
        try:
            return statedata.encode(state, "state")
        except statedata.NotData as exc:
            raise SimulationError(
                f"checkpoint: {exc}. A component's get_state() returns plain data only; fix "
                f"the component, or set output.checkpoint: false"
            ) from None

    def write(self, sim: Simulation) -> None:
        if not self.enabled:
            return
        encoded = self._state(sim)
        if encoded is None:
            return
        tree, arrays = encoded
        name = f"checkpoint-{sim.k:08d}.npz"
        try:
            atomic_write(self.run_dir / name, lambda f: statedata.save_arrays(f, arrays))
            files = self._files()
            files[name] = whole(self.run_dir / name)
            manifest = {
                "format": FORMAT,
                "version": VERSION,
                "k": sim.k,
                "frames": self.frames,
                "threads": self.threads,
                "written": time.time(),
                "scenario_sha256": files.get(SCENARIO, {}).get("sha256"),
                "state": {"file": name, "tree": tree},
                "files": files,
            }
            atomic_write(self.run_dir / MANIFEST, json.dumps(manifest).encode())
        except OSError as exc:
            if self.k_written != sim.k:
                (self.run_dir / name).unlink(missing_ok=True)
            kept = (
                f"the checkpoint of window {self.k_written} is kept"
                if self.k_written is not None
                else "no checkpoint was written"
            )
            raise SimulationError(f"{os_error_text(exc)}; {kept}") from None
        self.k_written = sim.k
        for old in self.run_dir.glob("checkpoint-*.npz"):
            if old.name != name:
                old.unlink(missing_ok=True)
