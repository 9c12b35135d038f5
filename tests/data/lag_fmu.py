import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class Lag(Fmi2Slave):
    author = "kegon tests"
    description = "first-order lag dy/dt = k (u - y)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k = 2.0
        self.u = 1.0
        self.y = 0.0
        self.fail_at = -1.0
        self.register_variable(Real("k", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("fail_at", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        if 0 <= self.fail_at <= current_time:
            raise RuntimeError("failure requested by fail_at")
        self.y = self.u + (self.y - self.u) * math.exp(-self.k * step_size)
        return True
