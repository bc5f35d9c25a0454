"""The FMU's slave class driven directly in this process, without FMI: the reference for the
FMI overhead (issue 7) and a way to run the master without building an FMU.

``InProcessHost`` has ``FMUHost``'s interface and calls the same ``CMMGBladder`` methods that
pythonfmu's binary calls behind fmpy, so a run gives the same rows as through the FMU (a test
checks it). A call after which the slave logged at error status raises fmpy's
``FMICallException``, as the FMU's fmi2Error makes fmpy do. Ctrl-C and SIGTERM are held back
while a call changes the slave's state, as ``FMUHost`` holds them during an FMI call
(``interrupts``): a KeyboardInterrupt inside ``do_step`` would leave the slave half-updated.
"""

from __future__ import annotations

from collections.abc import Iterable

from fmpy.fmi1 import FMICallException
from pythonfmu.enums import Fmi2Status

from .. import __version__
from ..fmu.bladder_slave import CMMGBladder
from . import interrupts
from .host import HeldOutputs

_ERROR = 3  # fmi2Error


class InProcessHost:
    """One ``CMMGBladder`` instance, accessed by variable name like ``FMUHost``."""

    def __init__(self, instance_name: str = "cmmg"):
        self.slave = CMMGBladder(instance_name=instance_name)
        self._vr = {v.name: vr for vr, v in self.slave.vars.items()}
        self._type = {v.name: type(v).__name__ for v in self.slave.vars.values()}
        self._held = HeldOutputs(
            ((v.name, self._type[v.name], vr) for vr, v in self.slave.vars.items()
             if v.causality.name == "output"),
            {"Integer": self._get_ints, "Boolean": self._get_bools},
        )  # fmt: skip
        self.t = 0.0
        #: The slave is this package's own code: its version is the build a checkpoint names.
        self.identity = {"in_process": __version__}
        interrupts.acquire()

    def _check(self, function: str) -> None:
        """Raise if the slave logged an error during the last call (the queue is emptied, as
        pythonfmu's binary empties it after each call)."""
        queue, self.slave.log_queue = self.slave.log_queue, []
        errors = [m for m in queue if m.status.value >= Fmi2Status.error.value]
        if errors:
            raise FMICallException(function, _ERROR) from RuntimeError(
                "; ".join(m.msg for m in errors)
            )

    def start(self, values: dict[str, float | bool], start_time: float = 0.0) -> None:
        """Set parameters and inputs in initialisation mode and enter step mode."""
        self._held.clear()
        with interrupts.held():
            self.slave.setup_experiment(start_time)
            self.slave.enter_initialization_mode()
            self.set(values)
            self.slave.exit_initialization_mode()
            self._check("fmi2ExitInitializationMode")
            self.t = start_time

    def set(self, values: dict[str, float | bool]) -> None:
        """Set variables by name (Real and Boolean)."""
        reals = {k: float(v) for k, v in values.items() if self._type[k] == "Real"}
        bools = {k: bool(v) for k, v in values.items() if self._type[k] == "Boolean"}
        self._held.clear()
        with interrupts.held():
            if reals:
                self.slave.set_real([self._vr[k] for k in reals], list(reals.values()))
            if bools:
                self.slave.set_boolean([self._vr[k] for k in bools], list(bools.values()))
            self._check("fmi2SetReal")

    def get(self, names: Iterable[str]) -> dict[str, float]:
        """Values of Real variables by name."""
        return self._held.reals(list(names), self._get_reals)

    def _get_reals(self, names: list[str]) -> list[float]:
        values = self.slave.get_real([self._vr[n] for n in names])
        self._check("fmi2GetReal")
        return values

    def get_int(self, name: str) -> int:
        if self._held.holds(name):
            return self._held.get(name)
        return self._get_ints([self._vr[name]])[0]

    def get_bool(self, name: str) -> bool:
        if self._held.holds(name):
            return self._held.get(name)
        return self._get_bools([self._vr[name]])[0]

    def _get_ints(self, vrs: list[int]) -> list[int]:
        values = self.slave.get_integer(vrs)
        self._check("fmi2GetInteger")
        return values

    def _get_bools(self, vrs: list[int]) -> list[bool]:
        values = self.slave.get_boolean(vrs)
        self._check("fmi2GetBoolean")
        return [bool(x) for x in values]

    def step(self, h: float) -> None:
        self._held.clear()
        with interrupts.held():  # the host's time moves with the slave's
            self.slave.do_step(self.t, h)
            self._check("fmi2DoStep")
            self.t += h

    def save(self):
        """A saved state (time and held outputs included); ``free_state`` is a no-op kept for
        the interface."""
        return self.slave._get_fmu_state(), self.t, self._held.snapshot()

    def restore(self, saved) -> None:
        self._held.clear()
        with interrupts.held():
            state, self.t, held = saved
            self.slave._set_fmu_state(state)
            self._check("fmi2SetFMUstate")
            self._held.reinstate(held)

    def free_state(self, saved) -> None:
        pass

    def serialize(self) -> bytes:
        """The slave's whole state as bytes (what fmi2SerializeFMUstate holds)."""
        return self.slave._fmu_state_to_bytes(self.slave._get_fmu_state())

    def deserialize(self, data: bytes, t: float) -> None:
        """Restore a state from ``serialize`` (the host's time is ``t``)."""
        self._held.clear()
        with interrupts.held():
            self.slave._set_fmu_state(self.slave._fmu_state_from_bytes(data))
            self._check("fmi2SetFMUstate")
            self.t = t

    def close(self) -> None:
        try:
            self.slave.terminate()
        finally:
            interrupts.release()
