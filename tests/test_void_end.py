"""A void ends when the bladder pressure is at or below P_c, whichever input made it so and in
whatever phase of the void (Eq. 13: flow only while P > P_c). Raising P_c above the pressure
mid-void ran the voiding segment on with the open branch's negative flow: urine flowed back
into the bladder (V_outflow fell, V rose beyond the inflow) while every status was OK."""

from __future__ import annotations

import pytest

VOIDING = 2
DAY = 86400.0
HOUR = 3600.0


def _into_void(d, seconds_of_flow: float) -> None:
    """Step the sham bladder (1 s steps) until it has voided for ``seconds_of_flow``."""
    d.start()
    while d.get("phase") != VOIDING:
        d.step(1.0 if d.t > 0.9 * DAY else 600.0)
        assert d.t < 2 * DAY, "no void in two days"
    for _ in range(round(seconds_of_flow)):
        d.step(1.0)
    assert d.get("phase") == VOIDING
    assert d.get("Q") > 0.0


def _run_and_check_mass(d, hours: float, step: float = 10.0) -> tuple[float, float]:
    """Step on; V_outflow never falls and V never exceeds V + the inflow since the change."""
    V0, V_in0 = d.get("V"), d.get("V_inflow")
    out = out0 = d.get("V_outflow")
    for _ in range(round(hours * HOUR / step)):
        d.step(step)
        now, V, V_in = d.get("V_outflow"), d.get("V"), d.get("V_inflow")
        assert now >= out, f"V_outflow fell from {out} to {now} m3 at t = {d.t} s"
        out = now
        assert V <= V0 + (V_in - V_in0) * (1 + 1e-12) + 1e-18
        # conservation: what is in plus what went out is what was there plus what came in
        assert V + (now - out0) == pytest.approx(V0 + (V_in - V_in0), rel=1e-9, abs=1e-15)
        assert d.get("Q") >= 0.0
    return V0, out


@pytest.mark.parametrize(
    "seconds_of_flow", [1.0, 4.0, 9.0]
)  # before and after the flow peak (2.3 s)
def test_raising_p_c_above_the_pressure_mid_void_ends_the_void(make_driver, seconds_of_flow):
    d = make_driver()
    try:
        _into_void(d, seconds_of_flow)
        voids, out_at_change = d.get("cycle_count"), d.get("V_outflow")
        d.set(P_c=2.0 * d.get("P"))  # the urethra closes at once
        d.step(1.0)
        assert d.get("phase") != VOIDING
        assert d.get("cycle_count") == voids + 1  # the void ended, and was counted
        assert d.get("Q") == 0.0
        assert d.get("V_outflow") == out_at_change  # nothing passed after the closure
        assert d.get("last_void.volume") > 0.0
        _run_and_check_mass(d, hours=1.0)
    finally:
        d.close()


def test_raising_alpha_mid_void_keeps_the_mass_balance(make_driver):
    """A much higher resistance slows the flow; the void ends where P falls to P_c."""
    d = make_driver()
    try:
        _into_void(d, 4.0)
        voids = d.get("cycle_count")
        d.set(alpha=100.0 * d.get("alpha"))
        _run_and_check_mass(d, hours=1.0, step=1.0)
        assert d.get("cycle_count") == voids + 1
        assert d.get("phase") != VOIDING
    finally:
        d.close()


def test_p_c_raised_to_just_below_the_pressure_lets_the_void_run_on(make_driver):
    """The other side of the edge: with P still above P_c the void goes on, positive flow."""
    d = make_driver()
    try:
        _into_void(d, 4.0)
        voids = d.get("cycle_count")
        d.set(P_c=d.get("P") - 1.0)
        d.step(0.1)
        assert d.get("phase") == VOIDING and d.get("Q") > 0.0
        _run_and_check_mass(d, hours=1.0, step=1.0)
        assert d.get("cycle_count") == voids + 1
    finally:
        d.close()


def _sham_flow_start() -> float:
    """Time (s) at which the sham bladder's second void starts to flow (to 0.01 s)."""
    from cmmg_fmu import parameters
    from cmmg_fmu.cosim.inprocess import InProcessHost

    host = InProcessHost()
    try:
        host.start(parameters.get("sham").values())
        host.step(DAY)
        while host.get_int("phase") != VOIDING:
            host.step(0.01)
        return host.t
    finally:
        host.close()


def test_an_obstruction_that_falls_4_s_into_a_void_gives_its_rows(tmp_path):
    """tau = 0 four seconds into a sham void raises P_c above the voiding pressure: the run
    was "leaky to the end" with 0 rows (the void never ended); 80 s later it had its rows."""
    from scenario_files import scenario_text

    from cmmg_fmu import scenario
    from cmmg_fmu.gr import master

    path = tmp_path / "mid_void.toml"
    path.write_text(scenario_text("mid_void", sham_days=(_sham_flow_start() + 4.0) / DAY, days=3.0))
    rows = master.run(scenario.load(path), None, host="in-process").rows
    voids = [r for r in rows if r["phase"] == "void"]
    assert voids and all(r["void_volume_ml"] > 0.0 for r in voids)  # the interrupted void, at least
    assert len(rows) > len(voids)  # and the leaky G&R steps after it


def test_a_coupled_purr_urethra_closed_mid_void_ends_the_void(make_driver):
    """The external outlet with Schaefer's PURR computed by the host each 0.1 s from P: raising
    the PURR's opening pressure above P after the flow peak makes Q_out 0, which ends the void;
    the volumes balance throughout (Q_out >= 0 is enforced by the FMU)."""
    from cmmg_fmu.physics.outlets import purr_conductance, purr_flow

    C, p_muo = purr_conductance(1e-7, 2500.0), 1450.0
    d = make_driver()
    try:
        d.start(external_outlet=True)
        seen_flow, closed_at, voids = False, None, 0
        V_total0 = d.get("V") + d.get("V_outflow") - d.get("V_inflow")
        while d.t < 2 * DAY:
            d.set(Q_out=purr_flow(d.get("P"), p_muo, C))
            d.step(0.1 if d.get("phase") in (1, 2) else 600.0)
            if d.get("phase") == VOIDING and not seen_flow:
                seen_flow, voids, start = True, d.get("cycle_count"), d.t
            if seen_flow and closed_at is None and d.t - start > 4.0:
                p_muo, closed_at = 2.0 * d.get("P"), d.t  # the urethra closes
            if closed_at is not None and d.t > closed_at + 1.0:
                break
        assert closed_at is not None
        assert d.get("phase") != VOIDING and d.get("cycle_count") == voids + 1
        V_total = d.get("V") + d.get("V_outflow") - d.get("V_inflow")
        assert V_total == pytest.approx(V_total0, rel=1e-12, abs=1e-18)
    finally:
        d.close()
