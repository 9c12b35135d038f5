"""An FMI 3.0 co-simulation FMU for the tests: dy/dt = k (u - y), units K on u and y."""

import math

from pythonfmu3 import Float64, Fmi3Causality, Fmi3Slave, Fmi3Variability, Unit


class Lag3(Fmi3Slave):
    author = "kegon tests"
    description = "first-order lag dy/dt = k (u - y), FMI 3"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k = 2.0
        self.u = 1.0
        self.y = 0.0
        self.time = 0.0
        self.register_units([Unit("K", K=1)])
        self.register_variable(Float64("time", causality=Fmi3Causality.independent))
        self.register_variable(Float64("k", causality=Fmi3Causality.parameter, variability=Fmi3Variability.tunable))
        self.register_variable(Float64("u", causality=Fmi3Causality.input, unit="K"))
        self.register_variable(Float64("y", causality=Fmi3Causality.output, unit="K"))

    def do_step(self, current_time, step_size):
        self.y = self.u + (self.y - self.u) * math.exp(-self.k * step_size)
        self.time = current_time + step_size
        return True
