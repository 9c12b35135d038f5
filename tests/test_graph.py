"""The graph check before any compute: connections, kinds, units, loops, what is built."""

import numpy as np
import pytest
from conftest import source_sink, toy_pair

from kegon.framework import api, registry
from kegon.framework.core import Component, Parameters, ScenarioError, param, readonly, scalar
from kegon.framework.scheduler import Simulation


class Barometer(Component):
    """Publishes a pressure in hPa."""

    kind, impl = "test", "barometer"

    class Parameters(Parameters):
        value: float = param(1013.25, units="hPa")

    outputs = (scalar("pressure", "hPa"),)

    def get_outputs(self):
        return {"pressure": readonly(np.float64(self.params.value))}

    def do_step(self, t, dt):
        pass


class PascalGauge(Component):
    """Reads a pressure in Pa."""

    kind, impl = "test", "pascal-gauge"
    inputs = (scalar("pressure", "Pa"),)
    outputs = (scalar("reading", "Pa"),)

    def do_step(self, t, dt):
        self.reading = float(self.input_values["pressure"])

    def setup(self, context):
        super().setup(context)
        self.reading = 0.0

    def get_outputs(self):
        return {"reading": readonly(np.float64(self.reading))}


class Clock(Component):
    """Reads a time in seconds: a pressure cannot be converted to it."""

    kind, impl = "test", "clock"
    inputs = (scalar("pressure", "s"),)

    def do_step(self, t, dt):
        pass


for cls in (Barometer, PascalGauge, Clock):
    registry.register(cls)


def gauge_scenario(consumer="pascal-gauge"):
    return {
        "schema_version": 1,
        "name": "gauge",
        "time": {"end": 0.2, "window": 0.1},
        "output": {"netcdf": False, "rerun": False, "checkpoint": False},
        "components": {"baro": {"kind": "test", "impl": "barometer"}, "gauge": {"kind": "test", "impl": consumer}},
    }


def test_units_are_converted_where_a_conversion_exists():
    setup = api.load(gauge_scenario())
    assert any("converted: baro.pressure -> gauge.pressure (hPa -> Pa)" in n for n in setup.plan.notes)
    sim = Simulation(setup.scenario, setup.plan)
    sim.setup()
    sim.step_window()
    assert float(sim.published["gauge"]["reading"]) == pytest.approx(101325.0)


def test_units_that_do_not_convert_are_refused():
    with pytest.raises(ScenarioError, match=r"units 'hPa' cannot be converted to 's'"):
        api.load(gauge_scenario("clock"))


def test_required_input_must_be_connected():
    data = source_sink()
    del data["components"]["source"]
    with pytest.raises(ScenarioError, match=r"sink.y: required input .* is not connected"):
        api.load(data)


def test_ambiguous_producers_must_be_named():
    data = source_sink()
    data["components"]["source2"] = {"kind": "toy", "impl": "source"}
    with pytest.raises(ScenarioError, match=r"sink.y: provided by source, source2"):
        api.load(data)
    data["connections"] = [{"from": "source2.y", "to": "sink.y"}]
    setup = api.load(data)
    assert [(e.src, e.dst) for e in setup.plan.edges] == [("source2", "sink")]


def test_bad_connection_names_the_ports_that_exist():
    data = source_sink()
    data["connections"] = [{"from": "source.why", "to": "sink.y"}]
    with pytest.raises(ScenarioError, match=r"source has no output 'why'; outputs: y"):
        api.load(data)


def test_feedback_loop_needs_a_lagged_edge():
    data = toy_pair()
    data["coupling"]["order"] = None
    with pytest.raises(ScenarioError, match=r"feedback loop without a lagged edge: .*left.*right"):
        api.load(data)
    data["connections"][0]["lag"] = True
    data["connections"][0]["initial"] = 0.25
    setup = api.load(data)
    assert setup.plan.step_order == ("left", "right")
    assert any("lagged edge: right.x -> left.u" in n and "initial: 0.25" in n for n in setup.plan.notes)
    sim = Simulation(setup.scenario, setup.plan)
    sim.setup()
    assert float(sim.gather("left", 0)["u"]) == 0.25  # the stated initial value, not right's x0 = 0


def test_order_decides_which_edge_is_lagged():
    setup = api.load(toy_pair())
    lagged = [e.label() for e in setup.plan.edges if e.lag]
    assert lagged == ["right.x -> left.u"]


def test_components_nobody_needs_are_not_built():
    data = source_sink()
    data["components"]["idle"] = {"kind": "toy", "impl": "source"}
    data["connections"] = [{"from": "source.y", "to": "sink.y"}]
    data["output"]["record"] = ["sink"]
    setup = api.load(data)
    assert setup.plan.step_order == ("source", "sink")
    assert setup.plan.skipped == ("idle",)
    assert "not built: idle (nothing consumes or records its outputs)" in setup.plan.notes


def test_sources_are_known_for_replay():
    setup = api.load(source_sink())
    assert setup.plan.sources() == ["source"]
