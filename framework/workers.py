"""The kernel threads: hand a chunk of a :func:`~kegon.framework.numerics.threaded` kernel to another
thread in microseconds.

Waking a thread that sleeps on a lock takes 25-40 µs on this kind of machine (a lock ping-pong between
two Python threads: 54 µs the round trip, 20 Dec 2026), and a ThreadPoolExecutor's submit and wait
cost 65-110 µs per call (median 80): more than a kernel of 300k items takes on one thread. So a worker
here waits for its next chunk spinning, in compiled code that holds no GIL, for ``SPIN_TURNS`` polls
(about 0.1-0.3 ms), and only then sleeps on a semaphore; the caller waits for the worker's chunk the same
way. The whole call of a two-chunk kernel on 64 items then takes 16-35 µs (median; 81 µs with the
executor), most of it the second numba dispatch waiting for the GIL while the first holds it (a bare
three-argument prototype took 4 µs). A caller that has finished its own chunk before a worker has
taken its one runs that chunk too (a compare-and-swap claims each chunk for one thread): on a loaded
host a sleeping vCPU can take a millisecond to wake, and the paper-scale coupled step then ran 6-17 %
faster (medians, alternating in one process, 20 Dec 2026).

One job at a time: :func:`run_chunks` takes the pool's lock without blocking, and a caller that finds
the pool busy (another Python thread, e.g. a sweep's runs in threads) runs its chunks itself, one after
the other: same results, no waiting, no interleaving of two kernels' chunks.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Sequence

import numpy as np
from numba import config, njit, types
from numba.extending import intrinsic

SPIN_TURNS = 200_000  # polls before a waiting thread sleeps (about 1 ns each)


@intrinsic
def _fence(typingctx):
    """A compiler fence: the counter is read from memory at every poll, never kept in a register."""

    def codegen(context, builder, signature, args):
        builder.fence("acquire")
        return context.get_dummy_value()

    return types.void(), codegen


_barrier = (lambda: None) if config.DISABLE_JIT else _fence  # type: ignore[attr-defined]


@njit(cache=True, nogil=True)
def _spin_until(counter, target, turns):
    """True once counter[0] >= target, polled up to ``turns`` times without the GIL; else False."""
    for _ in range(turns):
        if counter[0] >= target:
            return True
        _barrier()
    return counter[0] >= target


@intrinsic
def _compare_and_swap(typingctx, counter, expected, new):
    """Atomically: if counter[0] == expected, set it to new; True if it was set (sequentially consistent)."""

    def codegen(context, builder, signature, args):
        array = context.make_array(signature.args[0])(context, builder, args[0])
        pair = builder.cmpxchg(array.data, args[1], args[2], "seq_cst", "seq_cst")
        return builder.extract_value(pair, 1)

    return types.boolean(counter, types.int64, types.int64), codegen


@njit(cache=True, nogil=True)
def _claim_compiled(counter, expected, new):
    return _compare_and_swap(counter, expected, new)


_CLAIM_LOCK = threading.Lock()


def _claim_python(counter, expected, new):  # the JIT off: the same, under a lock
    with _CLAIM_LOCK:
        if counter[0] != expected:
            return False
        counter[0] = new
        return True


_claim = _claim_python if config.DISABLE_JIT else _claim_compiled  # type: ignore[attr-defined]


class _Signal:
    """A count that one thread raises and another waits for: spinning, then asleep on a semaphore."""

    def __init__(self):
        self.count = np.zeros(1, np.int64)
        self.asleep = False
        self._wake = threading.Semaphore(0)

    def raise_to(self, value: int) -> None:
        self.count[0] = value
        if self.asleep:  # read after the write: a waiter that went to sleep before it is woken
            self._wake.release()

    def wait_for(self, value: int) -> None:
        while not _spin_until(self.count, value, SPIN_TURNS):
            self.asleep = True
            if self.count[0] < value:  # checked after announcing the sleep: no wake-up is lost
                self._wake.acquire()
            self.asleep = False
        # a release meant for an earlier sleep may be left over: it makes a later wait spin once more


class _Worker:
    """One kernel thread: runs the chunks posted to it, one at a time, in order.

    A posted chunk is claimed before it runs, by the worker or by the caller (``claimed`` holds the
    last job claimed; an atomic compare-and-swap decides): a caller that has finished its own chunk
    before the worker took the posted one runs it itself rather than wait for the worker to wake (25-40
    µs on a quiet VM, up to a millisecond when the host is loaded, for chunks of 50-500 µs). The worker
    then skips that job when it wakes."""

    def __init__(self, name: str):
        self.posted, self.finished = _Signal(), _Signal()
        self.jobs = 0
        self.claimed = np.zeros(1, np.int64)
        self.task: tuple[Callable, tuple] | None = None
        self.outcome: tuple[bool, object] = (True, None)
        threading.Thread(target=self._loop, name=name, daemon=True).start()

    def post(self, fn: Callable, args: tuple) -> None:
        self.task = (fn, args)
        self.jobs += 1
        self.posted.raise_to(self.jobs)

    def result(self):
        """The posted chunk's return value, once it has ended (its exception raised here): run here if
        the worker has not taken it yet. An interrupt (Ctrl-C) while waiting is raised only after the
        chunk has ended: no chunk outlives the call."""
        if _claim(self.claimed, self.jobs - 1, self.jobs):
            fn, args = self.task
            return fn(*args)
        interrupted = None
        while True:
            try:
                self.finished.wait_for(self.jobs)
                break
            except KeyboardInterrupt as exc:
                interrupted = exc
        if interrupted is not None:
            raise interrupted
        ok, value = self.outcome
        if not ok:
            raise value
        return value

    def _loop(self) -> None:
        done = 0
        while True:
            self.posted.wait_for(done + 1)
            fn, args = self.task  # type: ignore[misc]
            # (the next job's task, if the caller took this one: then it is not ours to run)
            if _claim(self.claimed, done, done + 1):
                try:
                    self.outcome = (True, fn(*args))
                except BaseException as exc:  # handed to the caller, which raises it
                    self.outcome = (False, exc)
            done += 1
            self.finished.raise_to(done)


_WORKERS: list[_Worker] = []
_LOCK = [threading.Lock()]


def _forget_after_fork() -> None:  # a forked child has none of the parent's threads
    _WORKERS.clear()
    _LOCK[0] = threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_after_fork)


# With WAITS not None, run_chunks adds to WAITS[kernel name] [calls, seconds in all, seconds the
# calling thread waited after its own chunk] (`kegon bench scene` reports it: where the other cores idle).
WAITS: dict[str, list] | None = None


def run_chunks(fn: Callable, cuts: Sequence[int], args: tuple) -> list:
    """fn(cuts[c], cuts[c + 1], *args) for every chunk c, chunk 0 on the calling thread and the others
    on the kernel threads at the same time; returns the chunks' results in order. Every chunk has
    ended when this returns or raises (a chunk's exception is raised after all have ended)."""
    chunks = len(cuts) - 1
    if not _LOCK[0].acquire(blocking=False):  # the pool is busy with another thread's kernel
        return [fn(cuts[c], cuts[c + 1], *args) for c in range(chunks)]
    try:
        while len(_WORKERS) < chunks - 1:
            _WORKERS.append(_Worker(f"kegon-kernel-{len(_WORKERS) + 1}"))
        start = time.perf_counter() if WAITS is not None else 0.0
        for c in range(1, chunks):
            _WORKERS[c - 1].post(fn, (cuts[c], cuts[c + 1], *args))
        error: BaseException | None = None
        try:
            first = fn(cuts[0], cuts[1], *args)
        except BaseException as exc:
            error, first = exc, None
        own = time.perf_counter() if WAITS is not None else 0.0
        parts = [first]
        for c in range(1, chunks):
            try:
                parts.append(_WORKERS[c - 1].result())
            except BaseException as exc:
                error = error or exc
        if error is not None:
            raise error
        if WAITS is not None:
            end = time.perf_counter()
            entry = WAITS.setdefault(getattr(fn, "__name__", str(fn)), [0, 0.0, 0.0])
            entry[0] += 1
            entry[1] += end - start
            entry[2] += end - own
        return parts
    finally:
        _LOCK[0].release()
