"""A stand-in urethra FMU for the SSP tests: Eq. 13 as its own small pythonfmu slave.

Input P [Pa], output Q = max(P - P_c, 0) / alpha [m3/s], tunable P_c [Pa] and alpha
[Pa.s/m3]. The defaults are deliberately not the sham values, so that a system built with
it behaves like the sham bladder only if the SSP's parameter values are applied. The module
name is unique (pythonfmu issue #228: slave modules with one name clash in a process).
"""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class CMMGTestUrethra(Fmi2Slave):
    author = "cmmg-fmu tests"
    description = "Linear urethra (Cheng et al. 2022, Eq. 13) for the SSP export tests"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.P = 0.0
        self.P_c = 0.0
        self.alpha = 1.0
        self.register_variable(Real("P", causality=Fmi2Causality.input))
        # Evaluated when read, so that Q always belongs to the current P (direct feedthrough).
        self.register_variable(Real("Q", causality=Fmi2Causality.output, getter=self._flow))
        for name in ("P_c", "alpha"):
            self.register_variable(
                Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable)
            )

    def _flow(self) -> float:
        return max(self.P - self.P_c, 0.0) / self.alpha

    def do_step(self, current_time, step_size):
        return True
