"""The compile phase before the first window, kernels compiled mid-run, and what progress prints."""

import io
import time

import numba
import numpy as np
import pytest
from conftest import toy_pair

from kegon.framework import api, registry
from kegon.framework.core import Component, Parameters, param, readonly, scalar
from kegon.framework.output import Progress


def _fresh_kernel():
    """A numba kernel nobody has compiled yet (a new function object each call, no cache)."""

    def scale_in_place(a, f):
        for i in range(a.size):
            a[i] = a[i] * f
        return a

    scale_in_place.__qualname__ = f"scale_in_place_{time.perf_counter_ns()}"
    return numba.njit(cache=False)(scale_in_place)


class Kernelled(Component):
    """A component that calls a numba kernel each step; compiles it in compile() when asked to."""

    kind = "toy"
    impl = "kernelled"

    class Parameters(Parameters):
        precompile: bool = param(True, description="compile the kernel in compile()")
        compile_sleep: float = param(0.0, units="s", ge=0, description="extra time spent in compile()")

    outputs = (scalar("y", "1"),)

    def setup(self, context):
        super().setup(context)
        self.kernel = _fresh_kernel()
        self.y = np.ones(4)

    def compile(self):
        if self.params.precompile:
            self.kernel(np.ones(1), 1.0)
        time.sleep(self.params.compile_sleep)

    def do_step(self, t, dt):
        self.kernel(self.y, 1.0)

    def get_outputs(self):
        return {"y": readonly(np.float64(self.y[0]))}


registry.register(Kernelled)


def scene(precompile: bool, sleep: float = 0.0, end: float = 0.5) -> dict:
    data = toy_pair(window=0.1, end=end)
    data["coupling"]["order"].append("k")
    data["components"]["k"] = {
        "kind": "toy",
        "impl": "kernelled",
        "params": {"precompile": precompile, "compile_sleep": sleep},
    }
    return data


def test_compile_runs_before_the_first_window_and_is_timed_apart(tmp_path):
    res = api.run(scene(precompile=True, sleep=0.3), out=tmp_path / "run", progress=False)
    s = res.summary
    assert s["compile_wall_s"]["k"] >= 0.3 and s["compile_s"] >= 0.3
    assert s["compiled_midrun"] == []
    first = res.diagnostics()["k.wall_s"].iloc[0]
    assert first < 0.1  # the first window does not carry the compile phase


@pytest.mark.skipif(numba.config.DISABLE_JIT, reason="JIT off: no kernel compiles mid-run")
def test_a_kernel_compiled_mid_run_is_named_and_not_timed_as_the_window(tmp_path):
    res = api.run(scene(precompile=False), out=tmp_path / "run", progress=False)
    s = res.summary
    [entry] = s["compiled_midrun"]
    assert entry["component"] == "k" and entry["window"] == 0 and entry["kernel"].startswith("scale_in_place")
    assert entry["seconds"] > 0.01 and s["compile_wall_s"]["k"] >= entry["seconds"]
    assert res.diagnostics()["k.wall_s"].iloc[0] < entry["seconds"]
    assert any("k compiled 1 kernel mid-run, in window 0" in n and "scale_in_place" in n for n in s["notes"])


@pytest.mark.skipif(numba.config.DISABLE_JIT, reason="JIT off: no kernel compiles mid-run")
def test_progress_prints_the_compile_phase_then_the_windows(tmp_path):
    stream = io.StringIO()
    setup = api.load(scene(precompile=False))
    from kegon.framework.scheduler import Simulation

    sim = Simulation(setup.scenario, setup.plan, [Progress(stream=stream)])
    sim.setup()
    sim.run()
    text = stream.getvalue()
    assert text.index("compiling kernels") < text.index("kernels ready in") < text.index("window")
    assert "k compiled 1 kernel mid-run" in text and "(compiling)" in text


def test_resume_says_where_it_continues(tmp_path, monkeypatch, capsys):
    from test_resume import stopped_run

    run_dir = tmp_path / "run"
    stopped_run(run_dir, monkeypatch, k=12)  # 40 windows of 0.05 s, stopped after window 12
    capsys.readouterr()
    api.resume(run_dir, progress=True)
    err = capsys.readouterr().err
    assert "resuming at window 12 of 40 (t = 0.6 s of 2 s)" in err


def test_after_compile_a_whole_run_loads_no_kernel():
    """Every component's compile() covers what its steps call with the inputs the scheduler hands it
    (read-only arrays of the declared dtypes): stepping the whole waterfall after compile_kernels()
    loads no kernel, from numba's cache or by compiling. In a fresh process, so that kernels other
    tests loaded cannot hide one that a compile() misses."""
    import json
    import subprocess
    import sys
    import textwrap

    from conftest import tiny_falls

    script = textwrap.dedent("""
        import importlib, json, sys
        from kegon.framework import api, numerics
        from kegon.framework.scheduler import Simulation
        from kegon.framework.testing import loaded_kernels
        names = ["cloud.kernels", "cloud.advection_kernels", "cloud.pressure_kernels", "stream.kernels",
                 "stream.neighbours", "spray.kernels", "spray.drag", "terrain.kernels", "atmosphere.kernels"]
        modules = [importlib.import_module("kegon.components." + n) for n in names] + [numerics]
        setup = api.load(json.loads(sys.argv[1]))
        sim = Simulation(setup.scenario, setup.plan)
        sim.setup()
        sim.compile_kernels()
        before = loaded_kernels(*modules)
        while sim.k < sim.n_windows:
            sim.step_window()
        after = loaded_kernels(*modules)
        assert after == before, {k: (before.get(k), v) for k, v in after.items() if before.get(k) != v}
    """)
    scene = json.dumps(tiny_falls(end=0.4, window=0.04))
    out = subprocess.run([sys.executable, "-c", script, scene], capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
