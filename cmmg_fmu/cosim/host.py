"""A host for one FMU instance on fmpy's FMU2Slave: access by variable name, state rollback."""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
from collections.abc import Callable, Iterable
from contextlib import contextmanager
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

from . import interrupts

#: Extractions are named after their process, so that those of a killed process can be found.
EXTRACT_PREFIX = "cmmg-fmu-"


def remove_stale_extractions() -> None:
    """Remove FMU extractions in the temporary directory whose process no longer exists (a
    run killed with SIGKILL cannot remove its own)."""
    for path in Path(tempfile.gettempdir()).glob(f"{EXTRACT_PREFIX}*-*"):
        pid = path.name[len(EXTRACT_PREFIX) :].split("-", 1)[0]
        if pid.isdigit() and int(pid) != os.getpid() and not pid_alive(int(pid)):
            shutil.rmtree(path, ignore_errors=True)


def pid_alive(pid: int) -> bool:
    """Whether a process with this id exists (on this machine)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


#: The bladder's time of the next event, which the master reads before every step: it comes
#: along with every read of Reals (a trace's samples, a void's metrics) and is held.
WITH_EVERY_REAL = ("t_next_event",)


class HeldOutputs:
    """An FMU's Integer and Boolean outputs, each type read in one call for all of its value
    references at its first read after the FMU's state changed, and held until the next
    change (a step, a set, a restore). A master reads ``phase``, ``cycle_count`` and
    ``armed`` several times between two steps: each read was one FMI call of 10-12 us through
    pythonfmu (30,866 fmi2GetInteger calls in a boo_gf1 run), where one call a step does."""

    def __init__(self, outputs: Iterable[tuple[str, str, int]], readers: dict[str, Callable]):
        """``outputs``: (name, type, value reference) of the outputs to hold; ``readers``:
        type -> the function that reads a list of value references of that type."""
        self._groups: dict[str, tuple[list[str], list[int]]] = {}
        outputs = list(outputs)
        #: Reals read along with every read of Reals, and held (``reals``)
        self.companions = [name for name, kind, _ in outputs if name in WITH_EVERY_REAL]
        for name, kind, vr in outputs:
            if kind in readers:
                names, vrs = self._groups.setdefault(kind, ([], []))
                names.append(name)
                vrs.append(vr)
        self._kind = {name: kind for kind, (names, _) in self._groups.items() for name in names}
        self._readers = readers
        self._held: dict[str, dict] = {}

    def holds(self, name: str) -> bool:
        return name in self._kind

    def get(self, name: str):
        kind = self._kind[name]
        values = self._held.get(kind)
        if values is None:
            names, vrs = self._groups[kind]
            values = dict(zip(names, self._readers[kind](vrs), strict=True))
            self._held[kind] = values
        return values[name]

    def reals(self, names: list[str], read: Callable[[list[str]], list[float]]) -> dict:
        """Real outputs by name: ``read(names)`` reads them in one call, together with the
        companions not asked for, which are then held; companions alone come from them."""
        held = self._held.get("Real")
        if held is not None and all(n in held for n in names):
            return {n: held[n] for n in names}
        asked = names + [n for n in self.companions if n not in names]
        values = dict(zip(asked, read(asked), strict=True))
        if self.companions:
            self._held["Real"] = {n: values[n] for n in self.companions}
        return {n: values[n] for n in names}

    def clear(self) -> None:
        """Forget the held values: the FMU's state changes (or may have changed)."""
        self._held.clear()

    def snapshot(self) -> dict:
        """The values held now, for ``reinstate`` after a restore of the FMU's state now."""
        return dict(self._held)  # the groups are replaced, never changed in place

    def reinstate(self, snapshot: dict) -> None:
        """Hold ``snapshot`` again: the FMU is back in the state it was taken in (an FMU's
        outputs are a function of its state: that is what fmi2SetFMUstate restores)."""
        self._held = dict(snapshot)


def _file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as file:
        for block in iter(lambda: file.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


class FMUHost:
    """One instantiated co-simulation FMU, reused for a whole run (fmpy users report crashes
    after thousands of instantiations: fmpy issues #110, #608)."""

    def __init__(self, fmu_path: str | Path, instance_name: str = "cmmg"):
        self.md = read_model_description(str(fmu_path))
        #: What this host runs: a checkpoint records it and resumes only on the same build.
        self.identity = {"guid": self.md.guid, "sha256": _file_sha256(Path(fmu_path))}
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.type = {v.name: v.type for v in self.md.modelVariables}
        self._held = HeldOutputs(
            ((v.name, v.type, v.valueReference) for v in self.md.modelVariables
             if v.causality == "output"),
            {"Integer": self._get_ints, "Boolean": self._get_bools},
        )  # fmt: skip
        remove_stale_extractions()
        self._unzip = extract(
            str(fmu_path), unzipdir=tempfile.mkdtemp(prefix=f"{EXTRACT_PREFIX}{os.getpid()}-")
        )
        # Every FMI call holds SIGINT/SIGTERM back until it returns: a KeyboardInterrupt
        # inside the Python slave's doStep would be its fmi2Fatal (interrupts.py).
        interrupts.acquire()
        try:
            self.slave = interrupts.GuardedSlave(
                FMU2Slave(
                    guid=self.md.guid,
                    unzipDirectory=self._unzip,
                    modelIdentifier=self.md.coSimulation.modelIdentifier,
                    instanceName=instance_name,
                )
            )
            self.slave.instantiate()
            self._holds_signals = True
        except BaseException:
            interrupts.release()
            shutil.rmtree(self._unzip, ignore_errors=True)
            raise
        self.t = 0.0
        # an instance that refused a call is in the FMI error state, where fmi2Terminate is
        # not allowed: close() then frees it without a (refused, logged) terminate
        self.failed = False

    def start(self, values: dict[str, float | bool], start_time: float = 0.0) -> None:
        """Set parameters and inputs in initialisation mode and enter step mode."""
        self.failed = False
        self._held.clear()
        with interrupts.held(), self._failing():  # initialisation is one unit: all or none
            self.slave.setupExperiment(startTime=start_time)
            self.slave.enterInitializationMode()
            self.set(values)
            self.slave.exitInitializationMode()
            self.t = start_time

    @contextmanager
    def _failing(self):
        """Remember that a call inside the block was refused."""
        try:
            yield
        except FMICallException:
            self.failed = True
            raise

    def reset(self) -> None:
        """Return the instance to its state after instantiation (fmi2Reset), also from the
        error state, so that it can be started again."""
        self._held.clear()
        with interrupts.held():
            self.slave.reset()
            self.t = 0.0
            self.failed = False

    def set(self, values: dict[str, float | bool]) -> None:
        """Set variables by name (Real and Boolean)."""
        reals = {k: v for k, v in values.items() if self.type[k] == "Real"}
        bools = {k: v for k, v in values.items() if self.type[k] == "Boolean"}
        self._held.clear()
        with self._failing():
            if reals:
                vrs = [self.vr[k] for k in reals]
                self.slave.setReal(vrs, [float(v) for v in reals.values()])
            if bools:
                vrs = [self.vr[k] for k in bools]
                self.slave.setBoolean(vrs, [bool(v) for v in bools.values()])

    def get(self, names: Iterable[str]) -> dict[str, float]:
        """Values of Real variables by name."""
        return self._held.reals(list(names), self._get_reals)

    def _get_reals(self, names: list[str]) -> list[float]:
        return self.slave.getReal([self.vr[n] for n in names])

    def get_int(self, name: str) -> int:
        if self._held.holds(name):
            return self._held.get(name)
        return self.slave.getInteger([self.vr[name]])[0]

    def get_bool(self, name: str) -> bool:
        if self._held.holds(name):
            return self._held.get(name)
        return bool(self.slave.getBoolean([self.vr[name]])[0])

    def _get_ints(self, vrs: list[int]) -> list[int]:
        return list(self.slave.getInteger(vrs))

    def _get_bools(self, vrs: list[int]) -> list[bool]:
        return [bool(x) for x in self.slave.getBoolean(vrs)]

    def step(self, h: float) -> None:
        self._held.clear()
        with interrupts.held(), self._failing():  # the host's time moves with the FMU's
            self.slave.doStep(currentCommunicationPoint=self.t, communicationStepSize=h)
            self.t += h

    def save(self):
        """An opaque saved state (time and held outputs included); free it with
        ``free_state``."""
        return self.slave.getFMUstate(), self.t, self._held.snapshot()

    def restore(self, saved) -> None:
        state, t, held = saved
        self._held.clear()
        with interrupts.held():
            self.slave.setFMUstate(state)
            self.t = t
            self._held.reinstate(held)

    def free_state(self, saved) -> None:
        self.slave.freeFMUstate(saved[0])

    def serialize(self) -> bytes:
        """The FMU's whole state as bytes (fmi2SerializeFMUstate)."""
        with interrupts.held():  # no state left unfreed by a signal between the calls
            state = self.slave.getFMUstate()
            try:
                return bytes(self.slave.serializeFMUstate(state))
            finally:
                self.slave.freeFMUstate(state)

    def deserialize(self, data: bytes, t: float) -> None:
        """Restore a state from ``serialize`` (the host's time is ``t``)."""
        self._held.clear()
        with interrupts.held():
            state = self.slave.deSerializeFMUstate(data)
            try:
                with self._failing():
                    self.slave.setFMUstate(state)
            finally:
                self.slave.freeFMUstate(state)
            self.t = t

    def close(self) -> None:
        """Terminate and free the instance and remove the extracted files."""
        try:
            if not self.failed:
                self.slave.terminate()
        except FMICallException:
            pass  # an instance in the error state cannot terminate; it is freed all the same
        finally:
            try:
                self.slave.freeInstance()
            finally:
                shutil.rmtree(self._unzip, ignore_errors=True)
                if self._holds_signals:  # once, also if close() is called again
                    self._holds_signals = False
                    interrupts.release()  # delivers a signal held back during the last calls
