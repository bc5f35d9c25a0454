"""G&R coupling schemes beside the production one (docs/model.md, decisions 18 and 31).

The ``per-void`` scheme (decision 18) integrates Eqs. 15-22 over the interval
before each void with that void's metrics frozen. The ``reference`` scheme reads Eq. 20-22 as
an ODE whose driver is *the void the current state would produce*: it splits every inter-void
interval into ``coupling_evaluations`` = n sub-steps, and at the start of each sub-step it
probes that void, from a saved FMU state (fmi2GetFMUstate / fmi2SetFMUstate), with the G&R
state of that moment, then integrates the laws over the sub-step with the probed drivers. As
n grows it converges to that ODE; n = 1 is the production scheme (the real next void is the
probe from the start of its interval). The reference scheme with n = 5 is the production
scheme (the default): benchmarks/gr_convergence.py measures it within 1 % of n = 20 on every
row of the 4-week table for GF1-3, where per-void misses by up to 4 % on GF2 and GF3.

Before the obstruction (the set points of Eqs. 20-22 are being taken) and while the bladder
cannot void (leaky phase, decision 19) all schemes do the same.
"""

from __future__ import annotations

import math

from ..physics.growth import Drivers
from ..physics.micturition import FILLING, LEAKING
from ..scenario import COUPLINGS
from .master import DAY, VOID_KEYS, _Run

#: A probe that has not produced a void after this long (s) reports the current state.
PROBE_HORIZON = 10.0 * DAY


def run_class(coupling: str) -> type[_Run]:
    """The master's run class for a coupling scheme."""
    if coupling == "per-void":
        return _Run
    if coupling == "reference":
        return ReferenceRun
    raise ValueError(f"growth.coupling = {coupling!r} must be one of {', '.join(COUPLINGS)}")


class ReferenceRun(_Run):
    """The master with drivers probed from the current state, n times per interval."""

    checkpointed = (*_Run.checkpointed, "sub_step", "sub_end", "probed", "probes", "kept")
    #: keep a probe's void as the real one where it is that void (``_keeps``)
    keep_probes = True

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.n = self.sc.coupling_evaluations
        self.sub_step = math.nan  # s, interval / n, set at the first probe after a void
        self.sub_end = math.nan  # s, where the current sub-step ends
        self.probed: list[float] | None = None  # the Drivers of the last probe
        self.probes = 0  # void episodes run as probes
        self.kept = 0  # of them, kept as the real void

    @property
    def drivers(self) -> Drivers | None:
        return None if self.probed is None else Drivers(*self.probed)

    def _reference_active(self) -> bool:
        return self.obstructed and self.result.reference is not None

    def _advance(self, h: float) -> None:
        host = self.host
        phase = host.get_int("phase")
        # the phase (an Integer, read with cycle_count) first: armed is a call of its own
        if not self._reference_active() or phase == LEAKING or not host.get_bool("armed"):
            self.probed = None
            return super()._advance(h)
        if self.probed is None:  # a new interval, or the first void after the leaky phase
            if self._probe_now():
                return self._real_void()
        elif phase == FILLING and host.t >= self.sub_end - 1e-6:
            self._evolve(self.drivers)  # the sub-step ended during an episode
            if self._probe_now():
                return self._real_void()
        t_next = host.get(["t_next_event"])["t_next_event"]
        # t_next_event may be stale right after a G&R update (the FMU applies new values at
        # its next doStep): a step that stops short of the sub-step's end is not its end.
        # Episodes are stepped event to event; G&R is not updated inside them.
        ulps = 4.0 * math.ulp(host.t)
        to_sub_end = self.sub_end - host.t if phase == FILLING else math.inf
        step = min(h, max(to_sub_end, ulps), max(t_next - host.t, ulps))
        count = host.get_int("cycle_count")
        if self._trace_due(host.t + step):
            self._traced_step(step)
        else:
            host.step(step)
        if host.get_int("cycle_count") > count:
            self._real_void()
            return
        if host.get_int("phase") in (FILLING, LEAKING):
            if host.get_int("phase") == LEAKING or not host.get_bool("armed"):
                self._leaky_update()  # the contraction failed: the leaky phase begins
                return
            if host.t >= self.sub_end - 1e-6:
                self._evolve(self.drivers)
                if self._probe_now():
                    self._real_void()

    def _probe_now(self) -> bool:
        """Drivers from the void the current state produces; the interval's sub-step. True if
        the probe's void was kept as the real one (see ``_keeps``)."""
        drivers, t_end, kept = self._probe()
        self.probed = [
            drivers.lambda_F,
            drivers.void_volume,
            drivers.Q_mean,
            drivers.contractile_range,
        ]
        if math.isnan(self.sub_step):
            self.sub_step = self._first_sub_step(self.host.t, t_end)
        self.sub_end = self.host.t + self.sub_step
        return kept

    def _first_sub_step(self, t0: float, t_end: float) -> float:
        """The interval's sub-step (s), from the first probe's void ending at t_end."""
        return max((t_end - t0) / self.n, 1.0)

    def _keeps(self, t0: float, t_trigger: float, t_end: float) -> bool:
        """Whether the probe's void, run from t0, is the void the master would run next
        (decision 44).

        It is when nothing the master does between t0 and the void's end would change it:
        the sub-step starting at t0 ends after the trigger (no G&R update before the
        episode, none inside it), no input change or run end falls before the void's end,
        and no trace day has come by then (a traced void is stepped finely and sampled).
        The bladder's segments do not depend on how a host steps them, so the kept void is
        bit for bit the one the master would have stepped to; keeping it saves one void
        episode per void. Not with an external inflow or urethra: that the coupled host's
        results do not depend on how the master steps it is not shown (an inflow series is
        sampled at the host's steps); their probes are restored, as before."""
        if not self.keep_probes or self.sc.inflow is not None or self.sc.urethra is not None:
            return False
        sub_step = self._first_sub_step(t0, t_end) if math.isnan(self.sub_step) else self.sub_step
        due = self.pending_traces and (t_end - self.t_obstruct) / DAY >= self.pending_traces[0]
        return (
            t_trigger < t0 + sub_step - 1e-6
            and t_end < min(t0 + self._time_to_next_change(), self.t_end) - 1e-6
            and not due  # also while a trace runs: its day stays pending until it ends
        )

    def _probe(self) -> tuple[Drivers, float, bool]:
        """Run the FMU on to the end of its next void (or its failure), then restore it,
        unless the void is kept as the real one (``_keeps``)."""
        host = self.host
        self.probes += 1
        t0 = host.t
        saved = host.save() if hasattr(host, "save") else host.serialize()
        kept = False
        try:
            count = host.get_int("cycle_count")
            t_limit = host.t + PROBE_HORIZON
            while host.t < t_limit:
                t_next = host.get(["t_next_event"])["t_next_event"]
                host.step(min(max(t_next - host.t, 4.0 * math.ulp(host.t)), t_limit - host.t))
                if host.get_int("cycle_count") > count:
                    v = host.get(f"last_void.{k}" for k in VOID_KEYS)
                    drivers = Drivers(
                        lambda_F=v["last_void.lambda_F"],
                        void_volume=v["last_void.volume"],
                        Q_mean=v["last_void.Q_mean"],
                        contractile_range=v["last_void.lambda_m_F"] - v["last_void.lambda_m_V"],
                    )
                    t_end = v["last_void.t_end"]
                    kept = self._keeps(t0, v["last_void.t_trigger"], t_end)
                    self.kept += kept
                    return drivers, t_end, kept
                if host.get_int("phase") == LEAKING or not host.get_bool("armed"):
                    break
            return Drivers(lambda_F=host.get(["lambda"])["lambda"]), host.t, False
        finally:
            if hasattr(host, "save"):
                if not kept:
                    host.restore(saved)
                host.free_state(saved)
            elif not kept:
                host.deserialize(saved, t0)

    def _real_void(self) -> None:
        """A void has ended: the last sub-step's G&R, the void's row, a new interval."""
        if self.probed is not None:
            self._evolve(self.drivers)
        void = self._last_void()
        if self._trace is not None:
            self._finish_trace(void["t_trigger"])
        self.last_trigger = void["t_trigger"]
        self._row("void", void)
        self.probed = None
        self.sub_step = math.nan
        self.chunk = DAY
        # the next interval's first probe comes at the next _advance, from the state just
        # updated (a loop, not a recursion, when probes are kept void after void)
