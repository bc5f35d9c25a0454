"""The micturition cycle in-process: analytic steady states and conservation laws."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from cmmg_fmu.parameters import bladder_from_values, get, inputs_from_values, settings_from_values
from cmmg_fmu.physics import leak_pressure
from cmmg_fmu.physics.micturition import LEAKING, VOIDING, Micturition, crit_flow

SHAM = get("sham").values()


def cycle(**changes) -> Micturition:
    v = {**SHAM, **changes}
    return Micturition(
        bladder_from_values(v), inputs_from_values(v), settings_from_values(v), V_start=v["V_start"]
    )


def test_obstructed_bladder_leaks_at_the_pressure_of_eq14():
    """P_c^BOO = 8487 Pa (Table 6): the sham bladder cannot void and settles where the leak
    flow equals the inflow, P = alpha Q_in + P_c."""
    c = cycle(P_c=8487.0)
    c.advance(10 * 86400.0)
    out = c.outputs()
    assert c.state.phase == LEAKING
    assert c.state.cycle_count == 0 and c.state.failed_contractions == 1
    assert not c.can_void()
    expected = leak_pressure(SHAM["Q_in"], 8487.0, SHAM["alpha"])
    assert out["P"] == pytest.approx(expected, rel=1e-7)
    assert out["Q"] == pytest.approx(SHAM["Q_in"], rel=1e-4, abs=0.0)  # abs: Q_in ~1e-11


def test_volume_balance_over_voids_and_leak():
    for P_c in (SHAM["P_c"], 8487.0):
        c = cycle(P_c=P_c)
        c.advance(3 * 86400.0 + 5.0)
        V, V_out, V_in = c.volumes()
        assert V - SHAM["V_start"] == pytest.approx(V_in - V_out, rel=1e-9, abs=1e-18)


def test_void_volume_equals_emptied_volume_plus_inflow_during_the_void():
    c = cycle()
    c.advance(2 * 86400.0)
    last = c.state.last
    emptied = c.bladder.volume(last["lambda_F"]) - last["residual"]
    # the void (trigger to end of flow) lasts well under a minute of inflow
    assert emptied < last["volume"] < emptied + SHAM["Q_in"] * 60.0
    assert last["lambda_m_F"] == pytest.approx(SHAM["lambda_m_h"], rel=1e-9)


def test_a_contraction_that_barely_overcomes_p_c_still_ends_its_void():
    """P_c 2 Pa below the fully activated pressure at the trigger: the peak flow is below
    20 Q_in, so Appendix B's Q_crit = Q_max / 20 lies below the inflow the flow settles at,
    and that void would never end. Q_crit on the flow in excess of the inflow ends it."""
    b = bladder_from_values(SHAM)
    P_c = b.pressure(b.stretch(b.trigger_volume()), 1.0) - 2.0
    inputs = replace(inputs_from_values(SHAM), P_c=P_c)
    c = Micturition(b, inputs, settings_from_values(SHAM), V_start=0.999 * b.trigger_volume())
    c.advance(86400.0)
    last = c.state.last
    assert c.state.cycle_count >= 1
    assert 0.0 < last["Q_max"] < 20.0 * inputs.Q_in  # the case Q_max / 20 never reaches
    assert crit_flow(last["Q_max"], inputs.Q_in, 0.05) > inputs.Q_in
    assert last["t_end"] - last["t_trigger"] < 3600.0
    assert c.state.phase != VOIDING or math.isfinite(c.next_event_time())
    V, V_out, V_in = c.volumes()
    assert V + V_out == pytest.approx(0.999 * b.trigger_volume() + V_in, rel=1e-9, abs=0.0)


@pytest.mark.parametrize("external", [False, True])
def test_the_cycles_stimulus_is_eq12_in_every_phase(external):
    """S(tau) in each phase, before and after t_crit, with the reflex (Eq. 12 written out:
    0 outside an episode, the ramp 1 - 1/(1 + (tau/k_m1)^4) until t_crit, then
    S(t_crit)/(1 + ((tau - t_crit)/k_m2)^4)) and with the external input (its value)."""
    from cmmg_fmu.physics.micturition import CONTRACTION, FILLING, RELAXATION

    v = get("sham").values() | {"external_stimulus": external}
    cycle = Micturition(
        bladder_from_values(v), replace(inputs_from_values(v), stimulus=0.35),
        settings_from_values(v),
    )  # fmt: skip
    k_m1, k_m2, S_crit = v["k_m1"], v["k_m2"], 0.93

    def eq12(phase: int, tau_crit: float, tau: float) -> float:
        if external:
            return 0.35
        if phase in (FILLING, LEAKING) or tau <= 0.0:
            return 0.0
        if tau >= tau_crit:
            return S_crit if tau == tau_crit else S_crit / (1 + ((tau - tau_crit) / k_m2) ** 4)
        return 1 - 1 / (1 + (tau / k_m1) ** 4)

    s = cycle.state
    cases = [(FILLING, math.nan), (LEAKING, math.nan), (CONTRACTION, math.nan)]
    cases += [(VOIDING, math.nan), (VOIDING, 2.5), (RELAXATION, 2.5)]
    taus = [-1.0, 0.0, 0.4, 1.0, 2.5 - 1e-12, 2.5, 2.5 + 1e-12, 3.1, 8.0, 40.0]
    for phase, tau_crit in cases:
        s.phase, s.tau_crit, s.S_crit = phase, tau_crit, S_crit
        for tau in taus:
            expected = eq12(phase, tau_crit, tau)
            assert cycle._stimulus(tau) == pytest.approx(expected, rel=1e-14, abs=1e-300), (
                phase, tau_crit, tau,
            )  # fmt: skip
