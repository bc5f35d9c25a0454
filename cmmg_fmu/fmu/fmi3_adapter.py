"""The FMI 3.0 face of our FMI 2.0 slaves, for pythonfmu3 (``cmmg build --fmi 3``).

``Fmi3Adapter`` is a pythonfmu3 slave that holds one instance of an FMI 2.0 slave class of
this package and hands every call to it: the same variables in the same order (value
reference + 1; 0 is the independent variable ``time``), the same parameters, doSteps and
states, so an FMI 3.0 FMU computes what the FMI 2.0 FMU computes, to the bit. What pythonfmu3
lacks is supplied by fmu_build/fmi3.py and its status shim (fmu_build/shim3/fmi3_shim.c); the
shim talks to this class through three value references outside the modelDescription:

- ``START_TIME`` (set): fmi3EnterInitializationMode's startTime, which pythonfmu3 drops;
- ``EARLY_RETURN`` (set, 1.0 or 0.0): the host's earlyReturnAllowed;
- ``STEP_END`` (get): where the last doStep ended, the shim's lastSuccessfulTime.

With early return allowed, a doStep that would pass the slave's next event
(``next_event_time``: a bladder's void trigger and the events of its cycle) ends there, and
the shim reports earlyReturn = true: a host taking day-long steps sees each void at its time.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import math

from .pythonfmu_api import Fmi2Status

#: ``<root>._pythonfmu3``: the copy of pythonfmu3 an FMI 3.0 FMU ships (else the installed)
VENDORED = f"{__package__.rpartition('.')[0]}._pythonfmu3"
pythonfmu3 = importlib.import_module(
    VENDORED if importlib.util.find_spec(VENDORED) is not None else "pythonfmu3"
)
Fmi3Slave = pythonfmu3.Fmi3Slave
Fmi3Status = pythonfmu3.Fmi3Status
Fmi3Causality = pythonfmu3.Fmi3Causality
Fmi3Variability = pythonfmu3.Fmi3Variability

#: value references the shim uses (fmu_build/shim3/fmi3_shim.c defines the same numbers)
START_TIME = 0x7FFFFF00
EARLY_RETURN = 0x7FFFFF01
STEP_END = 0x7FFFFF02

_KINDS = {"Real": pythonfmu3.Float64, "Integer": pythonfmu3.Int32, "Boolean": pythonfmu3.Boolean}
_CATCH = (KeyError, IndexError, TypeError, ValueError)


class Fmi3Adapter(Fmi3Slave):
    """An FMI 2.0 slave (``inner_class``, set by the FMU's entry module) as a pythonfmu3
    co-simulation slave."""

    inner_class: type

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        inner = self.inner_class(
            instance_name=kwargs["instance_name"],
            resources=kwargs.get("resources"),
            visible=kwargs.get("visible", False),
        )
        inner.log = self._inner_log  # its refusals reach the host through pythonfmu3
        self.inner = inner
        for key in ("author", "description", "license", "version", "copyright"):
            setattr(self, key, getattr(inner, key, None))
        experiment = getattr(inner, "default_experiment", None)
        if experiment is not None:
            self.default_experiment = pythonfmu3.DefaultExperiment(
                start_time=experiment.start_time,
                stop_time=experiment.stop_time,
                step_size=experiment.step_size,
            )
        self.time = 0.0
        self._step_end = 0.0
        self._early_return = False
        self._logged = 0  # the worst status the inner slave logged in the current call
        self.register_variable(
            pythonfmu3.Float64(
                "time",
                causality=Fmi3Causality.independent,
                variability=Fmi3Variability.continuous,
                description="Simulation time",
            )
        )
        for vr, var in inner.vars.items():
            self._register(vr, var)

    def _register(self, vr: int, var) -> None:
        kind = _KINDS[type(var).__name__]
        setter = None
        if var.setter is not None:
            setter = lambda value, vr=vr: self.inner.vars[vr].setter(value)  # noqa: E731
        self.register_variable(
            kind(
                var.name,
                causality=getattr(Fmi3Causality, var.causality.name),
                variability=getattr(Fmi3Variability, var.variability.name),
                description=var.description,
                getter=lambda vr=vr: self.inner.vars[vr].getter(),
                setter=setter,
            ),
            nested=False,
        )

    def _inner_log(self, msg, status=Fmi2Status.ok, category=None, debug=False) -> None:
        self._logged = max(self._logged, int(status))
        self.log(msg, Fmi3Status(int(status)), category, debug)

    def _error(self, message: str) -> None:
        self._logged = max(self._logged, int(Fmi3Status.error))
        self.log(message, Fmi3Status.error)

    # ----------------------------------------------------------------- life cycle
    def enter_initialization_mode(self):
        self._call(self.inner.enter_initialization_mode)

    def exit_initialization_mode(self):
        self._call(self.inner.exit_initialization_mode)

    def terminate(self):
        self._call(self.inner.terminate)

    def do_step(self, current_time: float, step_size: float) -> bool:
        end = current_time + step_size
        if self._early_return and math.isfinite(end):
            event = self._next_event()
            if current_time < event < end:
                step_size = event - current_time
        self._logged = 0
        self._call(self.inner.do_step, current_time, step_size)
        if self._logged < Fmi3Status.error:  # a refused step leaves the time where it was
            self.time = self._step_end = current_time + step_size
        return True

    def _next_event(self) -> float:
        """The inner slave's next event time, inf if it has none or cannot say."""
        method = getattr(self.inner, "next_event_time", None)
        event = None if method is None else self._call(method)
        return math.inf if event is None else event

    def _call(self, method, *args):
        try:
            return method(*args)
        except Exception as err:  # noqa: BLE001 - pythonfmu3 makes any exception fatal
            self._error(f"{method.__name__} failed: {type(err).__name__}: {err}")
            return None

    # ----------------------------------------------------------------- values
    def get_float64(self, vrs):
        if list(vrs) == [STEP_END]:
            return [self._step_end]
        return self._get(super().get_float64, vrs, 0.0)

    def set_float64(self, vrs, values):
        vrs = list(vrs)
        if vrs == [START_TIME]:
            self.time = self._step_end = float(values[0])
            self._call(self.inner.setup_experiment, float(values[0]))
            return
        if vrs == [EARLY_RETURN]:
            self._early_return = bool(values[0])
            return
        if 0 in vrs:
            self._error("setFloat64 refused: time (value reference 0) is not set by a host")
            return
        self._set(super().set_float64, vrs, values)

    def get_int32(self, vrs):
        return self._get(super().get_int32, vrs, 0)

    def set_int32(self, vrs, values):
        self._set(super().set_int32, vrs, values)

    def get_boolean(self, vrs):
        return self._get(super().get_boolean, vrs, False)

    def set_boolean(self, vrs, values):
        self._set(super().set_boolean, vrs, values)

    def _get(self, method, vrs, zero):
        try:
            return method(vrs)
        except _CATCH as err:
            self._error(f"{method.__name__} refused for value references {list(vrs)}: {err}")
            return [zero] * len(vrs)

    def _set(self, method, vrs, values) -> None:
        try:
            method(vrs, values)
        except _CATCH as err:
            self._error(f"{method.__name__} refused for value references {list(vrs)}: {err}")

    # ----------------------------------------------------------------- FMU state
    def _get_fmu_state(self) -> dict:
        return {"inner": self.inner._get_fmu_state(), "time": self.time}

    def _set_fmu_state(self, state) -> None:
        valid = isinstance(state, dict) and set(state) == {"inner", "time"}
        if not (valid and isinstance(state["time"], float) and math.isfinite(state["time"])):
            why = state.get("invalid") if isinstance(state, dict) else None
            self._error(f"setFMUState refused: {why or 'not a state of this FMU'}")
            return
        self._logged = 0
        self.inner._set_fmu_state(state["inner"])
        if self._logged < Fmi3Status.error:
            self.time = self._step_end = state["time"]

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> dict:
        """The decoded state, or ``{"invalid": why}`` for ``_set_fmu_state`` to refuse."""
        try:
            return json.loads(state.decode("utf-8"))
        except (UnicodeDecodeError, ValueError, RecursionError) as err:
            return {"invalid": f"not a serialized state of this FMU ({err})"}
