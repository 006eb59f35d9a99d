"""A pythonfmu test FMU for the bench: one variable of each FMI 2.0 type, ends by Discard."""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Boolean, Integer, Real, String


class PyTestFmu(Fmi2Slave):
    author = "harpoon bench tests"
    description = "Counter with Real, Integer, Boolean and String variables"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.x = 0.0
        self.counter = 0
        self.flag = False
        self.label = "py"
        self.stop_at = 1e300
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("x", causality=Fmi2Causality.output))
        self.register_variable(Integer("counter", causality=Fmi2Causality.output))
        self.register_variable(Boolean("flag", causality=Fmi2Causality.output))
        self.register_variable(String("label", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))
        self.register_variable(Real("stop_at", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable))

    def do_step(self, current_time, step_size):
        if current_time + step_size > self.stop_at + 1e-12:
            return False
        self.x += step_size * self.u
        self.counter += 1
        self.flag = self.counter % 2 == 0
        return True
