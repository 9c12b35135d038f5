"""The component contract and its conformance check — which must be able to fail."""

import numpy as np
import pytest

from kegon.components.toy import LinearODE, Sink, Source
from kegon.framework import registry
from kegon.framework.core import Component, Parameters, ScenarioError, param, readonly, scalar
from kegon.framework.testing import check_component
from kegon.framework.units import conversion, is_known, parse


@pytest.mark.parametrize("cls,params,inputs", [
    (LinearODE, {"hold": "linear", "max_step": 0.003}, {"u": np.array(0.3)}),
    (Source, {}, None),
    (Sink, {"max_step": 0.004}, {"y": np.array(0.5)}),
])
def test_toy_components_conform(cls, params, inputs):
    check_component(cls, params, inputs=inputs)


class Forgetful(Component):
    """Keeps a counter it does not put in its state: the check must catch it."""
    kind, impl = "test", "forgetful"
    outputs = (scalar("n", "1"),)

    def setup(self, context):
        super().setup(context)
        self.n = 0

    def do_step(self, t, dt):
        self.n += 1

    def get_outputs(self):
        return {"n": readonly(np.float64(self.n))}


class Random(Forgetful):
    """Draws random numbers but forgets the generator's state."""

    def do_step(self, t, dt):
        self.n = float(self.context.rng.random())

    def get_state(self):
        return {"n": self.n}

    def set_state(self, state):
        self.n = state["n"]


class Writable(Forgetful):
    """Publishes a writable array."""

    def get_outputs(self):
        return {"n": np.full((), float(self.n))}

    def get_state(self):
        return {"n": self.n}

    def set_state(self, state):
        self.n = state["n"]


def test_check_catches_forgotten_state():
    with pytest.raises(AssertionError, match="differs after set_state"):
        check_component(Forgetful)


def test_check_catches_forgotten_random_state():
    with pytest.raises(AssertionError, match="differs after set_state"):
        check_component(Random)


def test_check_catches_writable_outputs():
    with pytest.raises(AssertionError, match="read-only"):
        check_component(Writable)


def test_parameters_are_frozen_and_reject_unknown_keys():
    p = LinearODE.Parameters(a=-2.0)
    with pytest.raises(Exception):
        p.a = 1.0
    with pytest.raises(Exception, match="extra"):
        LinearODE.Parameters(colour="red")
    assert LinearODE.Parameters.model_json_schema()["properties"]["a"]["units"] == "s-1"


def test_registry_finds_entry_points_and_lists_names_when_unknown():
    assert registry.lookup("toy", "linear-ode") is LinearODE
    assert "linear-ode" in registry.available()["toy"]
    with pytest.raises(ScenarioError, match=r"unknown implementation 'nope' for kind 'toy'; registered: .*linear-ode"):
        registry.lookup("toy", "nope")


def test_units():
    assert conversion("hPa", "Pa") == (100.0, 0.0)
    assert conversion("km h-1", "m s-1")[0] == pytest.approx(1 / 3.6)
    assert conversion("degC", "K") == (1.0, 273.15)
    assert conversion("m", "s") is None
    assert conversion("K", "degC") == (1.0, -273.15)


def test_units_come_from_udunits_not_a_table():
    # symbols the old hand-written table did not know, read by cf-units (UDUNITS-2)
    assert conversion("mbar", "Pa") == pytest.approx((100.0, 0.0))
    assert conversion("degF", "degC") == pytest.approx((5 / 9, -160 / 9))
    assert conversion("g cm-3", "kg m-3") == pytest.approx((1000.0, 0.0))
    assert parse("W m-2").is_convertible(parse("kg s-3"))
    assert not is_known("furlongs per bogus") and conversion("bogus", "m") is None
    assert conversion("seconds since 1970-01-01", "s") is None   # reference times never convert on an edge
