"""The pythonfmu slave of ``CMMGBladder.fmu``: the micturition cycle behind the FMI interface.

Every FMI entry point is guarded: a Python exception inside pythonfmu becomes fmi2Fatal and
destroys the instance, so bad input is refused by logging at error status instead (the FMU's
status shim, see fmu_build/shim, turns that into fmi2Error) and the previous valid value is
kept. Parameters may be set one by one, so their consistency is checked when they are applied:
at the end of initialisation and at the start of each doStep.
"""

from __future__ import annotations

import copy
import math

from .. import __version__
from ..parameters import (
    bladder_from_values,
    inputs_from_values,
    settings_from_values,
)
from ..parameters import get as get_parameter_set
from ..parameters.checks import ParameterError, check_parameters
from ..physics.external_outlet import ExternalOutlet, OutletInputs
from ..physics.micturition import (
    TRAJECTORY_OUTPUTS,
    CycleState,
    Inputs,
    InputsError,
    IntegrationError,
    Micturition,
    VoidMetrics,
)
from .guarded import GuardedSlave
from .interface import VARIABLES, Variable
from .pythonfmu_api import (
    Boolean,
    DefaultExperiment,
    Fmi2Causality,
    Fmi2Variability,
    Integer,
    Real,
)

_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean}
NO_EVENT = 1e300  # t_next_event when no event is pending (FMI outputs must be finite)
_INPUT_NAMES = ("Q_in", "alpha", "P_c", "stimulus")
_DISPLAY_TO_STATE = {  # output name -> key of VoidMetrics
    f"last_void.{k}": k
    for k in (
        "volume",
        "residual",
        "duration",
        "Q_max",
        "Q_mean",
        "P_max",
        "P_fill_max",
        "lambda_F",
        "lambda_V",
        "lambda_m_F",
        "lambda_m_V",
        "t_trigger",
        "t_end",
        "time_to_Q_max",
        "P_det_Q_max",
        "voiding_efficiency",
        "BOOI",
        "BCI",
    )
} | {"last_void_class.BOOI": "BOOI_class", "last_void_class.BCI": "BCI_class"}


def _cycle_inputs(v: dict) -> Inputs:
    """The cycle's inputs; with an external outlet they carry the urethra's flow Q_out."""
    inputs = inputs_from_values(v)
    if v["external_outlet"]:
        return OutletInputs(**vars(inputs), Q_out=v["Q_out"])
    return inputs


#: The outputs' two parts, each computed when first read after a step: those of the
#: trajectory (P, V, ...; TRAJECTORY_OUTPUTS) and those of the cycle's state (phase, counts,
#: the last void, t_next_event). A master that reads only the latter at a flow stop leaves
#: the relaxation unintegrated (decision 46).
_OUTPUT_PARTS = frozenset(("trajectory", "state"))


class CMMGBladder(GuardedSlave):
    """CMMG bladder (Cheng et al. 2022): spherical constrained-mixture membrane with the
    micturition cycle of Section 2.4, inputs inflow/urethra/stimulus, outputs P, Q, V."""

    author = "cmmg-fmu developers"
    description = (
        "CMMG urinary bladder (Cheng et al. 2022, doi:10.1016/j.jmbbm.2022.105337): "
        "filling, reflex contraction, voiding and leakage of a spherical constrained-mixture "
        "membrane; sham rat parameters by default"
    )
    license = "MIT"
    version = __version__
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=180000.0, step_size=2.0)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._values: dict[str, float | bool] = dict(get_parameter_set("sham").values())
        self._applied: dict | None = None
        self._initialized = False
        self._cycle: Micturition | None = None
        self._out: dict[str, float | int | bool] = {}
        # Outputs are computed when first read after a change, not at every doStep: a host
        # stepping at 10 ms reads a few of them, if any (issue 7, doStep within 3x a no-op's).
        self._stale = _OUTPUT_PARTS
        self._pending = True  # values set since the last _apply
        self._last_checked: tuple[dict, tuple] | None = None  # see _checked_parts
        self._last_void: tuple[dict, dict] | None = None  # see _state_outputs
        self._can_void_at: tuple | None = None  # see _can_void
        for var in VARIABLES:
            self._register(var)
        self._refresh_outputs()

    # ----------------------------------------------------------------- registration
    def _register(self, var: Variable) -> None:
        kind = _TYPES[var.type]
        causality = getattr(Fmi2Causality, var.causality)
        variability = getattr(Fmi2Variability, var.variability)
        if var.causality == "output":
            part = "trajectory" if var.name in TRAJECTORY_OUTPUTS else "state"
            getter, setter = (lambda n=var.name, part=part: self._outputs(part)[n]), None
        else:
            getter = lambda n=var.name: self._values[n]  # noqa: E731
            setter = lambda value, v=var: self._set(v, value)  # noqa: E731
        self.register_variable(
            kind(
                var.name,
                causality=causality,
                variability=variability,
                description=var.description,
                getter=getter,
                setter=setter,
            ),
            nested=False,
        )

    def _set(self, var: Variable, value) -> None:
        try:
            if var.type == "Boolean":
                value = bool(value)
            elif var.type == "Real":
                value = float(value)
                if not math.isfinite(value):
                    raise ParameterError(f"{var.name} = {value!r} is not a finite number")
                if var.min is not None and value < var.min:
                    raise ParameterError(f"{var.name} = {value!r} is below its minimum {var.min}")
                if var.max is not None and value > var.max:
                    raise ParameterError(f"{var.name} = {value!r} is above its maximum {var.max}")
                if var.name == "alpha" and value <= 0.0:
                    raise ParameterError(f"alpha = {value!r} Pa.s/m3 must be > 0")
            if var.variability == "fixed" and self._initialized and value != self._values[var.name]:
                raise ParameterError(
                    f"{var.name} is a fixed parameter and cannot change after initialisation "
                    f"(tried {value!r}); reset the FMU first"
                )
            self._values[var.name] = value
            self._pending = True
        except (ParameterError, TypeError, ValueError) as err:
            self._error(f"refused: {err}")

    # ----------------------------------------------------------------- FMI life cycle
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._start_time = float(start_time)

    def exit_initialization_mode(self):
        try:
            self._apply()
            self._initialized = True
            self._stale = _OUTPUT_PARTS
        except (ParameterError, InputsError) as err:
            self._error(f"cannot initialise: {err}")
        except Exception as err:  # noqa: BLE001 - never let an exception reach pythonfmu
            self._error(f"cannot initialise: {type(err).__name__}: {err}")

    def do_step(self, current_time: float, step_size: float) -> bool:
        try:
            if not (math.isfinite(step_size) and step_size > 0.0):
                self._error(f"doStep refused: communication step size {step_size!r} must be > 0")
                return True
            if not self._initialized or self._cycle is None:
                self._error("doStep refused: the FMU is not initialised")
                return True
            t = self._cycle.state.t
            if abs(current_time - t) > 1e-9 * max(1.0, abs(t)):
                self._error(
                    f"doStep refused: currentCommunicationPoint {current_time!r} s does "
                    f"not continue from the FMU's time {t!r} s"
                )
                return True
            self._apply()
            self._cycle.advance(current_time + step_size)
            self._stale = _OUTPUT_PARTS
        except (ParameterError, InputsError) as err:
            self._error(f"doStep at t = {current_time} s refused: {err}")
        except Exception as err:  # noqa: BLE001 - a solver failure must not kill the host
            self._error(f"doStep at t = {current_time} s failed: {type(err).__name__}: {err}")
        return True

    def next_event_time(self) -> float:
        """t_next_event [s] with the values set since the last doStep applied, as the next
        doStep applies them first: where an FMI 3.0 doStep with early return ends
        (cmmg_fmu/fmu/fmi3_adapter.py). inf before initialisation, with no event pending, or
        with values the next doStep refuses (it reports them)."""
        if not self._initialized or self._cycle is None:
            return math.inf
        try:
            self._apply()
        except (ParameterError, InputsError):
            return math.inf
        self._stale = self._stale | {"state"}
        t_event = self._outputs("state")["t_next_event"]
        return math.inf if t_event >= NO_EVENT else t_event

    # ----------------------------------------------------------------- model
    def _apply(self) -> None:
        """Hand changed parameters and inputs to the cycle (after checking them)."""
        if self._cycle is not None and (not self._pending or self._applied == self._values):
            self._pending = False
            return
        if self._cycle is None:
            check_parameters(self._values)
            self._cycle = self._make_cycle(self._values)
        else:
            self._cycle.update(*self._checked_parts())
        self._applied = dict(self._values)
        self._pending = False

    def _checked_parts(self) -> tuple:
        """The bladder, inputs and settings of the current values, checked. The last ones
        are kept: a probe of the G&R coupling applies new values, and after its restore the
        real run applies the same values again."""
        if self._last_checked is not None and self._last_checked[0] == self._values:
            return self._last_checked[1]
        v = self._values
        check_parameters(v)
        parts = (bladder_from_values(v), _cycle_inputs(v), settings_from_values(v))
        self._last_checked = (dict(v), parts)
        return parts

    def _make_cycle(self, v: dict) -> Micturition | ExternalOutlet:
        cycle = ExternalOutlet if v["external_outlet"] else Micturition
        return cycle(
            bladder_from_values(v),
            _cycle_inputs(v),
            settings_from_values(v),
            V_start=v["V_start"],
            t_start=getattr(self, "_start_time", 0.0),
        )

    def _outputs(self, part: str) -> dict:
        if part in self._stale:
            self._refresh(part)
        return self._out

    def _refresh_outputs(self) -> None:
        """Compute every output now."""
        self._refresh("trajectory")
        self._refresh("state")

    def _refresh(self, part: str) -> None:
        """Compute the outputs of ``part``: the trajectory's or the cycle state's."""
        self._stale = self._stale - {part}  # also if refused: the error is logged once a step
        if self._cycle is None:
            self._out = self._initial_outputs()
            return
        try:
            out = self._cycle.outputs() if part == "trajectory" else self._state_outputs()
        except IntegrationError as err:  # a lazy segment read at a time no step entered
            self._error(f"outputs at t = {self._cycle.state.t} s: {err}; kept previous")
            return
        if all(map(math.isfinite, out.values())):  # ints and bools are finite
            self._out.update(out)
            return
        bad = ", ".join(k for k, v in out.items() if not math.isfinite(v))
        self._error(f"outputs not finite at t = {self._cycle.state.t} s: {bad}; kept previous")

    def _state_outputs(self) -> dict:
        state = self._cycle.state
        # the last void's outputs change with the cycle's ``last``, which a void replaces
        if self._last_void is None or self._last_void[0] is not state.last:
            metrics = {name: state.last.get(key, 0) for name, key in _DISPLAY_TO_STATE.items()}
            self._last_void = (state.last, metrics)
        return self._last_void[1] | {
            "phase": state.phase,
            "cycle_count": state.cycle_count,
            "can_void": self._can_void(),
            "armed": state.armed,
            "t_next_event": min(self._cycle.next_event_time(), NO_EVENT),
        }

    def _can_void(self) -> bool:
        """The cycle's ``can_void``, a pressure evaluation that depends on the parameters and
        inputs only: kept until the cycle's bladder, inputs or settings are replaced."""
        c, held = self._cycle, self._can_void_at
        parts = (c.bladder, c.inputs, c.settings)
        if held is None or any(a is not b for a, b in zip(parts, held[0], strict=True)):
            held = self._can_void_at = (parts, c.can_void())
        return held[1]

    def _initial_outputs(self) -> dict:
        """Outputs before initialisation: the start state computed without a cycle."""
        v = self._values
        bladder = bladder_from_values(v)
        lam = bladder.stretch(v["V_start"])
        P = bladder.passive_pressure(lam)
        out = {
            "P": P,
            "Q": 0.0,
            "V": v["V_start"],
            "R": lam * bladder.R_0,
            "lambda": lam,
            "lambda_m": lam / bladder.lambda_Rm,
            "S": 0.0,
            "P_passive": P,
            "P_active": 0.0,
            "V_outflow": 0.0,
            "V_inflow": 0.0,
            "t_next_event": NO_EVENT,
            "phase": 0,
            "cycle_count": 0,
            "can_void": True,
            "armed": True,
        }
        metrics = VoidMetrics()
        out.update({name: getattr(metrics, key) for name, key in _DISPLAY_TO_STATE.items()})
        return out

    # ----------------------------------------------------------------- FMU state
    def _get_fmu_state(self) -> dict:
        # ``applied`` and the cycle state's dicts are replaced, never changed in place, so
        # they are shared; ``values`` is changed by every set
        saved = _SavedState(
            values=dict(self._values),
            applied=self._applied,
            initialized=self._initialized,
            start_time=getattr(self, "_start_time", 0.0),
            cycle=None if self._cycle is None else self._cycle.get_state(),
        )
        saved.cycle = copy.copy(self._cycle)  # its parameters, inputs and current segment
        return saved

    def _set_fmu_state(self, state: dict) -> None:
        try:
            if type(state) is _SavedState:
                self._restore_saved(state)
                return
            if "invalid" in state:
                raise ValueError(state["invalid"])
            _check_state(state, self._values)
            state = _copy_state(state)
            self._values = state["values"]
            self._start_time = state["start_time"]
            self._initialized = state["initialized"]
            self._cycle, self._applied = None, state["applied"]
            if state["cycle"] is not None:
                # Rebuild with the values the saved cycle ran on; pending changes in
                # ``values`` are applied by the next doStep, as in the original run.
                self._cycle = self._make_cycle(self._applied)
                self._cycle.set_state(state["cycle"])
            self._pending = True
            self._refresh_outputs()
        except Exception as err:  # noqa: BLE001
            self._error(f"setFMUstate refused: the state is not one of this FMU's: {err}")

    def _restore_saved(self, saved: _SavedState) -> None:
        """Restore a state this slave saved (decision 50): what it holds was checked when it
        was set or computed, so it is not checked again, and the cycle comes back with the
        parameters, inputs and segment it had instead of being rebuilt from the values (a
        filling segment's trigger is a root solve). A serialized state, whatever its origin,
        is decoded to a plain dict and fully checked."""
        self._values = dict(saved["values"])
        self._start_time = saved["start_time"]
        self._initialized = saved["initialized"]
        self._applied = saved["applied"]
        self._cycle = copy.copy(saved.cycle)
        if self._cycle is not None:
            self._cycle.state = CycleState.from_dict(saved["cycle"])
        self._pending = True
        self._stale = _OUTPUT_PARTS  # computed when read, as after a doStep


class _SavedState(dict):
    """A state saved by ``_get_fmu_state``: the plain data that ``fmi2SerializeFMUstate``
    writes, and the cycle object it was taken from (``cycle``, a shallow copy). The cycle's
    parameters, inputs and settings are replaced by a change, never changed in place, and a
    segment is only ever integrated once, to the same trajectory, so the copy may share them
    with the running cycle."""

    __slots__ = ("cycle",)


#: Cycle-state fields that may be NaN (times of events that have not come in this episode).
_NON_NEGATIVE = ("V0", "V_out0", "V_in0", "V_out_trigger", "Q_max", "cycle_count")


def _copy_state(state: dict) -> dict:
    """A copy of a decoded state that shares nothing mutable with it: its dicts are copied
    at every level, and what they hold at the bottom (numbers, booleans, strings, None) is
    immutable (``_check_state`` refuses anything else on restore); deepcopy did the same,
    at a tenth of the speed."""
    return {k: _copy_state(v) if isinstance(v, dict) else v for k, v in state.items()}


def _check_state(state, current: dict) -> None:
    """Refuse (ValueError) a state that is not a saved state of this FMU, whatever its bytes:
    its keys and types, its parameter values (the check of initialisation) and the cycle's
    numbers (finite, volumes >= 0, a known phase). A state restores what it holds, so nothing
    unchecked may reach the cycle (a negative volume would run as if it were a bladder)."""
    if not isinstance(state, dict) or set(state) != {
        "values", "applied", "initialized", "start_time", "cycle",
    }:  # fmt: skip
        raise ValueError("its keys are not those of a saved state")
    for key in ("values", "applied"):
        v = state[key]
        if v is None and key == "applied":
            continue
        if not isinstance(v, dict) or set(v) != set(current):
            raise ValueError(f"{key} does not hold this FMU's parameters")
        check_parameters(v)
    if not isinstance(state["initialized"], bool):
        raise ValueError("initialized is not true or false")
    if not _real(state["start_time"]):
        raise ValueError(f"start_time = {state['start_time']!r} is not a finite number")
    cycle = state["cycle"]
    if cycle is None:
        return
    if state["applied"] is None or not isinstance(cycle, dict):
        raise ValueError("a cycle without the values it ran on")
    defaults = CycleState().to_dict()
    if set(cycle) != set(defaults):
        raise ValueError("the cycle's fields are not this FMU's")
    for name, default in defaults.items():
        x = cycle[name]
        if isinstance(default, bool):
            ok = isinstance(x, bool)
        elif isinstance(default, int):
            ok = isinstance(x, int) and not isinstance(x, bool) and x >= 0
        elif isinstance(default, float):
            # a time not reached yet is NaN, as in a fresh cycle (CycleState's NaN defaults)
            may_be_nan = math.isnan(default)
            ok = _real(x) or (may_be_nan and isinstance(x, float) and math.isnan(x))
            ok = ok and not (name in _NON_NEGATIVE and x < 0.0)
        else:
            ok = isinstance(x, dict) and all(_real(y) for y in x.values())
        if not ok:
            raise ValueError(f"cycle.{name} = {x!r} is out of its range")
    if cycle["phase"] not in range(5):
        raise ValueError(f"cycle.phase = {cycle['phase']!r} is no phase (0-4)")


def _real(x) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
