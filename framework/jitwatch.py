"""Which numba kernels compile, and for how long: so that compilation is reported, never timed as work.

numba broadcasts a ``numba:compile`` event around every compilation that its cache could not serve
(a load from the cache sends none). :class:`CompileWatch` listens while a run is going and keeps the
duration and name of each outermost compilation (a kernel compiled because another one calls it is
part of the caller's). The scheduler reads it around each component's step: a kernel compiled in the
middle of a run is named in the run's notes, and its time is moved from the window's wall time to the
run's compile time. Without numba the watch records nothing.
"""

from __future__ import annotations

import contextlib
import dataclasses
import threading
import time
from typing import TYPE_CHECKING


@dataclasses.dataclass(frozen=True)
class Compilation:
    kernel: str  # the compiled function's qualified name
    seconds: float  # wall time of the compilation [s]


def _listener_base():
    try:
        from numba.core import event
    except ImportError:  # numba is a dependency, but the watch must not be what breaks a run
        return None, object
    return event, event.Listener


if TYPE_CHECKING:  # mypy cannot take a base class from a call; _listener_base() gives these with numba
    from numba.core import event as _event
    from numba.core.event import Listener as _Base
else:
    _event, _Base = _listener_base()


class _Listener(_Base):
    def __init__(self, watch: CompileWatch):
        self.watch = watch
        self.depth = threading.local()

    def on_start(self, ev) -> None:
        d = getattr(self.depth, "n", 0)
        self.depth.n = d + 1
        if d == 0:
            self.depth.t0 = time.perf_counter()

    def on_end(self, ev) -> None:
        self.depth.n = getattr(self.depth, "n", 1) - 1
        if self.depth.n == 0:
            disp = (ev.data or {}).get("dispatcher")
            name = getattr(getattr(disp, "py_func", None), "__qualname__", None) or str(disp)
            self.watch.done.append(Compilation(name, time.perf_counter() - self.depth.t0))


class CompileWatch:
    """Records numba compilations between :meth:`start` and :meth:`stop` (a no-op without numba)."""

    def __init__(self):
        self.done: list[Compilation] = []
        self._listener = _Listener(self) if _event is not None else None
        self._on = False

    def start(self) -> CompileWatch:
        if self._listener is not None and not self._on:
            _event.register("numba:compile", self._listener)
            self._on = True
        return self

    def stop(self) -> None:
        if self._on:
            _event.unregister("numba:compile", self._listener)
            self._on = False

    @contextlib.contextmanager
    def watching(self):
        """Record while the block runs; yields the list that the block's compilations are appended to."""
        mark = len(self.done)
        found: list[Compilation] = []
        self.start()
        try:
            yield found
        finally:
            self.stop()
            found.extend(self.done[mark:])
