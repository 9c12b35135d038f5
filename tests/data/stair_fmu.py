"""Like the Reference FMU Stair: an Integer output counting steps, and the FMU ends the simulation
itself (doStep returns discard) once it has reached ``stop_at``."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real


class Stair(Fmi2Slave):
    author = "kegon tests"
    description = "counter that ends the simulation at stop_at"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.counter = 0
        self.stop_at = 1.0
        self.register_variable(Real("stop_at", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Integer("counter", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))

    def do_step(self, current_time, step_size):
        if current_time + step_size > self.stop_at + 1e-9:
            return False  # pythonfmu turns this into fmi2Discard
        self.counter += 1
        return True
