"""SIGINT, SIGTERM and SIGHUP stop a run at the next window boundary, a second one at once.

The first signal asks the simulation to stop (``Simulation.stop_signal``): the window being computed
finishes, a checkpoint is written at that boundary, the observers close their files and the run ends
with :class:`~kegon.framework.core.Interrupted`, which the CLI turns into the exact ``--resume`` command
and the exit code 128 + signal (130, 143, 129). A second signal raises ``Interrupted`` where the run
is; the last checkpoint (of the last frame) is then the one to resume from.
Handlers are installed only in the main thread (a sweep's worker runs without them).
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading

from .core import Interrupted

SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))


@contextlib.contextmanager
def stop_on_signals(sim, quiet: bool = False):
    """Within the block, the signals in SIGNALS stop ``sim`` at its next window boundary."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        if sim.stop_signal is None:
            sim.stop_signal = signum
            if not quiet:
                print(
                    f"\nkegon: {signal.Signals(signum).name} received: stopping after this window "
                    f"(send it again to stop at once)",
                    file=sys.stderr,
                )
        else:
            raise Interrupted(signum)

    previous = {s: signal.signal(s, handler) for s in SIGNALS}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
