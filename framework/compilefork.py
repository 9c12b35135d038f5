"""Compiling the components' kernels on two cores, while the run sets up.

numba compiles one function at a time, in the calling process: a fresh install's first run would wait
for every kernel in turn. :class:`Precompiler` forks a child process that calls one component's
``compile()`` whenever no child is running: after each component's setup (so the cloud's kernels
compile while the stream sets up), and in the compile phase, where the child takes the components from
the back of the list and the parent from the front. A child's builds reach the parent through numba's
on-disk cache: the parent then calls ``compile()`` of those components too, which loads their kernels
(a component whose child failed or was killed, the parent compiles itself, and reports its errors).

The scheduler offers components to children only once this run has compiled a kernel (numba's cache is
cold): with a warm cache a child would only repeat the parent's loads, and double its memory's count.

A child touches nothing but that ``compile()``: it closes the files it inherited (the run's lock and
outputs stay the parent's alone), takes the default action on SIGINT/SIGTERM/SIGHUP, is killed when
the parent dies (Linux), and leaves with ``os._exit`` (no exit handler, no flush of the parent's buffers).

Compiled in turn instead where that cannot help or is not safe: one CPU, no ``os.fork`` (not POSIX),
numba's JIT switched off, a run outside the main thread, or ``KEGON_COMPILE_FORK=0``.
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable

from numba import config


def usable() -> bool:
    """Whether a second process can shorten the compilation (forked from the main thread only: a run
    inside a worker thread, as a sweep's, shares its process with threads that may hold numba's lock)."""
    if os.environ.get("KEGON_COMPILE_FORK", "1") == "0" or not hasattr(os, "fork"):
        return False
    if threading.current_thread() is not threading.main_thread():
        return False
    return not config.DISABLE_JIT and (os.cpu_count() or 1) >= 2  # type: ignore[attr-defined]


def _become_child() -> None:
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):  # not the run's stop-at-window handlers
        signal.signal(sig, signal.SIG_DFL)
    with contextlib.suppress(Exception):  # Linux: die with the parent (PR_SET_PDEATHSIG = 1)
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)
    os.closerange(3, 1 << 16)  # the run's lock, its output files: the parent's alone


class Precompiler:
    """Hands components' ``compile()`` to a forked child, one component at a time (module docstring)."""

    def __init__(self, names: list[str]):
        self.on = usable() and len(names) > 1
        self.index = {name: i for i, name in enumerate(names)}
        self.pid: int | None = None  # the running child
        self.given: list[str] = []  # components handed to children, in order
        self.seconds = multiprocessing.get_context("fork").Array("d", len(names), lock=False) if self.on else None
        self.waited = 0.0

    def idle(self) -> bool:
        """No child running (reaping one that has ended)."""
        if self.pid is not None and os.waitpid(self.pid, os.WNOHANG)[0] != 0:
            self.pid = None
        return self.on and self.pid is None

    def offer(self, name: str, compile_one: Callable[[], None]) -> bool:
        """Compile ``name`` in a child if none is running; True if handed over."""
        if not self.idle():
            return False
        seconds = self.seconds
        assert seconds is not None
        pid = os.fork()
        if pid == 0:
            code = 1
            try:
                _become_child()
                t0 = time.perf_counter()
                compile_one()
                seconds[self.index[name]] = time.perf_counter() - t0
                code = 0
            finally:
                os._exit(code)
        self.pid = pid
        self.given.append(name)
        return True

    def finish(self, limit: float = 900.0) -> None:
        """Wait for the running child: its builds are in the cache once it has exited. A child still
        running after ``limit`` seconds is killed (the parent then compiles what it had)."""
        t0 = time.perf_counter()
        while self.pid is not None and not self.idle():
            if time.perf_counter() - t0 > limit:
                self.abort()
                break
            time.sleep(0.005)
        self.waited += time.perf_counter() - t0

    def abort(self) -> None:
        """The run stops: the child's builds are not wanted."""
        if self.pid is not None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.pid, signal.SIGKILL)
            os.waitpid(self.pid, 0)
            self.pid = None

    def share_of_wait(self, name: str) -> float:
        """The parent's wait for children, shared out over the components given to them in proportion to
        the children's own seconds: so that the per-component compile times add up to the wall time."""
        assert self.seconds is not None
        total = sum(self.seconds[self.index[n]] for n in self.given)
        mine = self.seconds[self.index[name]]
        return self.waited * (mine / total if total > 0 else 1.0 / len(self.given))
