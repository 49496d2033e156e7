"""A pythonfmu3 FMI 3.0 FMU with every type pythonfmu3 has (tests/test_foreign_types.py builds it).

Per type an input, a tunable parameter and an output: f64 (Float64), i32, i64, u64 out = in + p, b (Boolean)
out = in xor p, s (String) out = p + in, e (an Enumeration Mode: off 1, slow 2, fast 3) out = max(in, p).
n (Int32) counts the steps taken, odd says whether n is odd, s_len is the length of s_out. The outputs follow
at exitInitializationMode and after every doStep.
"""

from enum import Enum

from pythonfmu3 import Boolean, Fmi3Causality, Fmi3Slave, Fmi3Variability, Float64, Int32, Int64, String, UInt64
from pythonfmu3.variable_types import EnumerationType
from pythonfmu3.variables import Arrayable, Enumeration as _Enumeration


class Enumeration(_Enumeration, Arrayable):
    """pythonfmu3 0.3.4's Enumeration lacks the scalar shape its get_int64/set_int64 ask every variable for."""

    def __init__(self, name, **kwargs):
        _Enumeration.__init__(self, name, **kwargs)
        Arrayable.__init__(self, [])


class Mode(Enum):
    off = 1
    slow = 2
    fast = 3


class Types3(Fmi3Slave):
    author = "cosot tests"
    description = "every FMI 3.0 type pythonfmu3 has: out = in (+) p; n counts steps"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.f64_in, self.f64_p = 0.0, 1.5
        self.i32_in, self.i32_p = 0, 2
        self.i64_in, self.i64_p = 0, 3
        self.u64_in, self.u64_p = 0, 4
        self.b_in, self.b_p = False, False
        self.s_in, self.s_p = "", "p:"
        self.e_in, self.e_p = 1, 2
        self.n = 0
        self.time = 0.0
        self._outputs()
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous))
        kinds = (("f64", Float64), ("i32", Int32), ("i64", Int64), ("u64", UInt64), ("b", Boolean), ("s", String))
        for name, kind in kinds:
            self.register_variable(kind(f"{name}_in", causality=Fmi3Causality.input, start=getattr(self, f"{name}_in")))
            self.register_variable(kind(f"{name}_p", causality=Fmi3Causality.parameter,
                                        variability=Fmi3Variability.tunable, start=getattr(self, f"{name}_p")))
            self.register_variable(kind(f"{name}_out", causality=Fmi3Causality.output))
        mode = EnumerationType("Mode", values=Mode)
        for var in (Enumeration("e_in", causality=Fmi3Causality.input, start=1),
                    Enumeration("e_p", causality=Fmi3Causality.parameter, variability=Fmi3Variability.tunable, start=2),
                    Enumeration("e_out", causality=Fmi3Causality.output)):
            self.register_variable(var, var_type=mode)
        self.register_variable(Int32("n", causality=Fmi3Causality.output))
        self.register_variable(Boolean("odd", causality=Fmi3Causality.output))
        self.register_variable(Int32("s_len", causality=Fmi3Causality.output))

    def _outputs(self):
        self.f64_out = self.f64_in + self.f64_p
        self.i32_out = self.i32_in + self.i32_p
        self.i64_out = self.i64_in + self.i64_p
        self.u64_out = self.u64_in + self.u64_p
        self.b_out = self.b_in != self.b_p
        self.s_out = self.s_p + self.s_in
        self.e_out = max(self.e_in, self.e_p)
        self.odd = self.n % 2 == 1
        self.s_len = len(self.s_out)

    def exit_initialization_mode(self):
        self._outputs()

    def do_step(self, current_time, step_size):
        self.n += 1
        self.time = current_time + step_size
        self._outputs()
        return True
