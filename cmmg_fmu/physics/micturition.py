"""The micturition cycle (Section 2.4 and 4.1): filling, reflex contraction, voiding, relaxation
and the leakage mode, with exact event handling.

Time runs in segments. A segment starts from an origin state and has fixed inputs, fixed
bladder parameters and one phase; it ends at its first event (trigger, flow start, flow peak,
Q_crit, flow stop, leak onset or end, relaxation end, failed contraction) or at a horizon.
Filling is solved in closed form (V = V_0 + Q_in t), and so is the steady leak: as the
paper does (Eq. 14, "used to determine the deformation of the bladder whilst in the leaky
state"), the leaking bladder sits where its passive pressure is alpha Q_in + P_c and leaks
exactly Q_in; the seconds-long transient into that state is not resolved (it moves less than
Q_in x 1 s of volume) and the bladder fills without outflow up to it. Every other phase,
including the draining of a bladder above its leak pressure, integrates
dV/dt = Q_in - Q(P(V, S(t))) with RK45 and root-finds its events on the dense output, in
one call of the segment kernel (kernel.py, compiled where it is built; decision 47). A host
that steps the cycle only *reads* segments; it never splits them, so results do not depend
on the host's step size. Segments are rebuilt from their origin, which is all a
saved state needs to hold, so a restored cycle continues bit-identically.

Time inside an episode (trigger to end of relaxation) is local: tau = t - t_ref with t_ref the
trigger time, so every void is integrated on the same clock whatever the absolute time, and
successive identical voids are identical to rounding (no drift from the absolute time's
floating-point resolution, which coarsens as a G&R run goes on for months).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from .constitutive import stimulus_decay, stimulus_ramp
from .kernel_loader import KERNEL
from .membrane import Bladder, radius_from_volume
from .urethra import leak_pressure, linear_urethra_flow
from .urodynamics import clinical_metrics

FILLING, CONTRACTION, VOIDING, RELAXATION, LEAKING = range(5)

#: S reached by the ramp at which a contraction that produced no flow counts as failed.
S_FULL = KERNEL.S_FULL
#: S below which relaxation ends and the stimulus is set to zero (t_end of Eq. 12).
S_OFF = 1e-3
#: Horizons (s) after which an open-ended segment is restarted from its end state.
HORIZON = {VOIDING: 3600.0, LEAKING: 3600.0, "external": 3600.0}
#: Relative pressure tolerance within which a leaking bladder counts as at its leak pressure.
LEAK_RTOL = 1e-9
#: A bladder draining down to its leak pressure counts as there within this many integrator
#: tolerances above it: RK45 approaches the equilibrium of the drain only to about its rtol
#: (the step grows to the stability limit and the state hovers there, within ~2e-6 of Eq. 14
#: at rtol 1e-6), so a band of 1e-9 was never entered and the drain never settled.
LEAK_SETTLE_RTOLS = 10.0
#: Guard against event loops: transitions allowed in a row without time advancing by more
#: than STALL_WINDOW. A long advance may hold any number of events (a year at a high inflow
#: is ten thousand voids); a stream of events that stands still is refused.
MAX_TRANSITIONS = 100_000
STALL_WINDOW = 1e-3  # s


def crit_flow(Q_max: float, Q_in: float, fraction: float) -> float:
    """Q_crit [m3/s] at which the stimulus starts to decay: Appendix B's Q_max / 20, taken on
    the flow in excess of the inflow, Q_in + fraction (Q_max - Q_in).

    With Q_in << Q_max (every void of the paper) this is Q_max / 20 to within Q_in. A void
    whose peak flow is below 20 Q_in (a contraction that barely overcomes P_c) would never
    reach Q_max / 20: its flow settles at Q_in with S = 1, a void that never ends
    (docs/model.md, decision 30).
    """
    return Q_in + fraction * (Q_max - Q_in)


#: The keys of ``CycleBase.outputs``: what needs the trajectory at the current time.
TRAJECTORY_OUTPUTS = (
    "P", "Q", "V", "R", "lambda", "lambda_m", "S", "P_passive", "P_active", "V_outflow",
    "V_inflow",
)  # fmt: skip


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
    t_end: float = 0.0  # s, time at which the flow stopped
    # clinical metrics (physics/urodynamics.py); the pressure is the detrusor pressure
    time_to_Q_max: float = 0.0  # s from flow start to Q_max
    P_det_Q_max: float = 0.0  # Pa, pressure at Q_max
    voiding_efficiency: float = 0.0  # 1, volume / (volume + residual)
    BOOI: float = 0.0  # Pa, PdetQmax - 2 cmH2O/(ml/s) Qmax
    BCI: float = 0.0  # Pa, PdetQmax + 5 cmH2O/(ml/s) Qmax
    BOOI_class: int = 0  # 0 unobstructed, 1 equivocal, 2 obstructed
    BCI_class: int = 0  # 0 weak, 1 normal, 2 strong


_METRICS = tuple(f.name for f in fields(VoidMetrics))


def _plain(m: VoidMetrics) -> dict:
    """``asdict(m)`` for its flat fields of numbers, without asdict's generic recursion (a
    void's metrics are recorded at every probe of the reference coupling)."""
    return {name: getattr(m, name) for name in _METRICS}


@dataclass
class CycleState:
    """All the state of the cycle: plain numbers, so it serialises to JSON.

    Times named ``tau`` are local, measured from ``t_ref`` (s); ``t`` is the host's time.
    """

    t: float = 0.0
    t_ref: float = 0.0  # the trigger time within an episode, else a recent origin time
    phase: int = FILLING
    armed: bool = True  # a trigger at lambda_m >= lambda_m_h starts a contraction
    leak_steady: bool = False  # leaking at the pressure of Eq. 14 (closed form)
    cycle_count: int = 0
    failed_contractions: int = 0
    # origin of the current segment
    tau0: float = 0.0
    V0: float = 0.0
    V_out0: float = 0.0  # cumulative outflow, m3
    V_in0: float = 0.0  # cumulative inflow, m3
    # the current contraction/void episode (local times)
    tau_flow_start: float = math.nan
    peak_found: bool = False
    tau_crit: float = math.nan
    S_crit: float = 0.0
    tau_relax_end: float = math.nan
    V_out_trigger: float = 0.0
    Q_max: float = 0.0
    P_max: float = 0.0
    tau_Q_max: float = math.nan  # local time of Q_max in the episode
    P_Q_max: float = 0.0  # pressure at Q_max
    onset: dict = field(default_factory=dict)
    last: dict = field(default_factory=lambda: _plain(VoidMetrics()))

    def to_dict(self) -> dict:
        """A copy as plain data (what ``asdict`` gives, without its generic recursion: the
        FMU copies its state at every probe of the G&R coupling)."""
        data = {name: getattr(self, name) for name in _STATE_FIELDS}
        data["onset"], data["last"] = dict(self.onset), dict(self.last)
        return data

    @classmethod
    def from_dict(cls, data: dict) -> CycleState:
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in names})


_STATE_FIELDS = tuple(f.name for f in fields(CycleState))


def passive_volume_at(b: Bladder, V: float, P: float) -> float | None:
    """First volume >= V [m3] at which the passive pressure reaches P [Pa], or None. The
    passive pressure is the kernel's law at S = 0 (``Bladder.passive_pressure`` to the bit)."""
    lam = b.stretch(V)
    law = b.pressure_function()
    if law(lam, 0.0) >= P:
        return V
    lo = lam
    while lo < 50.0:
        hi = lo * 1.02 + 1e-3
        if law(hi, 0.0) >= P:
            root = KERNEL.brentq(lambda x: law(x, 0.0) - P, lo, hi, xtol=1e-14)
            return b.volume(root)
        lo = hi
    return None


def begin_episode(s: CycleState, b: Bladder) -> None:
    """Start a contraction at the segment origin (t_ref already at the trigger)."""
    lam = b.stretch(s.V0)
    s.phase = CONTRACTION
    s.tau_flow_start, s.tau_crit, s.S_crit = math.nan, math.nan, 0.0
    s.peak_found, s.Q_max, s.V_out_trigger = False, 0.0, s.V_out0
    s.tau_Q_max, s.P_Q_max = math.nan, 0.0
    s.P_max = b.passive_pressure(lam)
    s.onset = {
        "P_fill_max": s.P_max,
        "lambda_F": lam,
        "lambda_m_F": lam / b.lambda_Rm,
        "t_trigger": s.t_ref,
    }


def record_void(s: CycleState, b: Bladder, tau: float) -> None:
    """Record the void that ends at local time tau (flow stop) and re-arm the trigger."""
    lam = b.stretch(s.V0)
    volume = s.V_out0 - s.V_out_trigger
    duration = tau - s.tau_flow_start
    t_q = s.tau_Q_max - s.tau_flow_start if math.isfinite(s.tau_Q_max) else 0.0
    s.last = _plain(
        VoidMetrics(
            volume=volume,
            residual=s.V0,
            duration=duration,
            Q_max=s.Q_max,
            Q_mean=volume / duration if duration > 0.0 else 0.0,
            P_max=s.P_max,
            lambda_V=lam,
            lambda_m_V=lam / b.lambda_Rm,
            t_end=s.t_ref + tau,
            time_to_Q_max=max(t_q, 0.0),
            P_det_Q_max=s.P_Q_max,
            **clinical_metrics(volume, s.V0, s.Q_max, s.P_Q_max),
            **s.onset,
        )
    )
    s.cycle_count += 1
    s.armed = True


def note_flow(s: CycleState, Q: float, P: float, tau: float) -> None:
    """Keep Q_max of the episode, and the pressure and local time at which it came."""
    if Q > s.Q_max or math.isnan(s.tau_Q_max):
        s.Q_max, s.P_Q_max, s.tau_Q_max = max(Q, s.Q_max), P, tau


def start_relaxation(s: CycleState, st: CycleSettings, tau: float, S: float) -> None:
    """Relax from local time tau, where the stimulus is S: Eq. 12's decay from t_crit (set
    here if Q_crit never came) down to S_OFF."""
    if math.isnan(s.tau_crit):
        s.S_crit, s.tau_crit = S, tau
    s.phase = RELAXATION
    s.tau_relax_end = s.tau_crit + st.k_m2 * max(s.S_crit / S_OFF - 1.0, 0.0) ** 0.25


class _Segment:
    """A piece of trajectory from local time ``tau0``; ``eval(tau)`` gives (V, V_out).

    ``integrate``, if given, makes the segment lazy (decision 46): it returns the
    trajectory's ``evaluate`` and is called when the trajectory is first needed after its
    origin, not when the segment is built."""

    def __init__(self, tau0: float, tau_stop: float, event: str | None, evaluate, integrate=None):
        self.tau0, self.tau_stop, self.event, self._evaluate = tau0, tau_stop, event, evaluate
        self._integrate = integrate

    def settle(self) -> None:
        """Integrate the trajectory of a lazy segment now."""
        if self._integrate is not None:
            self._evaluate, self._integrate = self._integrate(), None

    def eval(self, tau: float) -> tuple[float, float]:
        tau = min(max(tau, self.tau0), self.tau_stop)
        if tau > self.tau0:
            self.settle()
        return self._evaluate(tau)


class CycleBase:
    """What both cycles share (``Micturition`` here, ``external_outlet.ExternalOutlet``):
    the observables, the trigger's re-arming test, the state and Eq. 12's stimulus within an
    episode, and ``advance``. A cycle provides ``_current()`` (its segment, built if need be),
    ``_transition(seg)``, ``_volumes(tau)`` (V, V_out, V_in at local time tau) and
    ``_outflow(P)`` (the flow passed at pressure P)."""

    bladder: Bladder
    inputs: Inputs
    settings: CycleSettings
    state: CycleState

    def advance(self, t_end: float) -> None:
        """Advance the cycle to time ``t_end`` (s), handling every event on the way."""
        s = self.state
        stalled, t_mark = 0, s.t
        while True:
            seg = self._segment or self._current()  # a host's fine step reuses the segment
            t_stop = s.t_ref + seg.tau_stop
            if not t_stop <= t_end:  # also a NaN: the segment ends past t_end
                if math.isnan(t_stop):
                    raise IntegrationError(f"an event time is not a number at t = {s.t} s")
                s.t = t_end
                return
            s.t = t_stop
            self._transition(seg)
            if s.t - t_mark > STALL_WINDOW:
                stalled, t_mark = 0, s.t
            else:
                stalled += 1
                if stalled > MAX_TRANSITIONS:
                    raise IntegrationError(
                        f"more than {MAX_TRANSITIONS} events within {STALL_WINDOW:g} s at "
                        f"t = {s.t} s (phase {s.phase}): the cycle does not advance"
                    )

    def volumes(self) -> tuple[float, float, float]:
        """(V, cumulative outflow, cumulative inflow) in m3 at the current time."""
        return self._volumes(self.state.t - self.state.t_ref)

    def outputs(self) -> dict[str, float]:
        """Observable quantities at the current time (SI units); Q is the outflow. Its keys
        are TRAJECTORY_OUTPUTS."""
        V, V_out, V_in = self.volumes()
        b = self.bladder
        lam = b.stretch(V)
        S = self._stimulus(self.state.t - self.state.t_ref)
        P_pass = b.passive_pressure(lam)
        P_act = b.active_pressure(lam, S)
        P = P_pass + P_act
        return {
            "P": P,
            "Q": self._outflow(P),
            "V": V,
            "R": radius_from_volume(V),
            "lambda": lam,
            "lambda_m": lam / b.lambda_Rm,
            "S": S,
            "P_passive": P_pass,
            "P_active": P_act,
            "V_outflow": V_out,
            "V_inflow": V_in,
        }

    def can_void(self) -> bool:
        """Can a full contraction void to lambda_m_h - leak_exit_margin against P_c?

        The paper's end of the leaky phase (Section 4.2, decision 12).
        """
        b = self.bladder
        lam = b.lambda_Rm * (b.lambda_m_h - self.settings.leak_exit_margin)
        return b.pressure_function()(lam, 1.0) > self.inputs.P_c  # Bladder.pressure, in C

    def get_state(self) -> dict:
        """The whole state as plain data (JSON-serialisable)."""
        return self.state.to_dict()

    def set_state(self, data: dict) -> None:
        """Restore a state from ``get_state``; parameters and inputs must be restored too."""
        self.state = CycleState.from_dict(data)
        self._segment = None

    def _stimulus(self, tau: float) -> float:
        """Stimulus S at local time tau of Eq. 12: 0 outside an episode, the ramp, the decay."""
        s = self.state
        if s.phase in (FILLING, LEAKING):
            return 0.0
        if tau >= s.tau_crit:  # False while tau_crit is nan
            return stimulus_decay(tau - s.tau_crit, s.S_crit, self.settings.k_m2)
        return stimulus_ramp(tau, self.settings.k_m1)


class Micturition(CycleBase):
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
        self.state = CycleState(t=t_start, t_ref=t_start, V0=V)
        self._segment: _Segment | None = None
        self._dispatch()

    # ----------------------------------------------------------------- public interface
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
        self._set_origin(self.state.t - self.state.t_ref)
        self.bladder, self.inputs, self.settings = new
        self._dispatch()

    def advance(self, t_end: float) -> None:
        super().advance(t_end)
        s, seg = self.state, self._segment
        # A lazy segment is integrated by the step that goes past its start, not by a read
        # of the outputs after it; a step that ends at its start (a probe's, at the flow
        # stop) leaves it unintegrated (decision 46). Compared in absolute time: the
        # transition put s.t at exactly t_ref + tau0.
        if seg is not None and s.t > s.t_ref + seg.tau0:
            seg.settle()

    def _outflow(self, P: float) -> float:
        steady = self.state.phase == LEAKING and self.state.leak_steady
        return self.inputs.Q_in if steady else self._flow(P)

    def next_event_time(self) -> float:
        """Time (s) of the next event of the cycle at constant inputs; inf if none."""
        seg = self._current()
        if seg.event is None or seg.event == "horizon":
            return math.inf
        return self.state.t_ref + seg.tau_stop

    # ----------------------------------------------------------------- stimulus and flow
    def _stimulus(self, tau: float) -> float:
        """Stimulus S at local time tau (Eq. 12, or the external input)."""
        if self.settings.external_stimulus:
            return self.inputs.stimulus
        return super()._stimulus(tau)

    def _stimulus_rate(self, tau: float) -> float:
        """dS/dt in 1/s at local time tau (Eq. 12 differentiated)."""
        return self._kernel_segment().stimulus_rate(tau)

    def _leak_pressure(self) -> float:
        """Passive pressure of the steady leak, alpha Q_in + P_c (Eq. 14)."""
        return leak_pressure(self.inputs.Q_in, self.inputs.P_c, self.inputs.alpha)

    def _flow(self, P: float) -> float:
        return linear_urethra_flow(P, self.inputs.P_c, self.inputs.alpha)

    def _pressure(self, tau: float, V: float) -> float:
        b = self.bladder
        return b.pressure_function()(b.stretch(V), self._stimulus(tau))  # Bladder.pressure

    def _pressure_rate(self, tau: float, V: float) -> float:
        """dP/dt in Pa/s along the trajectory; its zero during flow is the flow peak."""
        return self._kernel_segment().pressure_rate(tau, V)

    # ----------------------------------------------------------------- segments
    def _current(self) -> _Segment:
        if self._segment is None:
            self._segment = self._build()
        return self._segment

    def _volumes(self, tau: float) -> tuple[float, float, float]:
        s = self.state
        V, V_out = self._current().eval(tau)
        return V, V_out, s.V_in0 + self.inputs.Q_in * (tau - s.tau0)

    def _set_origin(self, tau: float) -> None:
        """Start a new segment at local time tau from the current segment's state there."""
        s = self.state
        V, V_out, V_in = self._volumes(tau)
        s.tau0, s.V0, s.V_out0, s.V_in0 = tau, V, V_out, V_in
        self._segment = None
        if s.phase in (FILLING, LEAKING) or self.settings.external_stimulus:
            self._rebase()

    def _rebase(self) -> None:
        """Move t_ref to the origin (outside episodes the dynamics do not depend on time)."""
        s = self.state
        s.t_ref, s.tau0 = s.t_ref + s.tau0, 0.0

    def _build(self) -> _Segment:
        s = self.state
        if not self.settings.external_stimulus:
            if s.phase == FILLING:
                return self._filling_segment()
            if s.phase == LEAKING and s.leak_steady:
                V0, V_out0, tau0, q = s.V0, s.V_out0, s.tau0, self.inputs.Q_in
                return _Segment(tau0, math.inf, None, lambda tau: (V0, V_out0 + q * (tau - tau0)))
        return self._ode_segment()

    def _filling_segment(self) -> _Segment:
        s, b, q = self.state, self.bladder, self.inputs.Q_in
        V0, V_out0, tau0 = s.V0, s.V_out0, s.tau0
        tau_stop, event = math.inf, None
        if q > 0.0:
            candidates = []
            if s.armed:
                candidates.append((tau0 + max(b.trigger_volume() - V0, 0.0) / q, "trigger"))
            V_leak = self._leak_onset_volume(V0)
            if V_leak is not None:
                candidates.append((tau0 + max(V_leak - V0, 0.0) / q, "leak_start"))
            if candidates:
                tau_stop, event = min(candidates)
        return _Segment(tau0, tau_stop, event, lambda tau: (V0 + q * (tau - tau0), V_out0))

    def _leak_onset_volume(self, V: float) -> float | None:
        """First volume >= V at which the passive pressure reaches Eq. 14's, or None."""
        return passive_volume_at(self.bladder, V, self._leak_pressure())

    def _events(self) -> tuple[list, dict]:
        """Terminal events of the current phase: their names and the kernel's event kinds
        (kernel.FLOW_START, ...), and the thresholds of those that have one."""
        s, st = self.state, self.settings
        names, kinds, thresholds = [], [], {}

        def add(name, kind):
            names.append(name)
            kinds.append(kind)

        if st.external_stimulus:
            add("flow_start", KERNEL.FLOW_START)
            add("flow_stop", KERNEL.FLOW_STOP)
        elif s.phase == CONTRACTION:
            add("flow_start", KERNEL.FLOW_START)
        elif s.phase == VOIDING:
            add("flow_stop", KERNEL.FLOW_STOP)
            if not s.peak_found:
                add("peak", KERNEL.PEAK)
            elif math.isnan(s.tau_crit):
                q_crit = crit_flow(s.Q_max, self.inputs.Q_in, st.Q_crit_fraction)
                add("q_crit", KERNEL.Q_CRIT)
                thresholds["q_crit"] = q_crit
            if not s.peak_found and self.inputs.Q_in > 0.0:
                add("stalled", KERNEL.STALLED)
        elif s.phase == LEAKING:  # draining down to the leak pressure
            # Aim inside the band within which _fill_or_leak counts the leak as steady, not
            # at its edge: at the edge the event's state rounds to either side, and on the
            # upper side the next segment drains again for a fraction of a microsecond, event
            # after event (issue 13: >1e5 events under an hourly inflow, whose every fall of
            # Q_in starts such a drain).
            p_leak = self._leak_pressure()
            add("leak_settled", KERNEL.LEAK_SETTLED)
            thresholds["target"] = p_leak + 0.5 * self._drain_band(p_leak)
        return names, kinds, thresholds

    def _kernel_segment(self, kinds=(), thresholds=None) -> KERNEL.Segment:
        """The kernel's ODE of the current segment, y = (V, outflow since the origin) / V_0.

        The flow law is the segment's branch of Eq. 13 (decision 45): none while contracting
        (the segment ends where flow starts) and the linear branch while voiding (it ends
        where flow stops). With the kink at P_c inside the right-hand side, the stages of a
        step past the segment's end saw the other branch; the error estimate rejected the
        step, and it was shrunk and tried again up to the event (about 20 tries a void)."""
        s, st, b, inputs = self.state, self.settings, self.bladder, self.inputs
        if s.phase == CONTRACTION:
            flow = KERNEL.NO_FLOW
        else:
            flow = KERNEL.OPEN_FLOW if s.phase == VOIDING else KERNEL.LINEAR_FLOW
        if st.external_stimulus:
            stimulus = KERNEL.EXTERNAL_STIMULUS
        else:
            episode = s.phase not in (FILLING, LEAKING)
            stimulus = KERNEL.EQ12_STIMULUS if episode else KERNEL.NO_STIMULUS
        return KERNEL.Segment(
            b.pressure_function(), b.V_0, inputs.Q_in, inputs.P_c, inputs.alpha, flow, stimulus,
            st.k_m1, st.k_m2, s.tau_crit, s.S_crit, inputs.stimulus, kinds,
            **(thresholds or {}),
        )  # fmt: skip

    def _ode_segment(self) -> _Segment:
        s, st = self.state, self.settings
        scale, tau0, V_out0 = self.bladder.V_0, s.tau0, s.V_out0
        tau_stop, event = self._horizon()
        if tau_stop <= tau0:
            V0 = s.V0
            return _Segment(tau0, tau0, event, lambda tau: (V0, V_out0))
        names, kinds, thresholds = self._events()
        segment = self._kernel_segment(kinds, thresholds)
        # outflow counted from the origin: its running total must not steer the step size
        y0 = (s.V0 / scale, 0.0)
        phase, t_ref = s.phase, s.t_ref  # a lazy segment is integrated after they change

        def solve():
            sol = KERNEL.solve(segment, tau0, tau_stop, *y0, st.rtol, st.rtol * 1e-3)
            if sol.status < 0:
                raise IntegrationError(
                    f"RK45 failed in phase {phase} at t = {t_ref + tau0} s: {sol.message}"
                )
            return sol

        def evaluator(dense):
            def evaluate(tau: float) -> tuple[float, float]:
                y = dense(tau)
                return max(float(y[0]) * scale, 0.0), V_out0 + float(y[1]) * scale

            return evaluate

        if not kinds:  # a relaxation: its end is known before it is integrated
            at_origin = evaluator(lambda tau: y0)  # what the dense output gives there
            return _Segment(tau0, tau_stop, event, at_origin, lambda: evaluator(solve().sol))
        sol = solve()
        if sol.status == 1:
            tau_stop, event = sol.t_event, names[sol.event]
        return _Segment(tau0, tau_stop, event, evaluator(sol.sol))

    def _horizon(self) -> tuple[float, str]:
        """Local end time and event name of a segment that meets no other event."""
        s, st = self.state, self.settings
        if st.external_stimulus:
            return s.tau0 + HORIZON["external"], "horizon"
        if s.phase == CONTRACTION:
            return st.k_m1 * (1.0 / (1.0 - S_FULL) - 1.0) ** 0.25, "failed"
        if s.phase == RELAXATION:
            return s.tau_relax_end, "relaxed"
        return s.tau0 + HORIZON[s.phase], "horizon"

    # ----------------------------------------------------------------- transitions
    def _transition(self, seg: _Segment) -> None:
        """Apply the event that ends ``seg`` and start the next segment."""
        tau = seg.tau_stop
        self._set_origin(tau)
        if seg.event == "trigger":
            self._start_contraction()
        else:
            self._apply_event(seg.event, tau)
        self._dispatch()

    def _apply_event(self, event: str | None, tau: float) -> None:
        s = self.state
        if event in ("leak_start", "leak_settled"):
            s.phase, s.leak_steady = LEAKING, True
        elif event == "relaxed":
            s.phase = FILLING
            self._rebase()
        elif event == "flow_start":
            self._start_flow(tau)
        elif event == "peak":
            self._record_peak(tau)
        elif event == "q_crit":
            s.tau_crit, s.S_crit = tau, self._stimulus(tau)
        elif event == "stalled":
            self._record_peak(tau)
            s.tau_crit, s.S_crit = tau, self._stimulus(tau)
        elif event == "flow_stop":
            self._end_void(tau)
        elif event == "failed":
            s.failed_contractions += 1
            s.armed = False
            self._start_relaxation(tau)

    def _dispatch(self) -> None:
        """Apply the conditions that hold at a segment's origin (no event fires at tau0)."""
        s, b = self.state, self.bladder
        if self.settings.external_stimulus:
            s.phase = self._external_phase()
            return
        if s.phase in (FILLING, LEAKING):
            if not s.armed and self.can_void():
                s.armed = True
            lam = b.stretch(s.V0)
            if s.armed and lam >= b.lambda_Rm * b.lambda_m_h:
                self._start_contraction()
            else:
                self._fill_or_leak(b.passive_pressure(lam))
        if s.phase == CONTRACTION and self._pressure(s.tau0, s.V0) > self.inputs.P_c:
            self._start_flow(s.tau0)
        if (
            s.phase == VOIDING
            and s.tau0 > s.tau_flow_start
            and self._pressure(s.tau0, s.V0) <= self.inputs.P_c
        ):
            # An input changed mid-void (P_c raised, say) so that the urethra closes here: the
            # void ends now. The voiding segment's flow law is Eq. 13's open branch, whose
            # flow_stop event only sees P falling through P_c, so it would run on with
            # negative flow, urine flowing back in. Not at the flow start itself, where the
            # flow_start event put P at P_c (either side of it by a rounding).
            self._end_void(s.tau0)
            return
        if s.phase == VOIDING and not s.peak_found and self._pressure_rate(s.tau0, s.V0) <= 0.0:
            self._record_peak(s.tau0)
        if s.phase == VOIDING and not s.peak_found and self.inputs.Q_in > 0.0:
            if self._stall(s.tau0, self._pressure(s.tau0, s.V0)) > 0.0:
                self._apply_event("stalled", s.tau0)
        if s.phase == VOIDING and s.peak_found and math.isnan(s.tau_crit):
            # The q_crit event, too, sees only a crossing: after alpha was raised mid-void the
            # flow may start below Q_crit, and the stimulus would never begin to decay.
            q_crit = crit_flow(s.Q_max, self.inputs.Q_in, self.settings.Q_crit_fraction)
            if self._flow(self._pressure(s.tau0, s.V0)) <= q_crit:
                self._apply_event("q_crit", s.tau0)

    def _fill_or_leak(self, p: float) -> None:
        """Filling below the leak pressure of Eq. 14, steady leak at it, draining above it."""
        s = self.state
        p_leak = self._leak_pressure()
        if p > p_leak + self._drain_band(p_leak):
            s.phase, s.leak_steady = LEAKING, False
        elif p >= p_leak * (1.0 - LEAK_RTOL) and p > 0.0:
            s.phase, s.leak_steady = LEAKING, True
        else:
            s.phase, s.leak_steady = FILLING, False

    def _drain_band(self, p_leak: float) -> float:
        """Pa above Eq. 14's pressure ``p_leak`` within which the leak counts as steady:
        LEAK_RTOL of it, or LEAK_SETTLE_RTOLS integrator tolerances if that is wider (below
        it the band stays LEAK_RTOL: a filling bladder reaches the leak pressure in closed
        form)."""
        return p_leak * max(LEAK_RTOL, LEAK_SETTLE_RTOLS * self.settings.rtol)

    def _external_phase(self) -> int:
        s, inputs = self.state, self.inputs
        flowing = self._pressure(s.tau0, s.V0) > inputs.P_c
        if inputs.stimulus > 0.0:
            return VOIDING if flowing else CONTRACTION
        return LEAKING if flowing else FILLING

    def _start_contraction(self) -> None:
        """A new episode: local time restarts at the trigger."""
        self._rebase()
        begin_episode(self.state, self.bladder)

    def _start_flow(self, tau: float) -> None:
        s = self.state
        s.phase = VOIDING
        s.tau_flow_start = tau

    def _stall(self, tau: float, P: float) -> float:
        """Positive once a void is fully activated (S >= S_FULL) and still passes less than
        the inflow, before any flow peak: it then fills while contracting, its pressure
        rises towards P_c + alpha Q_in for ever and neither the peak nor Q_crit comes. Such
        a void (a contraction that barely overcomes P_c) relaxes there instead."""
        return self._kernel_segment().stall(tau, P)

    def _record_peak(self, tau: float) -> None:
        s = self.state
        P = self._pressure(tau, s.V0)
        s.peak_found = True
        s.P_max = max(s.P_max, P)
        note_flow(s, self._flow(P), P, tau)

    def _end_void(self, tau: float) -> None:
        record_void(self.state, self.bladder, tau)
        self._start_relaxation(tau)

    def _start_relaxation(self, tau: float) -> None:
        start_relaxation(self.state, self.settings, tau, self._stimulus(tau))
