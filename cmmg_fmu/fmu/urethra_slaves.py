"""Small pythonfmu slaves to connect to ``CMMGBladder.fmu`` (external_outlet = true).

Three urethra FMUs, input ``P`` [Pa] and output ``Q`` [m3/s] (direct feedthrough: Q is
evaluated from the current P and parameters whenever it is read, so getReal after setReal(P)
is consistent), and one inflow FMU with output ``Q_in`` [m3/s]. Each FMU has its own slave
module (``<name>_slave.py`` beside this module, whose class fmu_build's generated entry
script imports) that defines the FMU's class as a subclass of one model class here. Their
``__init__`` is a remnant of the time these modules were pythonfmu's entry scripts: pythonfmu
0.7 releases a reference to its entry module's dict per instantiation, and a function
defined there held one more (fmu_build.build.ENTRY_TEMPLATE now balances it).

Default parameters of the urethras make the sham bladder void like the paper's linear urethra
(Eq. 13, sham P_c and alpha): each relation passes the sham void's peak flow Q_REF at the same
pressure as Eq. 13, P_c + alpha_sham Q_REF, and opens at P_c (docs/model.md, decision 24).
"""

from __future__ import annotations

import math

from .. import __version__
from ..parameters import get as get_parameter_set
from ..physics.outlets import (
    RHO_URINE,
    griffiths_compliance,
    griffiths_flow,
    purr_conductance,
    purr_flow,
)
from ..physics.urethra import linear_urethra_flow
from .guarded import GuardedSlave
from .interface import Variable
from .pythonfmu_api import Fmi2Causality, Fmi2Variability, Real

_SHAM = get_parameter_set("sham")
P_C_SHAM = _SHAM.value("P_c")  # Pa, Table 6
ALPHA_SHAM = _SHAM.value("alpha")  # Pa.s/m3, calibrated (docs/model.md, decision 9)
#: m3/s, peak flow of the sham void through the internal urethra (our run of the sham cycle,
#: `cmmg sham`; tests/test_outlet.py checks it): the flow at which the defaults match Eq. 13.
Q_REF = 1.1147e-7
DP_REF = ALPHA_SHAM * Q_REF  # Pa above the opening pressure at Q_REF (2475 Pa)
DAY = 86400.0


def _param(name, unit, display, description, start, source, min=None, max=None, positive=False):
    return Variable(
        name,
        "Real",
        "parameter",
        "tunable",
        description,
        unit,
        display,
        min,
        max,
        extra={"start": start, "source": source, "positive": positive},
    )


_P = Variable(
    "P", "Real", "input", "continuous", "Bladder (intravesical) pressure", "Pa", "kPa",
    extra={"start": 0.0, "source": "connect to the bladder's P"},
)  # fmt: skip
_Q = Variable(
    "Q", "Real", "output", "continuous", "Flow through the urethra at pressure P", "m3/s",
    "ml/s", 0.0, extra={"depends_on": ["P"]},
)  # fmt: skip

LINEAR_VARIABLES = [
    _P,
    _Q,
    _param("P_c", "Pa", "kPa", "Cut-off pressure: flow only while P > P_c (Eq. 13)",
           P_C_SHAM, "Table 6, P_c^sham", min=0.0),
    _param("alpha", "Pa.s/m3", "Pa/(ml/s)", "Urethral resistance (Eq. 13); > 0",
           ALPHA_SHAM, "calibrated to the 12 s sham void (docs/model.md, decision 9)", min=0.0,
           positive=True),
]  # fmt: skip

PURR_VARIABLES = [
    _P,
    _Q,
    _param("p_muo", "Pa", "kPa", "Minimal urethral opening pressure of the PURR (Schaefer 1990)",
           P_C_SHAM, "our choice: = Eq. 13's P_c^sham (Table 6)", min=0.0),
    _param("C", "m6/(Pa.s2)", None, "Conductance of p = p_muo + Q^2 / C (Schaefer 1990); > 0",
           purr_conductance(Q_REF, DP_REF),
           "our calibration: passes Q_REF at Eq. 13's sham pressure", min=0.0, positive=True),
]  # fmt: skip

GRIFFITHS_VARIABLES = [
    _P,
    _Q,
    _param("p_open", "Pa", "kPa", "Pressure at which the collapsible zone opens, A = 0",
           P_C_SHAM, "our choice: = Eq. 13's P_c^sham (Table 6)", min=0.0),
    _param("c_A", "m2/Pa", None, "Tube-law compliance, A = c_A (p - p_open) (Griffiths 1971); > 0",
           griffiths_compliance(Q_REF, DP_REF),
           "our calibration: passes Q_REF at Eq. 13's sham pressure", min=0.0, positive=True),
    _param("rho", "kg/m3", None, "Urine density", RHO_URINE, "urine ~ water", min=0.0,
           positive=True),
]  # fmt: skip

DIURNAL_VARIABLES = [
    Variable(
        "Q_in", "Real", "output", "continuous",
        "Urine production: Q_mean (1 + amplitude cos(2 pi (t - t_peak) / period))",
        "m3/s", "ml/day", 0.0,
    ),
    _param("Q_mean", "m3/s", "ml/day", "Mean urine production", _SHAM.value("Q_in"),
           "the sham inflow, 0.84 ml/day (Section 4.2)", min=0.0),
    _param("amplitude", "1", None, "Relative amplitude of the daily variation, in [0, 1]", 0.5,
           "illustrative (rats produce more urine in their active, dark phase)", 0.0, 1.0),
    _param("t_peak", "s", "h", "Time of peak production within the period", 0.0,
           "illustrative", min=0.0),
    _param("period", "s", "h", "Period of the rhythm", DAY, "circadian: one day", min=1.0,
           positive=True),
]  # fmt: skip


class AlgebraicSlave(GuardedSlave):
    """A slave whose outputs are functions of its inputs, parameters and time.

    Bad values are refused by logging at error status (the status shim turns that into
    fmi2Error) and the previous value is kept; no exception reaches pythonfmu.
    """

    VARIABLES: list[Variable] = []
    author = "cmmg-fmu developers"
    license = "MIT"
    version = __version__

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._values = {
            v.name: float(v.extra["start"]) for v in self.VARIABLES if v.causality != "output"
        }
        self._t = 0.0
        for var in self.VARIABLES:
            self._register(var)

    def outputs(self) -> dict[str, float]:
        """Output values at the current inputs, parameters and time."""
        raise NotImplementedError

    def _register(self, var: Variable) -> None:
        if var.causality == "output":
            getter, setter = (lambda n=var.name: self._output(n)), None
        else:
            getter = lambda n=var.name: self._values[n]  # noqa: E731
            setter = lambda value, v=var: self._set(v, value)  # noqa: E731
        self.register_variable(
            Real(
                var.name,
                causality=getattr(Fmi2Causality, var.causality),
                variability=getattr(Fmi2Variability, var.variability),
                description=var.description,
                getter=getter,
                setter=setter,
            ),
            nested=False,
        )

    def _output(self, name: str) -> float:
        try:
            value = self.outputs()[name]
        except (ArithmeticError, ValueError) as err:
            self._error(f"{name} cannot be computed: {err}")
            return 0.0
        return value if math.isfinite(value) else 0.0

    def _set(self, var: Variable, value) -> None:
        try:
            value = float(value)
        except (TypeError, ValueError):
            self._error(f"refused: {var.name} = {value!r} is not a number")
            return
        if not math.isfinite(value):
            self._error(f"refused: {var.name} = {value!r} is not a finite number")
        elif var.min is not None and value < var.min:
            self._error(f"refused: {var.name} = {value!r} is below its minimum {var.min}")
        elif var.max is not None and value > var.max:
            self._error(f"refused: {var.name} = {value!r} is above its maximum {var.max}")
        elif var.extra.get("positive") and value <= 0.0:
            self._error(f"refused: {var.name} = {value!r} must be > 0")
        else:
            self._values[var.name] = value

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._t = float(start_time)

    def do_step(self, current_time: float, step_size: float) -> bool:
        if not (math.isfinite(step_size) and step_size > 0.0):
            self._error(f"doStep refused: communication step size {step_size!r} must be > 0")
        else:
            self._t = float(current_time) + step_size
        return True

    def _get_fmu_state(self) -> dict:
        return {"values": dict(self._values), "t": self._t}

    def _set_fmu_state(self, state: dict) -> None:
        try:
            if "invalid" in state:
                raise ValueError(state["invalid"])
            self._values, self._t = dict(state["values"]), float(state["t"])
        except (KeyError, TypeError, ValueError) as err:
            self._error(f"setFMUstate refused: the state is not one of this FMU's: {err}")


class LinearUrethraModel(AlgebraicSlave):
    """The paper's linear urethra (Eq. 13): Q = (P - P_c) / alpha above P_c."""

    VARIABLES = LINEAR_VARIABLES
    description = "Linear urethra of Cheng et al. 2022, Eq. 13: Q = (P - P_c)/alpha for P > P_c"

    def outputs(self) -> dict[str, float]:
        v = self._values
        return {"Q": linear_urethra_flow(v["P"], v["P_c"], v["alpha"])}


class PURRUrethraModel(AlgebraicSlave):
    """Schaefer's passive urethral resistance relation, p = p_muo + Q^2 / C."""

    VARIABLES = PURR_VARIABLES
    description = "PURR urethra (Schaefer 1990): p = p_muo + Q^2/C"

    def outputs(self) -> dict[str, float]:
        v = self._values
        return {"Q": purr_flow(v["P"], v["p_muo"], v["C"])}


class GriffithsUrethraModel(AlgebraicSlave):
    """Collapsible-tube flow-controlling zone at the wave-speed limit (Griffiths 1971)."""

    VARIABLES = GRIFFITHS_VARIABLES
    description = "Collapsible-tube urethra (Griffiths 1971): Q = c_A (P - p_open)^1.5 / sqrt(rho)"

    def outputs(self) -> dict[str, float]:
        v = self._values
        return {"Q": griffiths_flow(v["P"], v["p_open"], v["c_A"], v["rho"])}


class DiurnalInflowModel(AlgebraicSlave):
    """An illustrative diurnal urine production, to drive the bladder's Q_in."""

    VARIABLES = DIURNAL_VARIABLES
    description = "Diurnal urine production: Q_mean (1 + a cos(2 pi (t - t_peak)/period))"

    def outputs(self) -> dict[str, float]:
        v = self._values
        phase = 2.0 * math.pi * (self._t - v["t_peak"]) / v["period"]
        return {"Q_in": v["Q_mean"] * (1.0 + v["amplitude"] * math.cos(phase))}
