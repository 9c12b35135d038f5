"""A window publishes the ports other components read; frames, a returning run and a stopped run every
port (Component.get_outputs(names)); components whose get_outputs takes no names get asked for all."""

import math

import numpy as np
import pytest
from conftest import source_sink

from kegon.framework import api, registry
from kegon.framework.core import Component, Interrupted, Parameters, readonly, scalar, takes_names
from kegon.framework.scheduler import Observer, Simulation


class Costly(Component):
    """y(t) = sin t, exchanged, and a port nobody reads ('trace', its step count), built only when asked."""

    kind = "toy"
    impl = "costly-trace"
    Parameters = Parameters
    outputs = (scalar("y", "1", view="scalar"), scalar("trace", "1", view="scalar"))

    def setup(self, context):
        super().setup(context)
        self.t, self.steps, self.asked = context.t_start, 0, []

    def do_step(self, t, dt):
        self.t, self.steps = t + dt, self.steps + 1

    def get_outputs(self, names=None):
        self.asked.append(None if names is None else set(names))
        out = {"y": readonly(np.float64(math.sin(self.t)))}
        if names is None or "trace" in names:
            out["trace"] = readonly(np.float64(self.steps))
        return out

    def get_state(self):
        return {"t": self.t, "steps": self.steps}

    def set_state(self, state):
        self.t, self.steps = state["t"], state["steps"]


class OldStyle(Costly):
    """get_outputs without names (the contract before it took them): always asked for every port."""

    impl = "costly-old-style"

    def get_outputs(self):  # type: ignore[override]
        return super().get_outputs()


registry.register(Costly)
registry.register(OldStyle)


def _scene(impl="costly-trace", end=1.0, every=0.3):
    data = source_sink(end=end, window=0.1, netcdf=False, checkpoint=False, every=every)
    data["components"]["source"] = {"kind": "toy", "impl": impl}
    return data


def _sim(data):
    setup = api.load(data)
    sim = Simulation(setup.scenario, setup.plan)
    sim.setup()
    return sim


def test_windows_between_frames_ask_for_the_exchanged_ports_only():
    sim = _sim(_scene())
    source = sim.components["source"]
    seen = []
    for _ in range(6):
        sim.step_window()
        seen.append(set(sim.published["source"]))
    # frames every 3 windows: windows 3 and 6 publish every port, the others what the sink reads
    assert source.asked[1:] == [{"y"}, {"y"}, None, {"y"}, {"y"}, None]
    assert seen == [{"y"}, {"y"}, {"y", "trace"}, {"y"}, {"y"}, {"y", "trace"}]
    assert float(sim.published["source"]["trace"]) == 6.0


def test_a_run_that_returns_between_frames_publishes_every_port():
    sim = _sim(_scene())
    sim.run(until=4)  # window 4 is not a frame's
    assert set(sim.published["source"]) == {"y", "trace"}
    assert float(sim.published["source"]["trace"]) == 4.0  # the state after the last window
    z = sum(0.1 * math.sin(0.1 * k) for k in range(1, 5))  # the sink integrates this window's y
    assert float(sim.published["sink"]["z"]) == pytest.approx(z)


def test_frames_write_the_ports_skipped_between_them(tmp_path):
    res = api.run(_scene(end=0.6) | {"output": {"netcdf": True, "rerun": False, "every": 0.3}}, out=tmp_path / "r")
    with res.fields("source") as ds:
        assert ds["trace"].values.tolist() == [0.0, 3.0, 6.0]


def test_a_component_whose_get_outputs_takes_no_names_publishes_every_port_each_window():
    sim = _sim(_scene("costly-old-style"))
    assert not takes_names(sim.components["source"]) and takes_names(sim.components["sink"])
    for _ in range(2):
        sim.step_window()
        assert set(sim.published["source"]) == {"y", "trace"}


class _StopAfter(Observer):
    """Asks the run to stop after window k and keeps what on_interrupt sees published."""

    def __init__(self, k):
        self.k, self.seen = k, None

    def on_window(self, sim):
        if sim.k == self.k:
            sim.stop_signal = 2

    def on_interrupt(self, sim):
        self.seen = {n: set(v) for n, v in sim.published.items()}


def test_a_stopped_run_publishes_every_port_before_its_checkpoint():
    setup = api.load(_scene())
    stop = _StopAfter(4)
    sim = Simulation(setup.scenario, setup.plan, [stop])
    sim.setup()
    with pytest.raises(Interrupted):
        sim.run()
    assert stop.seen["source"] == {"y", "trace"} and sim.components["source"].asked[-1] is None
