"""The component contract and its conformance check — which must be able to fail."""

import numpy as np
import pydantic
import pytest

from kegon.components.toy import LinearODE, Sink, Source
from kegon.framework import registry
from kegon.framework.core import Component, ScenarioError, readonly, scalar
from kegon.framework.testing import check_component
from kegon.framework.units import conversion, is_known, parse


@pytest.mark.parametrize(
    "cls,params,inputs",
    [
        (LinearODE, {"hold": "linear", "max_step": 0.003}, {"u": np.array(0.3)}),
        (Source, {}, None),
        (Sink, {"max_step": 0.004}, {"y": np.array(0.5)}),
    ],
)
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


class Pickled(Forgetful):
    """Keeps its state in an object: a checkpoint cannot hold it without pickling code."""

    def get_state(self):
        return {"n": self.n, "clock": Forgetful()}

    def set_state(self, state):
        self.n = state["n"]


class OrderedState(Forgetful):
    """Returns an OrderedDict: not one of the plain types, so it would not come back as itself."""

    def get_state(self):
        import collections

        return collections.OrderedDict(n=self.n)

    def set_state(self, state):
        self.n = state["n"]


def test_check_requires_plain_data_state():
    with pytest.raises(
        AssertionError,
        match=r"Pickled.get_state\(\) is not plain data: state.clock: a "
        r".*Forgetful is not plain data",
    ):
        check_component(Pickled)
    with pytest.raises(AssertionError, match=r"not plain data: state: a collections.OrderedDict"):
        check_component(OrderedState)


def test_plain_data_survives_the_checkpoint_format_bit_identically():
    from kegon.framework import statedata

    rng = np.random.default_rng(5)
    state = {
        "a": np.arange(6, dtype=">i4").reshape(2, 3),
        "f": np.asfortranarray(np.ones((3, 2), np.float32)),
        "rng": rng.bit_generator.state,
        "big": 2**200,
        "neg": -(2**70),
        "x": 0.1,
        "nan": float("nan"),
        "z": -0.0,
        "t": (1, "a", None, True),
        "b": b"\x00\xff",
        "s": np.float64(2.5),
        "i": np.int64(3),
        "l": [np.zeros(0), {"k": 1}],
        5: "int key",
        "u": np.str_("h\u00e9"),
        "e": np.empty((0, 3)),
    }
    back = statedata.roundtrip(state)
    assert statedata.difference(state, back) is None
    assert back["f"].flags.f_contiguous and back["a"].dtype == np.dtype(">i4") and type(back["t"]) is tuple
    again = np.random.default_rng(0)
    again.bit_generator.state = back["rng"]
    assert again.random() == rng.random()
    assert statedata.difference({"x": 1.0}, {"x": 1}) is not None  # a float that became an int is a change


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
    with pytest.raises(pydantic.ValidationError):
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
    assert conversion("seconds since 1970-01-01", "s") is None  # reference times never convert on an edge
