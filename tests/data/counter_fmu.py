"""An FMU with Integer, Boolean and String variables: count += step each step; odd = count is odd."""

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String


class Counter(Fmi2Slave):
    author = "kegon tests"
    description = "counts steps: Integer and Boolean outputs (ports), a String output (left out)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.step = 1
        self.count = 0
        self.odd = False
        self.level = 0.0
        self.label = "even"
        self.register_variable(Integer("step", causality=Fmi2Causality.input, variability=Fmi2Variability.discrete))
        self.register_variable(Integer("count", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))
        self.register_variable(Boolean("odd", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))
        self.register_variable(Real("level", causality=Fmi2Causality.output))
        self.register_variable(String("label", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))

    def do_step(self, current_time, step_size):
        self.count += self.step
        self.odd = self.count % 2 == 1
        self.level = 0.5 * self.count
        self.label = "odd" if self.odd else "even"
        return True
