"""The kernel threads (framework/workers.py): chunks run at the same time on another thread, results come
back in chunk order, a busy pool or a sleeping worker changes nothing but the speed, a fork starts
afresh."""

from __future__ import annotations

import os
import threading
import time

import pytest

from kegon.framework import workers


def _where(r0, r1, tag):
    """A chunk that reports its rows and the thread it ran on."""
    return (r0, r1, tag, threading.current_thread().name)


def _where_slow_first(r0, r1, tag):
    """As _where, the first chunk (the caller's) taking 50 ms: the workers take theirs meanwhile."""
    if r0 == 0:
        time.sleep(0.05)
    return _where(r0, r1, tag)


def test_chunks_run_on_the_kernel_threads_and_come_back_in_order():
    workers.run_chunks(_where, [0, 3, 7, 10], ("warm-up",))  # the threads started, their kernels loaded
    parts = workers.run_chunks(_where_slow_first, [0, 3, 7, 10], ("a",))
    assert [p[:3] for p in parts] == [(0, 3, "a"), (3, 7, "a"), (7, 10, "a")]
    assert parts[0][3] == threading.current_thread().name
    assert parts[1][3] == "kegon-kernel-1" and parts[2][3] == "kegon-kernel-2"


def test_a_caller_done_first_runs_the_chunks_no_worker_has_taken(monkeypatch):
    """Workers asleep (no spinning, a pause before each call): the caller, done with its own chunk at
    once, runs posted chunks that no worker has claimed yet. Each chunk runs exactly once, on one
    thread or the other, and the results come back in order."""
    monkeypatch.setattr(workers, "SPIN_TURNS", 1)
    runs = []

    def chunk(r0, r1):
        runs.append((r0, threading.current_thread().name))  # list.append: atomic under the GIL
        return r0

    for _ in range(200):
        time.sleep(0.0005)  # long enough for the workers to fall asleep
        assert workers.run_chunks(chunk, [0, 1, 2, 3], ()) == [0, 1, 2]
    assert sorted(r0 for r0, _ in runs) == [0] * 200 + [1] * 200 + [2] * 200
    caller = threading.current_thread().name
    assert any(r0 > 0 and name == caller for r0, name in runs)  # taken over from a sleeping worker


def test_a_busy_pool_runs_the_chunks_in_the_caller():
    """Another Python thread's kernel holds the pool: this call's chunks run here, one after the other."""
    with workers._LOCK[0]:
        parts = workers.run_chunks(_where, [0, 5, 10], ("b",))
    name = threading.current_thread().name
    assert [p[:3] for p in parts] == [(0, 5, "b"), (5, 10, "b")] and {p[3] for p in parts} == {name}


def test_a_worker_that_went_to_sleep_is_woken_and_no_wake_up_is_lost(monkeypatch):
    """With almost no spinning every wait goes to sleep on its semaphore: 2,000 calls (each a post, a
    wake, a result) and pauses longer than any spin all end, with the right results."""
    monkeypatch.setattr(workers, "SPIN_TURNS", 1)
    t0 = time.perf_counter()
    for k in range(2000):
        assert workers.run_chunks(_where, [0, k, k + 1], ("c",))[1][:3] == (k, k + 1, "c")
        if k % 500 == 0:
            time.sleep(0.02)
    assert time.perf_counter() - t0 < 60.0


def test_a_chunk_exception_is_raised_after_every_chunk_ended():
    ended = []

    def chunk(r0, r1):
        if r0 == 0:
            raise ValueError("first chunk")
        time.sleep(0.05)
        ended.append(r0)

    with pytest.raises(ValueError, match="first chunk"):
        workers.run_chunks(chunk, [0, 1, 2], ())
    assert ended == [1]  # the worker's chunk had ended when the caller's exception came out


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_a_forked_child_starts_its_own_kernel_threads():
    workers.run_chunks(_where, [0, 1, 2], ("parent",))  # the parent has a worker thread
    pid = os.fork()
    if pid == 0:  # the child: none of the parent's threads; a kernel still runs on two
        try:
            parts = workers.run_chunks(_where_slow_first, [0, 1, 2], ("child",))
            os._exit(0 if parts[1][:3] == (1, 2, "child") and parts[1][3] == "kegon-kernel-1" else 1)
        except BaseException:
            os._exit(2)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0


def test_the_threads_bench_measures_every_size_on_one_and_two_threads(capsys):
    """``kegon bench threads --json``: the handover and, per size, a positive time on one thread and
    on two, for the streaming and the stencil kernel (the numbers numerics' thresholds come from)."""
    import json

    from kegon.framework import threadbench

    assert threadbench.main(["--calls", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["handoff_us"] > 0
    assert len(out["streaming_us"]) == 4 and len(out["stencil_us"]) == 4
    for times in (*out["streaming_us"].values(), *out["stencil_us"].values()):
        assert len(times) == 2 and min(times) > 0


def _slow_second(r0, r1):
    """The second chunk takes 60 ms, the caller's first none."""
    if r0 > 0:
        time.sleep(0.06)
    return r1 - r0


def test_the_wait_after_the_callers_chunk_is_metered_only_when_asked(monkeypatch):
    """workers.WAITS (what `kegon bench scene` reports): per kernel, the calls, their time, and the time
    the caller waited after its own chunk for the other threads'."""
    workers.run_chunks(_where, [0, 1, 2], ("warm-up",))  # the worker started
    monkeypatch.setattr(workers, "WAITS", None)
    workers.run_chunks(_slow_second, [0, 5, 10], ())  # not metered: nothing to record into
    monkeypatch.setattr(workers, "WAITS", {})
    for _ in range(2):
        assert workers.run_chunks(_slow_second, [0, 5, 10], ()) == [5, 5]
    calls, total, waited = workers.WAITS["_slow_second"]
    assert calls == 2 and 0.11 <= waited <= total < 0.5  # two 60 ms chunks on the worker, waited for
