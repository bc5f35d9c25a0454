"""The floor of the benchmark suite: a pythonfmu slave whose doStep does nothing.

Built by ``benchmarks/suite.py`` with pythonfmu's FmuBuilder; one output so that a host has
something to read.
"""

from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class NoOpSlave(Fmi2Slave):
    """A co-simulation slave with one constant output and an empty doStep."""

    author = "cmmg-fmu developers"
    description = "no-op pythonfmu slave: the per-call cost of pythonfmu and fmpy"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y = 0.0
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time: float, step_size: float) -> bool:
        return True
