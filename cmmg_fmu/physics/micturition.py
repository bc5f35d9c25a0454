"""The micturition cycle (Section 2.4 and 4.1): filling, reflex contraction, voiding, relaxation
and the leakage mode, with exact event handling.

Time runs in segments. A segment starts from an origin state and has fixed inputs, fixed
bladder parameters and one phase; it ends at its first event (trigger, flow start, flow peak,
Q_crit, flow stop, leak onset or end, relaxation end, failed contraction) or at a horizon.
Filling is solved in closed form (V = V_0 + Q_in t); every other phase integrates
dV/dt = Q_in - Q(P(V, S(t))) with scipy's solve_ivp and root-finds its events on the dense
output. A host that steps the cycle only *reads* segments; it never splits them, so results do
not depend on the host's step size. Segments are rebuilt from their origin, which is all a
saved state needs to hold, so a restored cycle continues bit-identically.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields

from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from .constitutive import stimulus_decay, stimulus_ramp
from .membrane import Bladder, radius_from_volume

FILLING, CONTRACTION, VOIDING, RELAXATION, LEAKING = range(5)

#: S reached by the ramp at which a contraction that produced no flow counts as failed.
S_FULL = 0.999
#: S below which relaxation ends and the stimulus is set to zero (t_end of Eq. 12).
S_OFF = 1e-3
#: Horizons (s) after which an open-ended segment is restarted from its end state.
HORIZON = {VOIDING: 3600.0, LEAKING: 86400.0, "external": 3600.0}
#: Guard against event loops: transitions allowed in one call of ``advance``.
MAX_TRANSITIONS = 100_000


class InputsError(ValueError):
    """An input or setting the cycle cannot run with; the message names it and its value."""


class IntegrationError(RuntimeError):
    """The integrator failed; the message names the phase and the time."""


@dataclass
class CycleSettings:
    """Settings of the micturition model (units in the field comments)."""

    k_m1: float = 1.0  # s, rise constant of S (Eq. 12; Appendix B)
    k_m2: float = 1.0  # s, decay constant of S (Eq. 12; Appendix B)
    Q_crit_fraction: float = 0.05  # 1, Q_crit = Q_max / 20 (Appendix B)
    leak_exit_margin: float = 0.02  # 1, end of the leaky phase (Section 4.2)
    external_stimulus: bool = False  # take S from Inputs.stimulus instead of Eq. 12
    rtol: float = 1e-8  # 1, integrator relative tolerance


@dataclass
class Inputs:
    """Boundary conditions of the bladder."""

    Q_in: float  # m3/s, inflow
    alpha: float  # Pa.s/m3, urethral resistance (Eq. 13)
    P_c: float  # Pa, cut-off pressure (Eq. 13)
    stimulus: float = 0.0  # 1, used with CycleSettings.external_stimulus

    def check(self) -> None:
        """Raise InputsError naming the first input that is out of its physical range."""
        for name in ("Q_in", "alpha", "P_c", "stimulus"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise InputsError(f"{name} = {value!r} is not a finite number")
        if self.alpha <= 0.0:
            raise InputsError(f"alpha = {self.alpha!r} Pa.s/m3 must be > 0")
        if self.Q_in < 0.0:
            raise InputsError(f"Q_in = {self.Q_in!r} m3/s must be >= 0")
        if self.P_c < 0.0:
            raise InputsError(f"P_c = {self.P_c!r} Pa must be >= 0")
        if not 0.0 <= self.stimulus <= 1.0:
            raise InputsError(f"stimulus = {self.stimulus!r} must lie in [0, 1]")


@dataclass
class VoidMetrics:
    """Metrics of one completed void (SI units)."""

    volume: float = 0.0  # m3 voided (integral of Q)
    residual: float = 0.0  # m3 left at the end of flow
    duration: float = 0.0  # s of flow
    Q_max: float = 0.0  # m3/s
    Q_mean: float = 0.0  # m3/s, volume / duration
    P_max: float = 0.0  # Pa, peak pressure during the void
    P_fill_max: float = 0.0  # Pa, passive pressure at the trigger
    lambda_F: float = 0.0  # tissue stretch at the onset of voiding (trigger)
    lambda_V: float = 0.0  # tissue stretch at the end of flow
    lambda_m_F: float = 0.0  # SMC stretch at the onset
    lambda_m_V: float = 0.0  # SMC stretch at the end
    t_trigger: float = 0.0  # s, time of the trigger


@dataclass
class CycleState:
    """All the state of the cycle: plain numbers, so it serialises to JSON."""

    t: float = 0.0
    phase: int = FILLING
    armed: bool = True  # a trigger at lambda_m >= lambda_m_h starts a contraction
    cycle_count: int = 0
    failed_contractions: int = 0
    # origin of the current segment
    t0: float = 0.0
    V0: float = 0.0
    V_out0: float = 0.0  # cumulative outflow, m3
    V_in0: float = 0.0  # cumulative inflow, m3
    # the current contraction/void episode
    t_trigger: float = math.nan
    t_flow_start: float = math.nan
    peak_found: bool = False
    t_crit: float = math.nan
    S_crit: float = 0.0
    t_relax_end: float = math.nan
    V_out_trigger: float = 0.0
    Q_max: float = 0.0
    P_max: float = 0.0
    onset: dict = field(default_factory=dict)
    last: dict = field(default_factory=lambda: asdict(VoidMetrics()))

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> CycleState:
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in names})


class _Segment:
    """A piece of trajectory from an origin; ``eval(t)`` gives (V, V_out)."""

    def __init__(self, t0: float, t_stop: float, event: str | None, evaluate):
        self.t0, self.t_stop, self.event, self._evaluate = t0, t_stop, event, evaluate

    def eval(self, t: float) -> tuple[float, float]:
        return self._evaluate(min(max(t, self.t0), self.t_stop))


class Micturition:
    """The micturition cycle of one bladder, advanced in time by ``advance``."""

    def __init__(
        self,
        bladder: Bladder,
        inputs: Inputs,
        settings: CycleSettings | None = None,
        V_start: float | None = None,
        t_start: float = 0.0,
    ):
        inputs.check()
        self.bladder, self.inputs = bladder, inputs
        self.settings = settings or CycleSettings()
        V = bladder.V_0 if V_start is None else V_start
        self.state = CycleState(t=t_start, t0=t_start, V0=V)
        self._segment: _Segment | None = None
        self._dispatch()

    # ----------------------------------------------------------------- public interface
    def advance(self, t_end: float) -> None:
        """Advance the cycle to time ``t_end`` (s), handling every event on the way."""
        for _ in range(MAX_TRANSITIONS):
            seg = self._current()
            if seg.t_stop > t_end:
                self.state.t = t_end
                return
            self.state.t = seg.t_stop
            self._transition(seg)
        raise IntegrationError(
            f"more than {MAX_TRANSITIONS} events before t = {t_end} s (phase {self.state.phase})"
        )

    def update(
        self,
        bladder: Bladder | None = None,
        inputs: Inputs | None = None,
        settings: CycleSettings | None = None,
    ) -> None:
        """Change parameters or inputs at the current time; restarts the segment if needed."""
        if inputs is not None:
            inputs.check()
        new = (bladder or self.bladder, inputs or self.inputs, settings or self.settings)
        if new == (self.bladder, self.inputs, self.settings):
            return
        self._reorigin()
        self.bladder, self.inputs, self.settings = new
        self._segment = None
        self._dispatch()

    def volumes(self) -> tuple[float, float, float]:
        """(V, cumulative outflow, cumulative inflow) in m3 at the current time."""
        V, V_out = self._current().eval(self.state.t)
        s = self.state
        return V, V_out, s.V_in0 + self.inputs.Q_in * (s.t - s.t0)

    def outputs(self) -> dict[str, float]:
        """Observable quantities at the current time (SI units)."""
        V, V_out, V_in = self.volumes()
        lam = self.bladder.stretch(V)
        S = self.stimulus(self.state.t)
        P_pass = self.bladder.passive_pressure(lam)
        P_act = self.bladder.active_pressure(lam, S)
        P = P_pass + P_act
        return {
            "P": P,
            "Q": self._flow(P),
            "V": V,
            "R": radius_from_volume(V),
            "lambda": lam,
            "lambda_m": lam / self.bladder.lambda_Rm,
            "S": S,
            "P_passive": P_pass,
            "P_active": P_act,
            "V_outflow": V_out,
            "V_inflow": V_in,
        }

    def can_void(self) -> bool:
        """Can a full contraction void to lambda_m_h - leak_exit_margin against P_c?

        The paper's end of the leaky phase (Section 4.2, MODEL_NOTES item 8).
        """
        b = self.bladder
        lam = b.lambda_Rm * (b.lambda_m_h - self.settings.leak_exit_margin)
        return b.pressure(lam, 1.0) > self.inputs.P_c

    def get_state(self) -> dict:
        """The whole state as plain data (JSON-serialisable)."""
        return self.state.to_dict()

    def set_state(self, data: dict) -> None:
        """Restore a state from ``get_state``; parameters and inputs must be restored too."""
        self.state = CycleState.from_dict(data)
        self._segment = None

    # ----------------------------------------------------------------- stimulus and flow
    def stimulus(self, t: float) -> float:
        """Stimulus S in effect at time t (Eq. 12 or the external input)."""
        s = self.state
        if self.settings.external_stimulus:
            return self.inputs.stimulus
        if s.phase in (FILLING, LEAKING):
            return 0.0
        if not math.isnan(s.t_crit) and t >= s.t_crit:
            return stimulus_decay(t - s.t_crit, s.S_crit, self.settings.k_m2)
        return stimulus_ramp(t - s.t_trigger, self.settings.k_m1)

    def _stimulus_rate(self, t: float) -> float:
        s, st = self.state, self.settings
        if st.external_stimulus or s.phase in (FILLING, LEAKING):
            return 0.0
        if not math.isnan(s.t_crit) and t >= s.t_crit:
            tau = t - s.t_crit
            if tau <= 0.0:
                return 0.0
            y = (tau / st.k_m2) ** 4
            return -s.S_crit * (4.0 * y / tau) / (1.0 + y) ** 2
        tau = t - s.t_trigger
        if tau <= 0.0:
            return 0.0
        x = (tau / st.k_m1) ** 4
        return (4.0 * x / tau) / (1.0 + x) ** 2

    def _flow(self, P: float) -> float:
        return (P - self.inputs.P_c) / self.inputs.alpha if P > self.inputs.P_c else 0.0

    # ----------------------------------------------------------------- segments
    def _current(self) -> _Segment:
        if self._segment is None:
            self._segment = self._build()
        return self._segment

    def _reorigin(self) -> None:
        """Make the current time the origin of a new segment (before a change of inputs)."""
        V, V_out, V_in = self.volumes()
        s = self.state
        s.t0, s.V0, s.V_out0, s.V_in0 = s.t, V, V_out, V_in

    def _build(self) -> _Segment:
        s = self.state
        if s.phase == FILLING and not self.settings.external_stimulus:
            return self._filling_segment()
        return self._ode_segment()

    def _filling_segment(self) -> _Segment:
        s, b, q = self.state, self.bladder, self.inputs.Q_in
        V0, V_out0, t0 = s.V0, s.V_out0, s.t0
        t_stop, event = math.inf, None
        if q > 0.0:
            candidates = []
            if s.armed:
                candidates.append((t0 + max(b.trigger_volume() - V0, 0.0) / q, "trigger"))
            V_leak = self._leak_onset_volume(V0)
            if V_leak is not None:
                candidates.append((t0 + max(V_leak - V0, 0.0) / q, "leak_start"))
            if candidates:
                t_stop, event = min(candidates)
        return _Segment(t0, t_stop, event, lambda t: (V0 + q * (t - t0), V_out0))

    def _leak_onset_volume(self, V: float) -> float | None:
        """First volume >= V at which the passive pressure reaches P_c, or None."""
        b, P_c = self.bladder, self.inputs.P_c
        lam = b.stretch(V)
        if b.passive_pressure(lam) >= P_c:
            return V
        lo = lam
        while lo < 50.0:
            hi = lo * 1.02 + 1e-3
            if b.passive_pressure(hi) >= P_c:
                root = brentq(lambda x: b.passive_pressure(x) - P_c, lo, hi, xtol=1e-14)
                return b.volume(root)
            lo = hi
        return None

    def _ode_segment(self) -> _Segment:
        s, st, b = self.state, self.settings, self.bladder
        scale = b.V_0
        q_in, P_c, alpha = self.inputs.Q_in, self.inputs.P_c, self.inputs.alpha
        t0 = s.t0

        def pressure(t: float, V: float) -> float:
            return b.pressure(b.stretch(V), self.stimulus(t))

        def rhs(t, y):
            Q = self._flow(pressure(t, y[0] * scale))
            return [(q_in - Q) / scale, Q / scale]

        def dP_dt(t, y):
            return self._pressure_rate(t, y[0] * scale)

        events, names = [], []

        def add(name, fun, direction):
            fun.terminal, fun.direction = True, direction
            events.append(fun)
            names.append(name)

        t_stop, horizon_event = self._horizon()
        if st.external_stimulus:
            add("flow_start", lambda t, y: pressure(t, y[0] * scale) - P_c, 1)
            add("flow_stop", lambda t, y: pressure(t, y[0] * scale) - P_c, -1)
        elif s.phase == CONTRACTION:
            add("flow_start", lambda t, y: pressure(t, y[0] * scale) - P_c, 1)
        elif s.phase == VOIDING:
            add("flow_stop", lambda t, y: pressure(t, y[0] * scale) - P_c, -1)
            if not s.peak_found:
                add("peak", dP_dt, -1)
            elif math.isnan(s.t_crit):
                q_crit = st.Q_crit_fraction * s.Q_max
                add("q_crit", lambda t, y: self._flow(pressure(t, y[0] * scale)) - q_crit, -1)
        elif s.phase == LEAKING:
            add("leak_stop", lambda t, y: b.passive_pressure(b.stretch(y[0] * scale)) - P_c, -1)
            if s.armed:
                V_trig = b.trigger_volume()
                add("trigger", lambda t, y: y[0] * scale - V_trig, 1)

        y0 = [s.V0 / scale, s.V_out0 / scale]
        if t_stop <= t0:
            return _Segment(t0, t0, horizon_event, lambda t: (s.V0, s.V_out0))
        method = "LSODA" if s.phase == LEAKING else "RK45"
        sol = solve_ivp(
            rhs, (t0, t_stop), y0, method=method, events=events or None, dense_output=True,
            rtol=st.rtol, atol=st.rtol * 1e-3,
        )
        if sol.status < 0:
            raise IntegrationError(f"solve_ivp failed in phase {s.phase} at t = {t0} s: "
                                   f"{sol.message}")
        event = horizon_event
        if sol.status == 1:
            for name, times in zip(names, sol.t_events, strict=True):
                if len(times):
                    t_stop, event = float(times[0]), name
                    break
        dense = sol.sol

        def evaluate(t: float) -> tuple[float, float]:
            y = dense(t)
            return max(float(y[0]) * scale, 0.0), float(y[1]) * scale

        return _Segment(t0, t_stop, event, evaluate)

    def _horizon(self) -> tuple[float, str]:
        s, st = self.state, self.settings
        if st.external_stimulus:
            return s.t0 + HORIZON["external"], "horizon"
        if s.phase == CONTRACTION:
            t_fail = s.t_trigger + st.k_m1 * (1.0 / (1.0 - S_FULL) - 1.0) ** 0.25
            return max(t_fail, s.t0), "failed"
        if s.phase == RELAXATION:
            return max(s.t_relax_end, s.t0), "relaxed"
        return s.t0 + HORIZON[s.phase], "horizon"

    # ----------------------------------------------------------------- transitions
    def _transition(self, seg: _Segment) -> None:
        """Apply the event that ends ``seg`` at ``self.state.t`` and start the next segment."""
        s = self.state
        V, V_out = seg.eval(s.t)
        V_in = s.V_in0 + self.inputs.Q_in * (s.t - s.t0)
        s.t0, s.V0, s.V_out0, s.V_in0 = s.t, V, V_out, V_in
        self._segment = None
        event = seg.event
        if event == "trigger":
            self._start_contraction(V)
        elif event == "leak_start":
            s.phase = LEAKING
        elif event == "leak_stop":
            s.phase = FILLING
        elif event == "flow_start":
            self._start_flow()
        elif event == "peak":
            self._record_peak(V)
        elif event == "q_crit":
            s.t_crit, s.S_crit = s.t, self.stimulus(s.t)
        elif event == "flow_stop":
            self._end_void(V, V_out)
        elif event == "failed":
            s.failed_contractions += 1
            s.armed = False
            self._start_relaxation()
        elif event == "relaxed":
            s.phase = FILLING
        self._dispatch()

    def _dispatch(self) -> None:
        """Apply the conditions that hold at a segment's origin (no event fires at t0)."""
        s, b = self.state, self.bladder
        if self.settings.external_stimulus:
            s.phase = self._external_phase()
            return
        if s.phase in (FILLING, LEAKING):
            if not s.armed and self.can_void():
                s.armed = True
            lam = b.stretch(s.V0)
            if s.armed and lam >= b.lambda_Rm * b.lambda_m_h:
                self._start_contraction(s.V0)
            elif s.phase == FILLING and b.passive_pressure(lam) > self.inputs.P_c:
                s.phase = LEAKING
        if s.phase == CONTRACTION and self._pressure_now(s.V0) > self.inputs.P_c:
            self._start_flow()
        if s.phase == VOIDING and not s.peak_found and self._pressure_rate(s.t, s.V0) <= 0.0:
            self._record_peak(s.V0)

    def _external_phase(self) -> int:
        s, inputs = self.state, self.inputs
        flowing = self._pressure_now(s.V0) > inputs.P_c
        if inputs.stimulus > 0.0:
            return VOIDING if flowing else CONTRACTION
        return LEAKING if flowing else FILLING

    def _pressure_now(self, V: float) -> float:
        return self.bladder.pressure(self.bladder.stretch(V), self.stimulus(self.state.t))

    def _pressure_rate(self, t: float, V: float) -> float:
        """dP/dt in Pa/s along the trajectory; its zero during flow is the flow peak."""
        b = self.bladder
        lam = b.stretch(V)
        S = self.stimulus(t)
        h = 1e-6 * lam
        dP_dlam = (b.pressure(lam + h, S) - b.pressure(lam - h, S)) / (2.0 * h)
        dV_dt = self.inputs.Q_in - self._flow(b.pressure(lam, S))
        dS_dt = self._stimulus_rate(t)
        return dP_dlam * lam / (3.0 * V) * dV_dt + b.active_pressure(lam, 1.0) * dS_dt

    def _start_contraction(self, V: float) -> None:
        s, b = self.state, self.bladder
        lam = b.stretch(V)
        s.phase = CONTRACTION
        s.t_trigger, s.t_flow_start, s.t_crit, s.S_crit = s.t, math.nan, math.nan, 0.0
        s.peak_found, s.Q_max, s.V_out_trigger = False, 0.0, s.V_out0
        s.P_max = b.passive_pressure(lam)
        s.onset = {
            "P_fill_max": s.P_max,
            "lambda_F": lam,
            "lambda_m_F": lam / b.lambda_Rm,
            "t_trigger": s.t,
        }

    def _start_flow(self) -> None:
        s = self.state
        s.phase = VOIDING
        s.t_flow_start = s.t

    def _record_peak(self, V: float) -> None:
        s = self.state
        P = self._pressure_now(V)
        s.peak_found = True
        s.P_max = max(s.P_max, P)
        s.Q_max = max(s.Q_max, self._flow(P))

    def _end_void(self, V: float, V_out: float) -> None:
        s, b = self.state, self.bladder
        lam = b.stretch(V)
        volume = V_out - s.V_out_trigger
        duration = s.t - s.t_flow_start
        s.last = asdict(
            VoidMetrics(
                volume=volume,
                residual=V,
                duration=duration,
                Q_max=s.Q_max,
                Q_mean=volume / duration if duration > 0.0 else 0.0,
                P_max=s.P_max,
                lambda_V=lam,
                lambda_m_V=lam / b.lambda_Rm,
                **s.onset,
            )
        )
        s.cycle_count += 1
        s.armed = True
        self._start_relaxation()

    def _start_relaxation(self) -> None:
        s, st = self.state, self.settings
        if math.isnan(s.t_crit):
            s.S_crit = self.stimulus(s.t)
            s.t_crit = s.t
        s.phase = RELAXATION
        s.t_relax_end = s.t_crit + st.k_m2 * max(s.S_crit / S_OFF - 1.0, 0.0) ** 0.25
