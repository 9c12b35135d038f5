"""Toy components with exact answers, for testing the coupling machinery.

``linear-ode``: dx/dt = a·x + b·u on one scalar, u an input. Two of them, each reading the other's x,
split the linear system [[a1, b1], [b2, a2]] whose exact solution is a matrix exponential, so the
coupling error of each scheme can be measured.
``source``: publishes amplitude·sin(2π f t) (fed by nothing: the scheduler may record and replay it).
``sink``: integrates its input over time.
"""

from __future__ import annotations

import math
import time
from typing import Literal

import numpy as np

from kegon.framework.core import Component, Parameters, param, readonly, scalar


class LinearODE(Component):
    """dx/dt = a·x + b·u, integrated exactly for u held over each substep.

    ``hold: constant`` holds the input received for the window; ``linear`` interpolates from the input
    of the previous window to this one (evaluated at each substep's midpoint).
    """

    kind = "toy"
    impl = "linear-ode"

    class Parameters(Parameters):
        a: float = param(-1.0, units="s-1", description="self coefficient")
        b: float = param(0.5, units="s-1", description="coupling coefficient")
        x0: float = param(1.0, description="initial value")
        hold: Literal["constant", "linear"] = param("constant", description="input over the window")
        max_step: float | None = param(None, units="s", gt=0, description="largest substep")
        delay: float = param(0.0, units="s", ge=0, description="wall-clock sleep per step (to test killing a run)")
        nan_after: float | None = param(None, units="s", description="publish NaN from this time on (tests the guard)")

    inputs = (scalar("u", "1", description="the other component's x"),)
    outputs = (scalar("x", "1", view="scalar"),)

    def setup(self, context):
        super().setup(context)
        self.x = float(self.params.x0)
        self.u_prev = None
        self.window_start = context.t_start

    def set_inputs(self, values):
        super().set_inputs(values)
        # a new window begins: the previous window's input becomes the start of the linear ramp
        self.u_start = self.u_prev if self.u_prev is not None else float(values["u"])
        self.u_end = float(values["u"])
        self.u_prev = self.u_end
        self.window_start = None

    def do_step(self, t, dt):
        if self.window_start is None:
            self.window_start = t
        a, b = self.params.a, self.params.b
        if self.params.hold == "linear":
            s = (t + 0.5 * dt - self.window_start) / self.context.window
            u = self.u_start + s * (self.u_end - self.u_start)
        else:
            u = self.u_end
        growth = math.exp(a * dt)
        self.x = growth * self.x + (math.expm1(a * dt) / a if a else dt) * b * u
        if self.params.nan_after is not None and t + dt > self.params.nan_after:
            self.x = math.nan
        if self.params.delay:
            time.sleep(self.params.delay)

    def get_outputs(self, names=None):
        return {"x": readonly(np.float64(self.x))}

    def max_dt(self):
        return self.params.max_step

    def get_state(self):
        return {"x": self.x, "u_prev": self.u_prev}

    def set_state(self, state):
        self.x = state["x"]
        self.u_prev = state["u_prev"]


class Source(Component):
    """y(t) = amplitude · sin(2π · frequency · t)."""

    kind = "toy"
    impl = "source"

    class Parameters(Parameters):
        amplitude: float = param(1.0)
        frequency: float = param(1.0, units="s-1", ge=0)

    outputs = (scalar("y", "1", view="scalar"),)

    def setup(self, context):
        super().setup(context)
        self.t = context.t_start

    def do_step(self, t, dt):
        self.t = t + dt

    def get_outputs(self, names=None):
        p = self.params
        return {"y": readonly(np.float64(p.amplitude * math.sin(2 * math.pi * p.frequency * self.t)))}

    def get_state(self):
        return {"t": self.t}

    def set_state(self, state):
        self.t = state["t"]


class Sink(Component):
    """z(t) = ∫ u dt with u held over each step (left rectangle rule)."""

    kind = "toy"
    impl = "sink"

    class Parameters(Parameters):
        max_step: float | None = param(None, units="s", gt=0)

    inputs = (scalar("y", "1"),)
    outputs = (scalar("z", "s", view="scalar"),)

    def setup(self, context):
        super().setup(context)
        self.z = 0.0

    def do_step(self, t, dt):
        self.z += float(self.input_values["y"]) * dt

    def max_dt(self):
        return self.params.max_step

    def get_outputs(self, names=None):
        return {"z": readonly(np.float64(self.z))}

    def get_state(self):
        return {"z": self.z}

    def set_state(self, state):
        self.z = state["z"]
