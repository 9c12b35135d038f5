"""``progress.json`` in a run directory: where a running run is, for whoever watches it from outside
(``kegon sweep`` shows the progress inside each variant from it, on any executor that shares the
sweep directory).

Written atomically, at most once a second while windows run, and at every change of phase:
``{"phase": "setup" | "compiling" | "running" | "completed" | "stopped", "windows": k,
"windows_planned": n, "t": seconds, "compile_s": seconds}``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from .rundir import atomic_write
from .scheduler import Observer, Simulation

FILE = "progress.json"


class ProgressFile(Observer):
    def __init__(self, run_dir: Path, every: float = 1.0):
        self.path = Path(run_dir) / FILE
        self.every = every
        self.last = 0.0

    def _write(self, sim: Simulation, phase: str) -> None:
        info = {
            "phase": phase,
            "windows": sim.k,
            "windows_planned": sim.n_windows,
            "t": sim.t,
            "compile_s": sim.compile_total,
        }
        try:
            atomic_write(self.path, json.dumps(info).encode())
        except OSError:
            pass  # a progress report that cannot be written must not stop the run
        self.last = time.monotonic()

    def start(self, sim):
        self._write(sim, "setup")

    def on_compile_start(self, sim):
        self._write(sim, "compiling")

    def on_compiled(self, sim):
        self._write(sim, "running")

    def on_window(self, sim):
        if time.monotonic() - self.last >= self.every:
            self._write(sim, "running")

    def finish(self, sim, completed):
        self._write(sim, "completed" if completed else "stopped")


def read_progress(run_dir: Path) -> dict | None:
    """The last progress a run directory reported, or None (not started, or unreadable)."""
    try:
        data = json.loads((Path(run_dir) / FILE).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None
