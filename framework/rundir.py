"""Run directories: kegon's own marker, one writer at a time, safe names, files replaced atomically.

- ``kegon-run.json`` marks a directory as a kegon run directory (``--force`` removes nothing else) and
  holds the run's rerun recording id, so that a resumed run continues the same recording.
- ``run.lock`` is held with an OS lock (``flock`` through filelock) for the whole run, by ``kegon run``
  and ``kegon run --resume``; ``run.lock.json`` names the holder (pid, host, start time). The OS
  releases the lock when the holder dies, even by ``kill -9``, so a killed run never blocks a resume.
- :func:`atomic_write` writes a temporary file beside the target and renames it over the target: a
  reader sees the old or the new file, never a part; on failure the temporary file is removed.
"""

from __future__ import annotations

import datetime as _dt
import errno
import json
import os
import re
import shutil
import socket
import sys
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any, BinaryIO

import filelock

from .core import ScenarioError

MARKER = "kegon-run.json"
LOCK = "run.lock"
HOLDER = "run.lock.json"
SCENARIO = "scenario.yaml"
PROVENANCE = "provenance.json"
KEEP = (LOCK, HOLDER)  # what --force leaves in place: the lock it holds
MARK = "kegon run directory"

# scenario, component and variant names: one plain path component, nothing hidden, no separators
NAME_PATTERN = r"^[A-Za-z0-9_][A-Za-z0-9._=-]{0,99}$"
NAME_RULE = "letters, digits, '.', '_', '=' and '-', at most 100, not starting with '.'"
_NAME = re.compile(NAME_PATTERN)


def name_problem(name: Any) -> str | None:
    """Why ``name`` cannot name a run directory, a netCDF group or a rerun entity (None if it can)."""
    if isinstance(name, str) and _NAME.match(name):
        return None
    return f"{name!r} is not a plain name ({NAME_RULE})"


def now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def atomic_write(path: Path, data: bytes | Callable[[BinaryIO], None]) -> None:
    """Write ``data`` (bytes, or a function writing to a binary file) to ``path`` atomically."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "wb") as f:
            if callable(data):
                data(f)
            else:
                f.write(data)
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass
        if isinstance(exc, OSError) and exc.filename is None:
            exc.filename = str(path)
        raise


def os_error_text(exc: OSError, path: Any = None) -> str:
    """One line naming the file and the reason: 'cannot write runs/x/summary.json: No space left on device'."""
    name = exc.filename or path or "a file"
    reason = exc.strerror or str(exc)
    if exc.errno == errno.ENOSPC:
        reason += " (free some space, then continue with --resume)"
    return f"cannot write {name}: {reason}"


def read_marker(run_dir: Path) -> dict | None:
    """kegon's marker of a run directory, or None when the directory has none (or a damaged one)."""
    try:
        data = json.loads((Path(run_dir) / MARKER).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and data.get("kegon") == MARK else None


def _holder(run_dir: Path) -> str:
    try:
        info = json.loads((Path(run_dir) / HOLDER).read_text())
        return f"process {info['pid']} on {info['host']} (running since {info['started']}: {info.get('command', '')})"
    except (OSError, ValueError, KeyError, TypeError):
        return "another process (it has not said which yet)"


class RunLock:
    """The one-writer lock of a run directory, held from :meth:`acquire` to :meth:`release`."""

    def __init__(self, run_dir: Path, flag: str):
        self.run_dir = Path(run_dir)
        self.flag = flag  # '--out' or '--resume', for messages
        self._lock = filelock.FileLock(
            str(self.run_dir / LOCK), blocking=False, preserve_lock_file=True, fallback_to_soft=False
        )

    def acquire(self) -> RunLock:
        try:
            self._lock.acquire()
        except filelock.Timeout:
            raise ScenarioError(
                f"{self.flag} {self.run_dir}: the run directory is in use by "
                f"{_holder(self.run_dir)}; wait for that run to end or stop it, or choose "
                f"another directory"
            ) from None
        except OSError as exc:
            raise ScenarioError(
                f"{self.flag} {self.run_dir}: cannot lock the run directory ({LOCK}): {exc.strerror or exc}"
            ) from None
        info = {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "started": now(),
            "command": " ".join(["kegon", *sys.argv[1:]]) if sys.argv else "kegon",
        }
        try:
            atomic_write(self.run_dir / HOLDER, json.dumps(info).encode())
        except OSError:
            pass  # the lock holds without its description
        return self

    def release(self) -> None:
        if self._lock.is_locked:
            try:
                (self.run_dir / HOLDER).unlink(missing_ok=True)
            except OSError:
                pass
            self._lock.release()


def default_run_dir(name: str, parent: Path = Path("runs")) -> Path:
    """``runs/<name>-<timestamp>``, checked to lie inside ``parent``."""
    problem = name_problem(name)
    if problem:
        raise ScenarioError(f"name: {problem}")
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    run_dir = parent / f"{name}-{stamp}"
    if run_dir.resolve().parent != parent.resolve():
        raise ScenarioError(f"name: {name!r} would put the run outside {parent}/")
    return run_dir


def _remove_contents(run_dir: Path) -> None:
    for p in run_dir.iterdir():
        if p.name in KEEP:
            continue
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p)
        else:
            p.unlink()


def claim_new(run_dir: Path, force: bool, *, rerun: bool) -> tuple[RunLock, dict]:
    """Create (or, with ``force``, empty) a run directory and lock it; returns the lock and the marker."""
    run_dir = Path(run_dir)
    if run_dir.exists() and not run_dir.is_dir():
        raise ScenarioError(f"--out {run_dir}: is a file, not a directory; choose another --out")
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ScenarioError(f"--out {run_dir}: cannot create the directory: {exc.strerror or exc}") from None
    lock = RunLock(run_dir, "--out").acquire()
    try:
        if any(p.name not in KEEP for p in run_dir.iterdir()):
            if not force:
                raise ScenarioError(
                    f"--out {run_dir}: the run directory exists and is not empty; "
                    f"choose another --out, or pass --force to overwrite it"
                )
            if read_marker(run_dir) is None:
                raise ScenarioError(
                    f"--out {run_dir}: --force removes only a kegon run directory, and this "
                    f"directory has no {MARKER}; nothing was removed. Choose another --out"
                )
            _remove_contents(run_dir)
        marker = {
            "kegon": MARK,
            "version": 1,
            "created": now(),
            "recording_id": str(uuid.uuid4()),
            "rerun": bool(rerun),
        }
        atomic_write(run_dir / MARKER, json.dumps(marker, indent=2).encode())
    except BaseException:
        lock.release()
        raise
    return lock, marker


def claim_existing(run_dir: Path) -> tuple[RunLock, dict]:
    """Lock an existing run directory for ``--resume``; returns the lock and the marker."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ScenarioError(f"--resume {run_dir}: no such directory")
    marker = read_marker(run_dir)
    if marker is None:
        if (run_dir / "checkpoint.pkl").exists():
            raise ScenarioError(
                f"--resume {run_dir}: written by an older kegon, whose checkpoint is a Python "
                f"pickle (checkpoint.pkl); loading one can run code, so this kegon refuses it. "
                f"Run the scenario again"
            )
        raise ScenarioError(f"--resume {run_dir}: not a kegon run directory (no valid {MARKER})")
    return RunLock(run_dir, "--resume").acquire(), marker
