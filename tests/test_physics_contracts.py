"""Contracts of the physics layer that the broader tests do not pin down (issue 17, written
against the mutants that survived them): the clinical numbers of a void from the linear
urethra of Eq. 13 and the ICS definitions written out, Eq. 12's rate at time constants other
than 1 s, the external stimulus's phases, the refusals by name, the integrator's first step
and failure status against scipy's RK45, Eq. 18 and the G&R state's FMU names, and the
sampled-void metrics by hand.
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from scipy.integrate import solve_ivp

from cmmg_fmu.parameters import bladder_from_values, get, inputs_from_values, settings_from_values
from cmmg_fmu.physics import dopri
from cmmg_fmu.physics import urodynamics as u
from cmmg_fmu.physics.appendix_b import recruitment_from_deposition
from cmmg_fmu.physics.growth import GRState, state_from_values, with_state
from cmmg_fmu.physics.micturition import (
    CONTRACTION,
    FILLING,
    LEAKING,
    RELAXATION,
    VOIDING,
    Inputs,
    InputsError,
    Micturition,
)

SHAM = get("sham").values()
CMH2O, ML = 98.0665, 1e-6  # Pa per cmH2O, m3 per ml


def cycle(V_start: float | None = None, **settings) -> Micturition:
    return Micturition(
        bladder_from_values(SHAM),
        inputs_from_values(SHAM),
        replace(settings_from_values(SHAM), **settings),
        V_start=SHAM["V_start"] if V_start is None else V_start,
    )


@pytest.fixture(scope="module")
def sham_void() -> tuple[Micturition, dict]:
    c = cycle()
    c.advance(86400.0 + 60.0)
    assert c.state.cycle_count == 1
    return c, dict(c.state.last)


# ------------------------------------------------------------------ a void's clinical numbers
def test_pressure_at_q_max_is_the_linear_urethras(sham_void):
    """Eq. 13: Q = (P - P_c) / alpha, so PdetQmax = P_c + alpha Q_max."""
    _, last = sham_void
    expected = SHAM["P_c"] + SHAM["alpha"] * last["Q_max"]
    assert last["P_det_Q_max"] == pytest.approx(expected, rel=1e-9)
    assert 0.0 < last["time_to_Q_max"] < last["duration"]


def test_booi_and_bci_are_the_ics_definitions(sham_void):
    """BOOI = PdetQmax - 2 Qmax, BCI = PdetQmax + 5 Qmax in cmH2O and ml/s (Abrams 1999)."""
    _, last = sham_void
    p, q = last["P_det_Q_max"] / CMH2O, last["Q_max"] / ML
    assert last["BOOI"] / CMH2O == pytest.approx(p - 2.0 * q, rel=1e-12)
    assert last["BCI"] / CMH2O == pytest.approx(p + 5.0 * q, rel=1e-12)
    booi, bci = p - 2.0 * q, p + 5.0 * q
    assert last["BOOI_class"] == (0 if booi < 20.0 else 1 if booi <= 40.0 else 2)
    assert last["BCI_class"] == (0 if bci < 100.0 else 1 if bci <= 150.0 else 2)
    # and by themselves, at the numbers of the ICS example (40 cmH2O at 20.5 ml/s)
    assert u.bci(40.0 * CMH2O, 20.5 * ML) / CMH2O == pytest.approx(142.5, rel=1e-12)
    assert u.bci(40.0 * CMH2O, 0.0) / CMH2O == pytest.approx(40.0, rel=1e-12)


def test_the_void_ends_at_its_t_end(sham_void):
    """t_end is the absolute time of flow stop: the void is counted between t_end - 1 us and
    t_end + 1 us, and it lies after the trigger by more than the flow time."""
    _, last = sham_void
    c = cycle()
    c.advance(last["t_end"] - 1e-6)
    assert c.state.cycle_count == 0 and c.state.phase == VOIDING
    c.advance(last["t_end"] + 1e-6)
    assert c.state.cycle_count == 1
    assert last["duration"] < last["t_end"] - last["t_trigger"] < last["duration"] + 5.0


# ------------------------------------------------------------------ Eq. 12 with k != 1 s
def test_stimulus_rate_is_eq12s_derivative_at_other_time_constants():
    """Eq. 12's ramp 1 - 1/(1 + (t/k_m1)^4) and decay S_crit / (1 + ((t - t_crit)/k_m2)^4)
    written out here, differentiated by central differences, at k_m1 = 2 s, k_m2 = 3 s."""
    k1, k2 = 2.0, 3.0
    c = cycle(V_start=bladder_from_values(SHAM).trigger_volume() * (1 + 1e-12), k_m1=k1, k_m2=k2)
    assert c.state.phase == CONTRACTION

    def ramp(t):
        return 1.0 - 1.0 / (1.0 + (t / k1) ** 4)

    h = 1e-5
    for tau in (0.3, 1.0, 2.0, 4.5):
        assert c._stimulus(tau) == pytest.approx(ramp(tau), rel=1e-12)
        dS = (ramp(tau + h) - ramp(tau - h)) / (2 * h)
        assert c._stimulus_rate(tau) == pytest.approx(dS, rel=1e-6), tau
    s = c.state
    s.tau_crit, s.S_crit = 5.0, 0.9

    def decay(t):
        return 0.9 / (1.0 + ((t - 5.0) / k2) ** 4)

    for tau in (5.5, 7.0, 9.0):
        assert c._stimulus(tau) == pytest.approx(decay(tau), rel=1e-12)
        dS = (decay(tau + h) - decay(tau - h)) / (2 * h)
        assert c._stimulus_rate(tau) == pytest.approx(dS, rel=1e-6), tau


# ------------------------------------------------------------------ external stimulus
@pytest.mark.parametrize(
    "stimulus, full, P_c, phase",
    [
        (0.5, True, None, VOIDING),  # contracting and above P_c: it flows
        (0.5, False, None, CONTRACTION),  # contracting, nearly empty: no flow
        (1.0, True, None, VOIDING),
        (0.0, True, 100.0, LEAKING),  # relaxed but above a low P_c: it leaks
        (0.0, True, None, FILLING),
    ],
)
def test_an_external_stimulus_sets_the_phase(stimulus, full, P_c, phase):
    """external_stimulus: S is the input; the bladder voids while S > 0 and P > P_c, leaks
    while S = 0 and P > P_c (sham: P_c 1450 Pa, ~300 Pa passive and ~3600 Pa active at the
    trigger volume)."""
    v = {**SHAM, **({"P_c": P_c} if P_c is not None else {})}
    b = bladder_from_values(v)
    inputs = replace(inputs_from_values(v), stimulus=stimulus)
    st = replace(settings_from_values(v), external_stimulus=True)
    V = b.trigger_volume() if full else SHAM["V_start"]
    c = Micturition(b, inputs, st, V_start=V)
    assert c.state.phase == phase
    flowing = c.outputs()["P"] > v["P_c"]
    assert flowing == (phase in (VOIDING, LEAKING))


# ------------------------------------------------------------------ refusals by name
@pytest.mark.parametrize(
    "name, value, message",
    [
        ("Q_in", math.nan, "Q_in = nan is not a finite number"),
        ("alpha", math.inf, "alpha = inf is not a finite number"),
        ("P_c", -1.0, "P_c = -1.0 Pa must be >= 0"),
        ("alpha", 0.0, "alpha = 0.0 Pa.s/m3 must be > 0"),
        ("Q_in", -1e-12, "Q_in = -1e-12 m3/s must be >= 0"),
        ("stimulus", 1.5, r"stimulus = 1.5 must lie in \[0, 1\]"),
    ],
)
def test_a_bad_input_is_refused_naming_it_and_its_value(name, value, message):
    inputs = replace(inputs_from_values(SHAM), **{name: value})
    with pytest.raises(InputsError, match=f"^{message}$"):
        inputs.check()
    c = cycle()
    with pytest.raises(InputsError, match=f"^{message}$"):
        c.update(inputs=inputs)
    assert isinstance(c.inputs, Inputs) and c.inputs == inputs_from_values(SHAM)


# ------------------------------------------------------------------ the integrator
def test_the_first_steps_from_a_zero_state_are_scipys():
    """y' = cos t from y = 0: the initial-step rule's small-norm branch (h0 = 1e-6, Hairer,
    Norsett & Wanner II.4) and then the same step-size control as scipy's RK45."""

    def fun(t, y):
        return [math.cos(t)]

    calls = []
    ours = dopri.solve(lambda t, y: calls.append(t) or fun(t, y), (0.0, 10.0), [0.0], 1e-6, 1e-9)
    ref = solve_ivp(fun, (0.0, 10.0), [0.0], method="RK45", rtol=1e-6, atol=1e-9)
    assert ours.status == ref.status == 0
    assert ours.nfev == len(calls)  # the evaluations counted, as solve_ivp's nfev
    assert ours.sol.ts[:6] == pytest.approx(list(ref.t[:6]), rel=1e-6)
    assert len(ours.sol.ts) == len(ref.t)
    assert ours.y[0] == pytest.approx(math.sin(10.0), abs=1e-5)


def test_a_solution_that_blows_up_is_a_failure_with_status_minus_one():
    """y' = y^2, y(0) = 1 is 1 / (1 - t): infinite at t = 1. scipy's solve_ivp reports -1."""
    calls = []
    ours = dopri.solve(lambda t, y: calls.append(t) or [y[0] ** 2], (0.0, 2.0), [1.0], 1e-6, 1e-9)
    ref = solve_ivp(lambda t, y: [y[0] ** 2], (0.0, 2.0), [1.0], method="RK45", rtol=1e-6)
    assert ours.status == ref.status == -1
    assert ours.nfev == len(calls) > 100  # counted up to the failure
    assert ours.sol is None and ours.message


# ------------------------------------------------------------------ Eq. 18, the G&R state
def test_eq18_recruitment_from_deposition():
    """lambda_Rc = lambda_F / lambda_c,h with min and max swapped (the fibre recruited first
    is the most stretched): Table 6's LP deposition (0.84, 0.90, 0.97) at lambda_F 1.94."""
    rc = recruitment_from_deposition(1.94, (0.84, 0.90, 0.97))
    assert rc == pytest.approx((1.94 / 0.97, 1.94 / 0.90, 1.94 / 0.84), rel=1e-15)


def test_the_gr_state_reads_back_from_the_fmu_names():
    rc = {"LP": (1.1, 1.2, 1.3), "DL": (1.4, 1.5, 1.6), "AD": (1.7, 1.8, 1.9)}
    state = GRState(rc, lambda_Rm=1.25, m_smc=1.5)
    values = with_state({"R_0": 3e-3}, state)
    assert values["lambda_Rc_DL_mode"] == 1.5 and values["lambda_Rc_AD_max"] == 1.9
    assert values["lambda_Rm"] == 1.25 and values["m_smc"] == 1.5 and values["R_0"] == 3e-3
    named = {
        "lambda_Rc_LP_min": 1.1, "lambda_Rc_LP_mode": 1.2, "lambda_Rc_LP_max": 1.3,
        "lambda_Rc_DL_min": 1.4, "lambda_Rc_DL_mode": 1.5, "lambda_Rc_DL_max": 1.6,
        "lambda_Rc_AD_min": 1.7, "lambda_Rc_AD_mode": 1.8, "lambda_Rc_AD_max": 1.9,
    }  # fmt: skip
    back = state_from_values({**named, "lambda_Rm": 1.25, "m_smc": 1.5})
    assert back == state


# ------------------------------------------------------------------ sampled void by hand
def test_sampled_void_metrics_by_hand_when_the_flow_starts_late():
    """Samples 0, 0, 2, 4, 2, 0, 0 ml/s at t = 0..6 s: the flow starts half-way between
    the last zero and the first flowing sample (1.5 s) and stops at 4.5 s; the trapezoids
    from the zero one interval before to the zero one interval after give 8 ml."""
    t = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    Q = [x * ML for x in (0.0, 0.0, 2.0, 4.0, 2.0, 0.0, 0.0)]
    P = [500.0, 600.0, 2000.0, 3000.0, 2500.0, 800.0, 700.0]
    m = u.from_samples(t, Q, P)
    assert m["volume"] == pytest.approx(8.0 * ML, rel=1e-12)
    assert m["duration"] == pytest.approx(3.0, rel=1e-12)
    assert m["Q_max"] == 4.0 * ML and m["P_det_Q_max"] == 3000.0
    assert m["time_to_Q_max"] == pytest.approx(1.5, rel=1e-12)
    assert m["Q_mean"] == pytest.approx(8.0 * ML / 3.0, rel=1e-12)
    assert m["P_max"] == 3000.0


def test_clinical_row_is_the_void_in_clinical_units(sham_void):
    """cycles.csv's columns: cmH2O, ml/s-based indices in cmH2O, percent, class names."""
    _, last = sham_void
    row = u.clinical_row(last)
    assert row["P_det_Q_max_cmH2O"] == pytest.approx(last["P_det_Q_max"] / CMH2O, rel=1e-15)
    assert row["P_det_max_cmH2O"] == pytest.approx(last["P_max"] / CMH2O, rel=1e-15)
    assert row["BOOI_cmH2O"] == pytest.approx(last["BOOI"] / CMH2O, rel=1e-15)
    assert row["BCI_cmH2O"] == pytest.approx(last["BCI"] / CMH2O, rel=1e-15)
    assert row["voiding_efficiency_pct"] == pytest.approx(
        100.0 * last["volume"] / (last["volume"] + last["residual"]), rel=1e-12
    )
    assert row["time_to_Q_max_s"] == last["time_to_Q_max"]
    names = {0: "unobstructed", 1: "equivocal", 2: "obstructed"}
    assert row["BOOI_class"] == names[last["BOOI_class"]]
    assert row["BCI_class"] == {0: "weak", 1: "normal", 2: "strong"}[last["BCI_class"]]
    for code, name in names.items():
        assert u.clinical_row({**last, "BOOI_class": code})["BOOI_class"] == name
    leaky = u.clinical_row({"volume": 0.0})
    assert leaky["BOOI_class"] == leaky["BCI_class"] == "" and leaky["BOOI_cmH2O"] == 0.0


def test_a_void_without_inflow_empties_what_was_there():
    """Q_in = 0 (Eq. 13's outflow only): the voided volume is the trigger volume less the
    residual, and nothing flows in."""
    v = {**SHAM, "Q_in": 0.0}
    b = bladder_from_values(v)
    V_trigger = b.trigger_volume() * (1.0 + 1e-12)
    c = Micturition(b, inputs_from_values(v), settings_from_values(v), V_start=V_trigger)
    c.advance(120.0)
    last = c.state.last
    assert c.state.cycle_count == 1 and last["volume"] > 0.5 * V_trigger
    assert last["volume"] + last["residual"] == pytest.approx(V_trigger, rel=1e-9)
    V, V_out, V_in = c.volumes()
    assert V_in == 0.0 and V + V_out == pytest.approx(V_trigger, rel=1e-9)


def test_a_trial_step_that_is_not_finite_is_rejected_not_taken():
    """A right-hand side that is NaN beyond t = 0.5: trial steps reaching there are rejected
    (their error is not finite) and the step shrinks; the solver ends in a failure at 0.5,
    with the exact solution y = t up to there, and never raises."""
    ours = dopri.solve(lambda t, y: [1.0 if t < 0.5 else math.nan], (0.0, 1.0), [0.0], 1e-8, 1e-10)
    assert ours.status == -1 and ours.message
    assert ours.y[0] == pytest.approx(0.5, abs=1e-6)


def _drained(rtol: float, hours: float) -> Micturition:
    """Filling at ~200 Pa passive, the opening pressure set to 100 Pa: it drains (Eq. 13)."""
    c = cycle(rtol=rtol)
    b = c.bladder
    lam_200 = 1.0
    while b.passive_pressure(lam_200) < 200.0:
        lam_200 += 1e-3
    c.advance((b.volume(lam_200) - SHAM["V_start"]) / SHAM["Q_in"])
    assert c.state.phase == FILLING
    c.update(inputs=replace(c.inputs, P_c=100.0))
    assert c.state.phase == LEAKING and not c.state.leak_steady  # draining
    c.advance(c.state.t + hours * 3600.0)
    return c


@pytest.mark.parametrize("rtol", [1e-6, 1e-8])
def test_lowering_p_c_below_the_bladders_pressure_drains_it_to_eq14(rtol):
    """It drains down to where it leaks exactly the inflow, P = P_c + alpha Q_in (Eq. 14),
    to the integrator's tolerance, keeping the mass balance."""
    c = _drained(rtol, 2.0)
    out = c.outputs()
    assert c.state.phase == LEAKING
    assert out["P"] == pytest.approx(100.0 + SHAM["alpha"] * SHAM["Q_in"], rel=10 * rtol)
    assert out["Q"] == pytest.approx(SHAM["Q_in"], rel=2e3 * rtol)
    V, V_out, V_in = c.volumes()
    assert V - SHAM["V_start"] == pytest.approx(V_in - V_out, rel=1e-9)


@pytest.mark.parametrize("rtol", [1e-6, 1e-8])
def test_the_drain_settles_into_the_steady_leak_of_eq14(rtol):
    """The drain ends at the event leak_settled in the closed-form steady leak (the
    micturition module's docstring: the leaking bladder sits at Eq. 14 and leaks Q_in).
    With the sham set's rtol 1e-6 it never did: RK45 hovers within ~2e-6 of Eq. 14, and the
    band was 1e-9 of it; the band above Eq. 14 is now 10 rtol, and the drain settles inside
    it, within 2 h, at 5 rtol above Eq. 14 (the event aims at the band's middle)."""
    c = _drained(rtol, 2.0)
    assert c.state.leak_steady
    assert c.outputs()["Q"] == SHAM["Q_in"]
    p_leak = 100.0 + SHAM["alpha"] * SHAM["Q_in"]
    assert c.outputs()["P"] == pytest.approx(p_leak * (1.0 + 5.0 * rtol), rel=1e-3 * rtol)


def test_a_contraction_whose_rise_time_is_cut_below_its_age_fails_at_once():
    """Obstructed (P_c 8487 Pa, Table 6: no flow), 3 s into the contraction k_m1 drops from
    1 s to 0.1 s: Eq. 12's ramp is then past S_FULL, so the contraction fails there, and
    relaxes from S = 1 - 1/(1 + (3/0.1)^4) with k_m2 = 1 s."""
    v = {**SHAM, "P_c": 8487.0}
    b = bladder_from_values(v)
    V_trigger = b.trigger_volume() * (1.0 + 1e-12)
    c = Micturition(b, inputs_from_values(v), settings_from_values(v), V_start=V_trigger)
    assert c.state.phase == CONTRACTION
    c.advance(3.0)
    V = c.volumes()[0]
    c.update(settings=replace(c.settings, k_m1=0.1))
    c.advance(3.0)
    s = c.state
    assert s.failed_contractions == 1 and s.phase == RELAXATION and s.cycle_count == 0
    S = 1.0 - 1.0 / (1.0 + 30.0**4)
    assert s.S_crit == pytest.approx(S, rel=1e-12)
    assert c.next_event_time() == pytest.approx(3.0 + (S / 1e-3 - 1.0) ** 0.25, rel=1e-12)
    assert c.volumes()[0] == pytest.approx(V, rel=1e-12)
    assert V == pytest.approx(V_trigger + 3.0 * SHAM["Q_in"], rel=1e-12)


def test_a_non_finite_start_fails_before_any_evaluation():
    """y0 = NaN: status -1 with a message, and nfev counts the evaluations made: none."""
    calls = []
    bad = dopri.solve(lambda t, y: calls.append(t) or [1.0], (0.0, 1.0), [math.nan], 1e-8, 1e-10)
    assert bad.status == -1 and bad.message and bad.nfev == len(calls) == 0


def test_a_cycle_without_a_start_volume_starts_unloaded():
    """V_start not given: the bladder starts at its unloaded volume 4/3 pi R_0^3."""
    c = Micturition(bladder_from_values(SHAM), inputs_from_values(SHAM))
    V_0 = 4.0 / 3.0 * math.pi * SHAM["R_0"] ** 3
    assert c.volumes()[0] == pytest.approx(V_0, rel=1e-12)
    assert c.outputs()["lambda"] == pytest.approx(1.0, rel=1e-12)
