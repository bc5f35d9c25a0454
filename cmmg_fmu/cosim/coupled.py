"""The bladder FMU coupled to a urethra FMU and/or an inflow source: a host for the master.

``CoupledHost`` has the methods of ``host.FMUHost`` that the G&R master uses (start, set, get,
get_int, get_bool, step, t, serialize, deserialize, close), so ``master.run`` drives it as it
drives one FMU. Inside ``step``:

- during an episode (trigger to relaxation end) it couples by Gauss-Seidel at
  ``coupling_step``: the bladder's P goes to the urethra, the urethra's Q back to the
  bladder's ``Q_out``, then both step;
- while filling it steps to the bladder's ``t_next_event`` with Q_out = 0 (the bladder finds
  its own trigger and leak onset);
- in the leaky state, where the bladder's passive P has reached the outlet's opening pressure
  (the P at which the urethra passes Q_in), it uses the quasi-steady leak Q_out = Q_in (the
  idea of the paper's Eq. 14), so days of leaking take no 10 ms steps; if the urethra passes
  more than twice Q_in there (G&R stiffened the wall) it drains by Gauss-Seidel first;
- it stops at every change of a piecewise-constant inflow and right after a void ends, so the
  master's G&R update happens at the end of flow (to within one coupling step).

Obstruction changes from the scenario (the master's ``set({"P_c", "alpha"})``) become urethra
parameters: ``[urethra].obstruction`` if given, else the mapping of ``obstruction_parameters``
(documented in docs/model.md, decision 25).
"""

from __future__ import annotations

import base64
import json
import math
from pathlib import Path

from ..physics.kernel_loader import KERNEL
from ..physics.micturition import CONTRACTION, RELAXATION, VOIDING
from ..physics.outlets import griffiths_compliance
from .builtin import INFLOW_MODELS, URETHRA_MODELS, builtin_fmu
from .host import FMUHost
from .inflow import SeriesInflow

EPISODE = (CONTRACTION, VOIDING, RELAXATION)
LEAK_RTOL = 1e-9  # relative band within which the passive P counts as at the opening pressure
DRAIN_FACTOR = 2.0  # the leak is quasi-steady while the urethra passes at most this x Q_in
Q_OPEN_MIN = 1e-15  # m3/s, flow that defines the opening pressure when Q_in = 0
P_SEARCH_MAX = 1e7  # Pa, highest opening pressure searched


class CouplingError(RuntimeError):
    """The coupled system cannot run (e.g. a urethra that never opens)."""


def obstruction_parameters(model: str, P_c: float, alpha: float) -> dict[str, float]:
    """Urethra parameters for an [obstruction] given as Eq. 13's (P_c [Pa], alpha [Pa.s/m3]).

    The linear urethra takes them as they are. PURR and Griffiths open at P_c and pass the
    sham peak flow Q_REF at P_c + alpha Q_REF, the pressure at which Eq. 13 passes it
    (their defaults are this mapping of the sham P_c and alpha).
    """
    from ..fmu.urethra_slaves import Q_REF

    if model == "linear":
        return {"P_c": P_c, "alpha": alpha}
    if model == "purr":
        return {"p_muo": P_c, "C": Q_REF / alpha}
    if model == "griffiths":
        return {"p_open": P_c, "c_A": griffiths_compliance(Q_REF, alpha * Q_REF)}
    raise ValueError(f"no obstruction mapping for urethra model {model!r}")


class FMUInflow:
    """An inflow FMU sampled every ``sample_step`` s (its output held over each interval)."""

    def __init__(self, path: Path, variable: str, parameters: dict, sample_step: float):
        self.host = FMUHost(path, instance_name="inflow")
        self.variable, self.step_size = variable, sample_step
        self.host.start(parameters)
        self._q = self.host.get([variable])[variable]

    def value(self, t: float) -> float:
        return self._q

    def next_change(self, t: float) -> float:
        return self.host.t + self.step_size

    def advance(self, t: float) -> None:
        """Step the FMU to t (a sample point) and read its output there."""
        if t > self.host.t:
            self.host.step(t - self.host.t)
            self._q = self.host.get([self.variable])[self.variable]


class CoupledHost:
    """The bladder FMU with an external urethra (optional) and an inflow source (optional)."""

    def __init__(self, bladder_fmu: str | Path, scenario, instance_name: str = "cmmg"):
        self.sc = scenario
        self.bladder = FMUHost(bladder_fmu, instance_name=instance_name)
        self.urethra = None
        self.inflow = None
        fmu_dir = Path(bladder_fmu).parent
        u = scenario.urethra
        if u is not None:
            path = u["model"]
            if path in URETHRA_MODELS:
                path = builtin_fmu(fmu_dir, *URETHRA_MODELS[path])
            self.urethra = FMUHost(path, instance_name="urethra")
            self.h = float(u["coupling_step"])
            self.p_var, self.q_var = u["pressure_variable"], u["flow_variable"]
        self._inflow_config = scenario.inflow
        self._fmu_dir = fmu_dir
        self.P_open = math.nan
        self.Q_in = math.nan
        # Values set since the last step: the bladder applies them at its next doStep, which may
        # start an episode, so its phase and t_next_event are only known after a short step.
        self._pending = False

    @property
    def t(self) -> float:
        return self.bladder.t

    # ------------------------------------------------------------------ set-up
    def start(self, values: dict) -> None:
        """Start all FMUs; the bladder switches to the external outlet if there is a urethra."""
        values = dict(values)
        if self.urethra is not None:
            self.urethra.start(self.sc.urethra["parameters"])
            values.update(external_outlet=True, Q_out=0.0)
        self._start_inflow()
        if self.inflow is not None:
            values["Q_in"] = self.inflow.value(0.0)
        self.Q_in = values["Q_in"]
        if self.urethra is not None:
            self.P_open = self._opening_pressure()
            values["P_c"] = self.P_open
        self.bladder.start(values)

    def _start_inflow(self) -> None:
        f = self._inflow_config
        if f is None:
            return
        if f["csv"] is not None:
            self.inflow = SeriesInflow(f["csv"], f["interpolation"], f["sample_step"])
            return
        path = f["fmu"]
        if path in INFLOW_MODELS:
            path = builtin_fmu(self._fmu_dir, *INFLOW_MODELS[path])
        self.inflow = FMUInflow(path, f["variable"], f["parameters"], f["sample_step"])

    def _urethra_flow(self, P: float) -> float:
        self.urethra.set({self.p_var: P})
        return self.urethra.get([self.q_var])[self.q_var]

    def _opening_pressure(self) -> float:
        """The pressure [Pa] at which the urethra passes Q_in (brentq on the FMU), or the
        scenario's override. CouplingError if the urethra never passes Q_in, also with an
        override: its voids would never end, the run crawling at the coupling step."""
        target = max(self.Q_in, Q_OPEN_MIN)
        hi = 1e3
        while self._urethra_flow(hi) < target:
            hi *= 2.0
            if hi > P_SEARCH_MAX:
                raise CouplingError(
                    f"urethra {self.sc.urethra['model']}: {self.q_var} stays below Q_in = "
                    f"{target:g} m3/s up to {self.p_var} = {P_SEARCH_MAX:g} Pa; it never opens"
                )
        override = self.sc.urethra.get("opening_pressure")
        if override is not None:
            return float(override)
        flow = self._urethra_flow
        return KERNEL.brentq(lambda p: flow(p) - target, 0.0, hi, xtol=1e-9, rtol=1e-12)

    # ------------------------------------------------------------------ master interface
    def set(self, values: dict) -> None:
        """Set bladder variables; an obstruction (P_c, alpha) goes to the urethra instead."""
        values = dict(values)
        if self.urethra is not None and ("P_c" in values or "alpha" in values):
            self._set_outlet(values.pop("P_c", None), values.pop("alpha", None))
        if values:
            self.bladder.set(values)
            self._pending = True

    def _set_outlet(self, P_c, alpha) -> None:
        u, obstruction = self.sc.urethra, self.sc.obstruction
        is_obstruction = obstruction is not None and (P_c, alpha) == (
            obstruction["P_c"],
            obstruction["alpha"],
        )
        if is_obstruction and u["obstruction"] is not None:
            params = u["obstruction"]
        elif u["model"] in URETHRA_MODELS:
            params = obstruction_parameters(u["model"], P_c, alpha)
            if not is_obstruction:  # the release: back to the scenario's urethra
                params.update(u["parameters"])
        else:
            params = {k: v for k, v in u["parameters"].items() if k in u["obstruction"]}
            params |= {k: self._start_values[k] for k in u["obstruction"] if k not in params}
        self.urethra.set(params)
        self._update_opening()

    @property
    def _start_values(self) -> dict:
        return {v.name: float(v.start) for v in self.urethra.md.modelVariables if v.start}

    def _update_opening(self) -> None:
        self.P_open = self._opening_pressure()
        self.bladder.set({"P_c": self.P_open})
        self._pending = True

    def get(self, names):
        return self.bladder.get(names)

    def get_int(self, name: str) -> int:
        return self.bladder.get_int(name)

    def get_bool(self, name: str) -> bool:
        return self.bladder.get_bool(name)

    def step(self, h: float) -> None:
        """Advance by h s, or less: it stops right after a void ended."""
        t_end = self.bladder.t + h
        count = self.bladder.get_int("cycle_count")
        while True:  # at least one step: the master may ask for a few ulps to cross an event
            t_stop = min(t_end, self._apply_inflow())
            if self.urethra is None:
                self._step_both(t_stop - self.bladder.t)
            else:
                self._coupled_step(self.bladder.get_int("phase"), t_stop)
                if self.bladder.get_int("cycle_count") > count:
                    return
            if self.bladder.t >= t_end - 4.0 * math.ulp(t_end):
                return

    def _apply_inflow(self) -> float:
        """Set Q_in for the current interval; return the time of the next change."""
        if self.inflow is None:
            return math.inf
        t = self.bladder.t
        self.inflow.advance(t)
        q = self.inflow.value(t)
        if q != self.Q_in:
            self.Q_in = q
            self.bladder.set({"Q_in": q})
            self._pending = True
            if self.urethra is not None:
                self._update_opening()
        return self.inflow.next_change(t)

    def _coupled_step(self, phase: int, t_stop: float) -> None:
        out = self.bladder.get(["P", "t_next_event"])
        P, t = out["P"], self.bladder.t
        t_next = t + self.h if self._pending else out["t_next_event"]
        self._pending = False
        if phase in EPISODE:
            self._gauss_seidel(P, min(self.h, t_stop - t))
        elif P >= self.P_open * (1.0 - LEAK_RTOL):
            Q = self._urethra_flow(P)
            if Q > DRAIN_FACTOR * max(self.Q_in, Q_OPEN_MIN):
                self._gauss_seidel(P, min(self.h, t_stop - t))
            else:
                self.bladder.set({"Q_out": self.Q_in})
                self._step_both(min(t_stop, t_next) - t)
        else:
            self.bladder.set({"Q_out": 0.0})
            self._step_both(min(t_stop, t_next) - t)

    def _gauss_seidel(self, P: float, dt: float) -> None:
        """One explicit coupling step: P -> urethra -> Q -> bladder's Q_out, then step both."""
        self.bladder.set({"Q_out": self._urethra_flow(P)})
        self._step_both(dt)

    def _step_both(self, dt: float) -> None:
        dt = max(dt, 4.0 * math.ulp(self.bladder.t))
        self.bladder.step(dt)
        if self.urethra is not None:
            self.urethra.step(dt)

    # ------------------------------------------------------------------ checkpoints
    @property
    def identity(self) -> dict:
        """The builds of every FMU of the system (what a checkpoint resumes only on)."""
        hosts = {"bladder": self.bladder, "urethra": self.urethra}
        hosts["inflow"] = getattr(self.inflow, "host", None)
        return {name: h.identity for name, h in hosts.items() if h is not None}

    def serialize(self) -> bytes:
        """The state of every FMU and of the coupling, as bytes."""
        data = {
            "bladder": base64.b64encode(self.bladder.serialize()).decode("ascii"),
            "urethra": None
            if self.urethra is None
            else [base64.b64encode(self.urethra.serialize()).decode("ascii"), self.urethra.t],
            "inflow": None
            if not isinstance(self.inflow, FMUInflow)
            else [
                base64.b64encode(self.inflow.host.serialize()).decode("ascii"),
                self.inflow.host.t,
                self.inflow._q,
            ],
            "P_open": self.P_open,
            "Q_in": self.Q_in,
        }
        return json.dumps(data).encode("utf-8")

    def deserialize(self, data: bytes, t: float) -> None:
        """Restore from ``serialize`` (the host's time is t)."""
        d = json.loads(data.decode("utf-8"))
        self.bladder.deserialize(base64.b64decode(d["bladder"]), t)
        if d["urethra"] is not None:
            self.urethra.deserialize(base64.b64decode(d["urethra"][0]), d["urethra"][1])
        if d["inflow"] is not None:
            self.inflow.host.deserialize(base64.b64decode(d["inflow"][0]), d["inflow"][1])
            self.inflow._q = d["inflow"][2]
        self.P_open, self.Q_in = d["P_open"], d["Q_in"]

    def close(self) -> None:
        for host in (self.bladder, self.urethra, getattr(self.inflow, "host", None)):
            if host is not None:
                host.close()


def make_host(scenario, fmu_path: str | Path, instance_name: str):
    """The host a scenario needs: one FMU, or the coupled system."""
    if getattr(scenario, "urethra", None) is None and getattr(scenario, "inflow", None) is None:
        return FMUHost(fmu_path, instance_name=instance_name)
    return CoupledHost(fmu_path, scenario, instance_name=instance_name)
