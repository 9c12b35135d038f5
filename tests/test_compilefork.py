"""Compiling in a forked child while the run sets up (framework.compilefork): the child's work reaches
the run, a child's failure is not the run's, and neither a warm cache nor a run outside the main thread
forks."""

import os
import threading
import time

import numba
import numpy as np
import pytest
from conftest import toy_pair

from kegon.framework import api, compilefork, registry
from kegon.framework.core import Component, Parameters, SimulationError, param, readonly, scalar

pytestmark = pytest.mark.skipif(
    numba.config.DISABLE_JIT or not compilefork.usable() or (os.cpu_count() or 1) < 2,
    reason="no second process to compile in",
)


def _fresh_kernel():
    """A numba function nobody has compiled (a new name each call, no cache)."""

    def double(a):
        return 2.0 * a

    double.__qualname__ = f"double_{time.perf_counter_ns()}"
    return numba.njit(cache=False)(double)


class Recorded(Component):
    """Writes the pid of every process that calls its compile() to ``record``; ``fail`` raises there:
    'child' only in a process other than the one that set it up, 'always' everywhere."""

    kind = "toy"
    impl = "recorded"

    class Parameters(Parameters):
        record: str = param("", description="file the pids are appended to")
        fail: str = param("never", description="never, child or always")

    outputs = (scalar("y", "1"),)

    def setup(self, context):
        super().setup(context)
        self.owner = os.getpid()
        _fresh_kernel()(np.ones(2))  # a compilation at setup: the run's cache is cold, children are worth it
        self.y = 1.0

    def compile(self):
        with open(self.params.record, "a") as f:
            f.write(f"{os.getpid()}\n")
        if self.params.fail == "always" or (self.params.fail == "child" and os.getpid() != self.owner):
            raise RuntimeError(f"compile failed in {os.getpid()}")

    def do_step(self, t, dt):
        self.y *= 2.0

    def get_outputs(self):
        return {"y": readonly(np.float64(self.y))}


registry.register(Recorded)


def scene(record, fail="never"):
    data = toy_pair(window=0.1, end=0.3)
    data["coupling"]["order"] = ["r", *data["coupling"]["order"]]
    recorded = {"kind": "toy", "impl": "recorded", "params": {"record": str(record), "fail": fail}}
    data["components"] = {"r": recorded, **data["components"]}  # set up first: the first child is its
    return data


def _pids(record):
    return [int(line) for line in record.read_text().split()]


def test_a_child_compiles_while_the_run_sets_up_and_the_run_loads_it(tmp_path):
    record = tmp_path / "pids"
    res = api.run(scene(record), out=tmp_path / "run", progress=False, rerun=False)
    summary = res.summary
    pids = _pids(record)
    assert summary["status"] == "completed" and summary["compiled_aside"] == ["r"]
    assert len(pids) == 2 and pids[0] != pids[1] and pids[1] == os.getpid()  # the child's, then the run's
    assert summary["windows"] == 3


def test_a_child_that_fails_leaves_the_compile_to_the_run(tmp_path):
    record = tmp_path / "pids"
    res = api.run(scene(record, fail="child"), out=tmp_path / "run", progress=False, rerun=False)
    assert res.summary["status"] == "completed"
    assert len(set(_pids(record))) == 2


def test_a_compile_error_is_the_runs_and_names_the_component(tmp_path):
    with pytest.raises(SimulationError, match=r"r \(toy.recorded\) failed to compile its kernels: RuntimeError"):
        api.run(scene(tmp_path / "pids", fail="always"), out=tmp_path / "run", progress=False, rerun=False)


def test_no_fork_off_the_main_thread(tmp_path):
    seen = []
    worker = threading.Thread(target=lambda: seen.append(compilefork.usable()))
    worker.start()
    worker.join()
    assert seen == [False]
    record = tmp_path / "pids"
    worker = threading.Thread(target=lambda: api.run(scene(record), out=tmp_path / "run", progress=False, rerun=False))
    worker.start()
    worker.join()
    assert _pids(record) == [os.getpid()]


def test_no_fork_when_nothing_compiles(tmp_path, monkeypatch):
    record = tmp_path / "pids"
    monkeypatch.setattr(Recorded, "setup", lambda self, context: (Component.setup(self, context), None)[1])
    monkeypatch.setattr(Recorded, "owner", os.getpid(), raising=False)
    monkeypatch.setattr(Recorded, "y", 1.0, raising=False)
    api.run(scene(record), out=tmp_path / "run", progress=False, rerun=False)
    assert _pids(record) == [os.getpid()]


def test_a_child_that_hangs_is_killed_and_its_component_left_to_the_run():
    pre = compilefork.Precompiler(["a", "b"])
    assert pre.offer("a", lambda: time.sleep(60))
    t0 = time.perf_counter()
    pre.finish(limit=0.2)
    assert time.perf_counter() - t0 < 5 and pre.pid is None and pre.given == ["a"]
