"""The bladder's cycle with the outflow as an input (``physics.external_outlet``), driven here
as a host drives it: in-process, fast, so that a mutation tool sees it (issue 17).

Expectations are written out: the closed-form volume of a segment at constant flows, the event
times of Eq. 12 (the ramp reaches S_FULL, the decay reaches S_OFF), the mass balance, and for
a whole void the internal urethra (``micturition.Micturition``, RK45 with exact events) as a
second method, within what explicit coupling at the step h costs.
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from cmmg_fmu.parameters import bladder_from_values, get, inputs_from_values, settings_from_values
from cmmg_fmu.physics import linear_urethra_flow
from cmmg_fmu.physics.external_outlet import ExternalOutlet, OutletInputs
from cmmg_fmu.physics.micturition import (
    CONTRACTION,
    FILLING,
    LEAKING,
    RELAXATION,
    VOIDING,
    CycleSettings,
    Inputs,
    InputsError,
    Micturition,
)

SHAM = get("sham").values()
Q_IN, ALPHA, P_C = SHAM["Q_in"], SHAM["alpha"], SHAM["P_c"]


def outlet(Q_out: float = 0.0, V_start: float | None = None, **settings) -> ExternalOutlet:
    st = replace(settings_from_values(SHAM), **settings)
    inputs = OutletInputs(**vars(inputs_from_values(SHAM)), Q_out=Q_out)
    V = SHAM["V_start"] if V_start is None else V_start
    return ExternalOutlet(bladder_from_values(SHAM), inputs, st, V_start=V)


def trigger_volume() -> float:
    """4/3 pi (R_0 lambda_Rm lambda_m,h)^3: the SMC stretch reaches lambda_m,h."""
    R = SHAM["R_0"] * SHAM["lambda_Rm"] * SHAM["lambda_m_h"]
    return 4.0 / 3.0 * math.pi * R**3


def tau_ramp(S: float, k_m1: float) -> float:
    """Time after the trigger at which Eq. 12's ramp 1 - 1/(1 + (t/k_m1)^4) reaches S."""
    return k_m1 * (S / (1.0 - S)) ** 0.25


def tau_decay(S_crit: float, S: float, k_m2: float) -> float:
    """Time after t_crit at which Eq. 12's decay S_crit / (1 + (t/k_m2)^4) falls to S."""
    return k_m2 * (S_crit / S - 1.0) ** 0.25


def couple(cycle: ExternalOutlet, h: float, until) -> None:
    """Explicit coupling with the linear urethra of Eq. 13: every h the host reads P and sets
    Q_out = (P - P_c) / alpha for the next step, until ``until(cycle)``."""
    t = cycle.state.t
    while not until(cycle):
        t += h
        cycle.advance(t)
        Q = linear_urethra_flow(cycle.outputs()["P"], P_C, ALPHA)
        cycle.update(inputs=replace(cycle.inputs, Q_out=Q))


# ------------------------------------------------------------------ a whole void, two ways
@pytest.fixture(scope="module")
def voids():
    cycle = outlet()
    cycle.advance(cycle.next_event_time())  # the trigger
    assert cycle.state.phase == CONTRACTION
    couple(cycle, 0.01, lambda c: c.state.cycle_count == 1)
    internal = Micturition(
        bladder_from_values(SHAM),
        inputs_from_values(SHAM),
        settings_from_values(SHAM),
        V_start=SHAM["V_start"],
    )
    internal.advance(cycle.state.t + 1.0)
    assert internal.state.cycle_count == 1
    return cycle, internal


@pytest.mark.parametrize(
    "key, rtol",
    [
        ("volume", 1e-3),
        ("Q_max", 1e-3),
        ("P_max", 1e-3),
        ("P_det_Q_max", 1e-3),
        ("Q_mean", 3e-3),
        ("residual", 1e-2),
        ("BOOI", 1e-3),
        ("BCI", 1e-3),
        ("voiding_efficiency", 1e-3),
        ("lambda_V", 1e-3),
        ("lambda_m_V", 1e-3),
    ],
)
def test_a_coupled_void_is_the_internal_urethras_void(voids, key, rtol):
    """At h = 10 ms the explicit coupling's void agrees with the internal urethra's to well
    under 1 % (the volume lags by O(h / tau_void)); the onset is the same state exactly."""
    cycle, internal = voids
    assert cycle.state.last[key] == pytest.approx(internal.state.last[key], rel=rtol)


def test_a_coupled_void_starts_at_the_same_trigger_and_times_to_within_a_step(voids):
    cycle, internal = voids
    a, b = cycle.state.last, internal.state.last
    for key in ("t_trigger", "lambda_F", "lambda_m_F", "P_fill_max"):
        assert a[key] == pytest.approx(b[key], rel=1e-12), key
    assert a["t_trigger"] == pytest.approx((trigger_volume() - SHAM["V_start"]) / Q_IN, rel=1e-12)
    assert a["lambda_m_F"] == pytest.approx(SHAM["lambda_m_h"], rel=1e-12)
    h = 0.01
    for key in ("duration", "t_end", "time_to_Q_max"):
        assert abs(a[key] - b[key]) <= 2 * h, key
    assert a["Q_mean"] == pytest.approx(a["volume"] / a["duration"], rel=1e-12)
    assert a["BOOI_class"] == b["BOOI_class"] and a["BCI_class"] == b["BCI_class"]


def test_a_coupled_void_keeps_the_mass_balance_and_relaxes(voids):
    cycle, _ = voids
    V, V_out, V_in = cycle.volumes()
    # V_in - V_out cancels to 1/200 of V_in: rounding of the sums is 1e-14 of V_in
    assert V - SHAM["V_start"] == pytest.approx(V_in - V_out, rel=0.0, abs=1e-12 * V_in)
    assert V_in == pytest.approx(Q_IN * cycle.state.t, rel=1e-12)
    assert cycle.state.phase == RELAXATION and cycle.state.armed
    assert cycle.state.last["volume"] == pytest.approx(V_out, rel=1e-12)  # the only void


def test_the_coupling_error_is_first_order_in_the_step():
    """Explicit Gauss-Seidel: the residual's error falls with h (measured 19 Dec 2026: by
    1.7x from 20 ms to 10 ms, 1.6x from 10 ms to 5 ms; the flow stop is found to within a
    step, so the decrease is not a clean halving)."""
    internal = Micturition(
        bladder_from_values(SHAM),
        inputs_from_values(SHAM),
        settings_from_values(SHAM),
        V_start=trigger_volume(),
    )
    internal.advance(60.0)
    exact = internal.state.last["residual"]
    errors = []
    for h in (0.02, 0.01):
        cycle = outlet(V_start=trigger_volume())
        couple(cycle, h, lambda c: c.state.cycle_count == 1)
        errors.append(abs(cycle.state.last["residual"] - exact))
    assert 1.4 < errors[0] / errors[1] < 2.5, errors


# ------------------------------------------------------------------ closed-form segments
def test_filling_is_closed_form_and_an_inflow_change_continues_from_where_it_was():
    cycle = outlet()
    V0 = SHAM["V_start"]
    assert cycle.state.phase == FILLING
    assert cycle.next_event_time() == pytest.approx((trigger_volume() - V0) / Q_IN, rel=1e-12)
    cycle.advance(1000.0)
    V, V_out, V_in = cycle.volumes()
    assert V == pytest.approx(V0 + Q_IN * 1000.0, rel=1e-14)
    assert (V_out, cycle.outputs()["Q"]) == (0.0, 0.0)
    assert V_in == pytest.approx(Q_IN * 1000.0, rel=1e-14)
    cycle.update(inputs=replace(cycle.inputs, Q_in=3.0 * Q_IN))
    cycle.advance(1500.0)
    V2, _, V_in2 = cycle.volumes()
    assert V2 == pytest.approx(V + 3.0 * Q_IN * 500.0, rel=1e-14)
    assert V_in2 == pytest.approx(V_in + 3.0 * Q_IN * 500.0, rel=1e-14)
    t_trigger = 1500.0 + (trigger_volume() - V2) / (3.0 * Q_IN)
    assert cycle.next_event_time() == pytest.approx(t_trigger, rel=1e-12)
    cycle.advance(t_trigger + 1e-3)
    assert cycle.state.phase == CONTRACTION
    assert cycle.state.t_ref == pytest.approx(t_trigger, rel=1e-12)
    assert cycle.volumes()[0] == pytest.approx(trigger_volume() + 3e-3 * Q_IN, rel=1e-12)


def test_an_outflow_outside_an_episode_is_a_leak_that_empties_the_bladder():
    V0 = 1e-8
    cycle = outlet(Q_out=3.0 * Q_IN, V_start=V0)
    assert cycle.state.phase == LEAKING
    t_empty = V0 / (2.0 * Q_IN)
    assert cycle.next_event_time() == pytest.approx(t_empty, rel=1e-12)
    cycle.advance(0.5 * t_empty)
    assert cycle.volumes()[0] == pytest.approx(0.5 * V0, rel=1e-12)
    assert cycle.outputs()["Q"] == 3.0 * Q_IN
    cycle.advance(t_empty + 100.0)
    V, V_out, V_in = cycle.volumes()
    assert V == 0.0 and cycle.outputs()["Q"] == Q_IN  # empty: it passes only the inflow
    assert cycle.outputs()["P"] == cycle.outputs()["P_passive"] == 0.0  # no wall stretch
    assert V_out == pytest.approx(V0 + Q_IN * (t_empty + 100.0), rel=1e-12)
    assert cycle.next_event_time() == math.inf
    cycle.update(inputs=replace(cycle.inputs, Q_out=0.0))  # the outlet closes: it fills
    assert cycle.state.phase == FILLING
    cycle.advance(t_empty + 200.0)
    assert cycle.volumes()[0] == pytest.approx(Q_IN * 100.0, rel=1e-12)


def test_a_passive_pressure_at_the_opening_pressure_starts_the_leak():
    """With the trigger disarmed the bladder fills until its passive pressure reaches the
    host's P_c, a leak onset (phase LEAKING, no outflow until the host sets one)."""
    P_c = 200.0  # Pa, below the sham filling pressure at the trigger (~300 Pa)
    cycle = outlet()
    cycle.update(inputs=replace(cycle.inputs, P_c=P_c))
    b = cycle.bladder
    t = cycle.next_event_time()
    cycle.advance(t)
    assert cycle.state.phase == LEAKING
    assert b.passive_pressure(b.stretch(cycle.volumes()[0])) == pytest.approx(P_c, rel=1e-9)
    assert cycle.volumes()[0] < trigger_volume()


# ------------------------------------------------------------------ the episode's events
def test_a_contraction_that_never_flows_fails_when_the_ramp_reaches_s_full():
    """No flow from the host: the contraction fails at S = S_FULL = 0.999 of Eq. 12's ramp,
    relaxes from there to S_OFF = 1e-3, and the bladder keeps filling throughout."""
    k_m1, k_m2 = 2.0, 3.0
    cycle = outlet(V_start=trigger_volume(), k_m1=k_m1, k_m2=k_m2)
    assert cycle.state.phase == CONTRACTION
    assert cycle.state.onset["t_trigger"] == 0.0
    cycle.update(inputs=replace(cycle.inputs, Q_in=2.0 * Q_IN))  # still no flow
    assert cycle.state.phase == CONTRACTION
    t_fail = tau_ramp(0.999, k_m1)
    assert cycle.next_event_time() == pytest.approx(t_fail, rel=1e-12)
    cycle.advance(t_fail)
    s = cycle.state
    assert s.phase == RELAXATION and s.failed_contractions == 1 and not s.armed
    assert s.cycle_count == 0
    assert cycle.outputs()["S"] == pytest.approx(0.999, rel=1e-12)
    t_relaxed = t_fail + tau_decay(0.999, 1e-3, k_m2)
    assert cycle.next_event_time() == pytest.approx(t_relaxed, rel=1e-12)
    cycle.advance(0.5 * (t_fail + t_relaxed))
    assert cycle.outputs()["S"] == pytest.approx(
        0.999 / (1.0 + (0.5 * (t_relaxed - t_fail) / k_m2) ** 4), rel=1e-12
    )
    cycle.advance(t_relaxed - 1e-9)
    assert cycle.state.phase == RELAXATION
    V = cycle.volumes()[0]
    assert V == pytest.approx(trigger_volume() + 2.0 * Q_IN * cycle.state.t, rel=1e-12)
    assert cycle.volumes()[1] == 0.0


def test_the_flow_starts_the_void_and_its_peak_and_q_crit_are_the_hosts_flows():
    """CONTRACTION with Q_out > 0 is flow start; Q_max is the largest flow set; Q_crit
    (Appendix B: Q_in + (Q_max - Q_in) / 20) after the peak starts Eq. 12's decay; a zero
    flow after that ends the void, whose volume is the sum of the flows times the steps."""
    cycle = outlet(V_start=trigger_volume())
    h, t = 0.01, 0.0
    cycle.advance(0.5)
    flows = [1e-8, 4e-8, 6e-8, 5e-8, 2e-8]
    for q in flows:
        cycle.update(inputs=replace(cycle.inputs, Q_out=q))
        if q == flows[0]:
            assert cycle.state.phase == VOIDING
            assert cycle.state.tau_flow_start == pytest.approx(0.5, rel=1e-12)
        t = cycle.state.t + h
        cycle.advance(t)
    s = cycle.state
    assert s.Q_max == 6e-8 and s.peak_found
    assert s.tau_Q_max == pytest.approx(0.52, rel=1e-12)
    P_at_peak = s.P_Q_max
    assert P_at_peak > 0.0
    assert math.isnan(s.tau_crit)  # 2e-8 > Q_crit = 3.0e-9 + Q_in
    q_crit = Q_IN + 0.05 * (6e-8 - Q_IN)
    cycle.update(inputs=replace(cycle.inputs, Q_out=0.99 * q_crit))
    tau_crit = cycle.state.t
    assert cycle.state.tau_crit == pytest.approx(tau_crit, rel=1e-12)
    S_crit = cycle.state.S_crit
    assert S_crit == pytest.approx(1.0 - 1.0 / (1.0 + tau_crit**4), rel=1e-12)
    cycle.advance(tau_crit + 0.5)
    assert cycle.outputs()["S"] == pytest.approx(S_crit / (1.0 + 0.5**4), rel=1e-12)
    assert cycle.state.phase == VOIDING
    cycle.update(inputs=replace(cycle.inputs, Q_out=0.0))  # flow stop
    s = cycle.state
    assert s.cycle_count == 1 and s.phase == RELAXATION and s.armed
    last = s.last
    volume = h * sum(flows) + 0.5 * 0.99 * q_crit
    assert last["volume"] == pytest.approx(volume, rel=1e-9)
    assert last["duration"] == pytest.approx(tau_crit + 0.5 - 0.5, rel=1e-12)
    assert last["Q_max"] == 6e-8 and last["P_det_Q_max"] == P_at_peak
    assert last["time_to_Q_max"] == pytest.approx(0.02, rel=1e-9)
    assert last["residual"] == pytest.approx(trigger_volume() + Q_IN * s.t - volume, rel=1e-12)
    assert last["t_end"] == pytest.approx(tau_crit + 0.5, rel=1e-12)
    # the relaxation runs on from the decay that Q_crit started
    t_relaxed = tau_crit + tau_decay(S_crit, 1e-3, 1.0)
    assert cycle.next_event_time() == pytest.approx(t_relaxed, rel=1e-12)
    # relaxed: it fills again from the residual, on the host's clock
    cycle.advance(t_relaxed + 100.0)
    assert cycle.state.phase == FILLING and cycle.outputs()["S"] == 0.0
    V = last["residual"] + Q_IN * (t_relaxed + 100.0 - last["t_end"])
    assert cycle.volumes()[0] == pytest.approx(V, rel=1e-12)
    t_trigger = t_relaxed + 100.0 + (trigger_volume() - V) / Q_IN
    assert cycle.next_event_time() == pytest.approx(t_trigger, rel=1e-9)


def test_p_max_is_the_largest_pressure_sampled_in_the_episode():
    cycle = outlet(V_start=trigger_volume())
    pressures = []
    for k in range(1, 200):
        cycle.advance(0.01 * k)
        pressures.append(cycle.outputs()["P"])
    assert cycle.state.phase == CONTRACTION
    assert cycle.state.P_max == max(pressures)
    assert max(pressures) == pressures[-1] > pressures[0]  # the ramp raises the pressure


# ------------------------------------------------------------------ refusals
@pytest.mark.parametrize("Q_out, word", [(math.nan, "finite"), (-1e-12, ">= 0")])
def test_a_bad_outflow_is_refused_by_name(Q_out, word):
    with pytest.raises(InputsError, match=f"Q_out.*{word}"):
        outlet(Q_out=Q_out)
    cycle = outlet()
    with pytest.raises(InputsError, match=f"Q_out.*{word}"):
        cycle.update(inputs=replace(cycle.inputs, Q_out=Q_out))
    assert cycle.inputs.Q_out == 0.0


def test_the_outlet_needs_its_inputs_and_no_external_stimulus():
    b, inp = bladder_from_values(SHAM), inputs_from_values(SHAM)
    with pytest.raises(InputsError, match="OutletInputs"):
        ExternalOutlet(b, Inputs(inp.Q_in, inp.alpha, inp.P_c))
    with pytest.raises(InputsError, match="external_stimulus"):
        ExternalOutlet(
            b, OutletInputs(inp.Q_in, inp.alpha, inp.P_c), CycleSettings(external_stimulus=True)
        )
    cycle = outlet()
    with pytest.raises(InputsError, match="external_stimulus"):
        cycle.update(settings=CycleSettings(external_stimulus=True))
    assert not cycle.settings.external_stimulus


def test_a_void_whose_first_flow_is_its_largest_has_q_max_at_flow_start():
    """The peak flow at flow start: Q_max, its time and PdetQmax (ICS) are those of the
    first flow, the pressure the host read when it set that flow."""
    cycle = outlet(V_start=trigger_volume())
    cycle.advance(0.8)
    P_start = cycle.outputs()["P"]
    for q in (6e-8, 3e-8, 1e-9):  # the last below Q_crit: the decay starts
        cycle.update(inputs=replace(cycle.inputs, Q_out=q))
        cycle.advance(cycle.state.t + 0.01)
    cycle.update(inputs=replace(cycle.inputs, Q_out=0.0))
    last = cycle.state.last
    assert cycle.state.cycle_count == 1
    assert last["Q_max"] == 6e-8 and last["time_to_Q_max"] == 0.0
    assert last["P_det_Q_max"] == P_start
    assert last["volume"] == pytest.approx(0.01 * (6e-8 + 3e-8 + 1e-9), rel=1e-9)
    assert last["duration"] == pytest.approx(0.03, rel=1e-9)
