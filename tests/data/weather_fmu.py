"""A weather FMU for the tests: surface temperature [K], pressure [hPa], vapour pressure [hPa] over time."""

import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class Weather(Fmi2Slave):
    author = "kegon tests"
    description = "diurnal-like surface weather: T = mean + amplitude sin(2 pi t / period)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.mean_temperature = 288.15
        self.amplitude = 10.0
        self.period = 4.0
        self.time = 0.0
        self.surface_temperature = self.mean_temperature
        self.surface_pressure = 1000.0
        self.surface_vapor_pressure = 10.0
        for name in ("mean_temperature", "amplitude", "period"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("time", causality=Fmi2Causality.local))  # in the FMU state for rollback
        for name in ("surface_temperature", "surface_pressure", "surface_vapor_pressure"):
            self.register_variable(Real(name, causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        self.time = current_time + step_size
        self.surface_temperature = self.mean_temperature + self.amplitude * math.sin(
            2 * math.pi * self.time / self.period
        )
        self.surface_vapor_pressure = 10.0 + 0.5 * math.sin(2 * math.pi * self.time / self.period)
        return True
