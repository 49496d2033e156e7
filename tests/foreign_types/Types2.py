"""A pythonfmu FMI 2.0 FMU with every type pythonfmu has (tests/test_foreign_types.py builds it).

Per type an input, a tunable parameter and an output: r (Real) and i (Integer) out = in + p, b (Boolean)
out = in xor p, s (String) out = p + in. n counts the steps taken, odd says whether n is odd, s_len is the
length of s_out. The outputs follow at exitInitializationMode and after every doStep.
"""

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String


class Types2(Fmi2Slave):
    author = "cosot tests"
    description = "every FMI 2.0 type pythonfmu has: out = in (+) p; n counts steps"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.r_in, self.r_p = 0.0, 1.5
        self.i_in, self.i_p = 0, 2
        self.b_in, self.b_p = False, False
        self.s_in, self.s_p = "", "p:"
        self.n = 0
        self._outputs()
        for name, kind in (("r", Real), ("i", Integer), ("b", Boolean), ("s", String)):
            discrete = {} if kind is Real else {"variability": Fmi2Variability.discrete}
            self.register_variable(kind(f"{name}_in", causality=Fmi2Causality.input, **discrete))
            self.register_variable(kind(f"{name}_p", causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable))
            self.register_variable(kind(f"{name}_out", causality=Fmi2Causality.output, **discrete))
        self.register_variable(Integer("n", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))
        self.register_variable(Boolean("odd", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))
        self.register_variable(Integer("s_len", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))

    def _outputs(self):
        self.r_out = self.r_in + self.r_p
        self.i_out = self.i_in + self.i_p
        self.b_out = self.b_in != self.b_p
        self.s_out = self.s_p + self.s_in
        self.odd = self.n % 2 == 1
        self.s_len = len(self.s_out)

    def exit_initialization_mode(self):
        self._outputs()

    def do_step(self, current_time, step_size):
        self.n += 1
        self._outputs()
        return True
