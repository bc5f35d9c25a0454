"""The cycle's RK45 (cmmg_fmu/physics/dopri.py) against scipy's solve_ivp, the method it
reproduces, and against exact solutions."""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest
from scipy.integrate import solve_ivp

from cmmg_fmu.parameters import bladder_from_values, get, inputs_from_values, settings_from_values
from cmmg_fmu.physics import dopri, micturition
from cmmg_fmu.physics.kernel_loader import KERNEL
from cmmg_fmu.physics.micturition import Micturition


def oscillator(t, y):
    """A damped, driven oscillator: smooth, two states, steps of varying size."""
    return [y[1], -0.3 * y[1] - 4.0 * y[0] + math.sin(1.7 * t)]


def test_steps_dense_output_and_events_match_scipy_rk45():
    def crossing(t, y):
        return y[0] + 0.2

    crossing.direction = -1
    ours = dopri.solve(
        oscillator, (0.0, 30.0), [1.0, 0.0], rtol=1e-8, atol=1e-11, events=[crossing]
    )
    crossing.terminal = True
    ref = solve_ivp(
        oscillator, (0.0, 30.0), [1.0, 0.0], method="RK45", rtol=1e-8, atol=1e-11,
        events=[crossing], dense_output=True,
    )  # fmt: skip
    assert ours.status == ref.status == 1
    # The same method and step-size control: the same number of steps. Not the same steps to
    # rounding: the error estimate is a sum of stage terms that cancel to ~1e-6 of their size,
    # so the summation order (numpy's BLAS against Python's) moves step sizes by ~1e-6 and the
    # solutions apart within the tolerance.
    assert len(ours.sol.ts) == len(ref.t)
    t_event = ref.t_events[0][0]
    assert 0.5 < t_event < 30.0
    assert ours.t_events[0][0] == pytest.approx(t_event, rel=1e-8)
    for t in (0.013, 0.25 * t_event, 0.8 * t_event, t_event):
        assert ours.sol(t) == pytest.approx(list(ref.sol(t)), rel=1e-7, abs=1e-9)


def test_exact_solution_to_the_tolerance_without_dense_output():
    sol = dopri.solve(lambda t, y: [-y[0], 2.0 * t], (0.0, 5.0), [1.0, 0.0], 1e-10, 1e-10,
                      dense_output=False)  # fmt: skip
    assert sol.status == 0 and sol.sol is None
    assert sol.y[0] == pytest.approx(math.exp(-5.0), rel=1e-8)
    assert sol.y[1] == pytest.approx(25.0, rel=1e-10)


def test_backward_span_is_refused():
    with pytest.raises(ValueError, match="t_span"):
        dopri.solve(oscillator, (1.0, 1.0), [0.0, 0.0], 1e-8, 1e-11)


def _sham_void() -> dict:
    v = get("sham").values()
    c = Micturition(
        bladder_from_values(v), inputs_from_values(v), settings_from_values(v), V_start=v["V_start"]
    )
    c.advance(87000.0)
    assert c.state.cycle_count == 1
    return c.state.last


def test_sham_void_metrics_match_the_cycle_on_scipy_solve_ivp(monkeypatch):
    ours = _sham_void()

    def scipy_solve(segment, t0, t1, y0, y1, rtol, atol):
        """The segment kernel's solve on scipy's solve_ivp, with the segment's right-hand
        side and event functions."""
        events = segment.event_functions()
        sol = solve_ivp(segment.rhs, (t0, t1), [y0, y1], method="RK45", rtol=rtol, atol=atol,
                        events=events or None, dense_output=True)  # fmt: skip
        hits = [(ts[0], i) for i, ts in enumerate(sol.t_events or []) if len(ts)]
        t_event, event = min(hits) if hits else (math.nan, -1)
        return SimpleNamespace(status=sol.status, message=sol.message, event=event,
                               t_event=float(t_event), sol=sol.sol)  # fmt: skip

    monkeypatch.setattr(KERNEL, "solve", scipy_solve)
    ref = _sham_void()
    # The flow-peak event is a central difference of P (h = 1e-6 lambda), which turns
    # rounding-level differences into ~1e-10 relative ones; 1e-8 is the integrator's rtol.
    for key, value in ref.items():
        assert ours[key] == pytest.approx(value, rel=1e-8, abs=1e-18), key


def test_segments_run_to_eq_13s_kink_without_rejected_steps(monkeypatch):
    """Decision 45: a contraction passes no urine up to flow_start, and a void flows on Eq.
    13's linear branch up to flow_stop, so the right-hand side is smooth up to each segment's
    end. A sham void then has no rejected step in either (the kinked right-hand side had
    the stages of a step past the end see the other branch: ~4 rejections in a void's last
    segment, ~20 tries in its contraction), and the contraction's volume is V_0 + Q_in tau
    exactly along the dense output (analytic: no flow)."""
    v = get("sham").values()
    tries: dict = {}
    contraction: list = []
    build, solve = Micturition._ode_segment, KERNEL.solve

    def segment(self):
        s = self.state
        seg = build(self)
        if s.phase == micturition.CONTRACTION:
            contraction.append((seg, s.V0, self.inputs.Q_in))
        return seg

    def counted_solve(kernel_segment, *args):
        sol = solve(kernel_segment, *args)
        key = (kernel_segment.flow, kernel_segment.event_kinds())
        attempts, rejected = tries.get(key, (0, 0))
        tries[key] = (attempts + sol.attempts, rejected + sol.rejected)
        return sol

    monkeypatch.setattr(Micturition, "_ode_segment", segment)
    monkeypatch.setattr(KERNEL, "solve", counted_solve)
    cycle = Micturition(
        bladder_from_values(v), inputs_from_values(v), settings_from_values(v), V_start=v["V_start"]
    )
    cycle.advance(87000.0)
    assert cycle.state.cycle_count == 1
    last_segment = (KERNEL.OPEN_FLOW, (KERNEL.FLOW_STOP,))  # after the peak and Q_crit
    for key in ((KERNEL.NO_FLOW, (KERNEL.FLOW_START,)), last_segment):
        attempts, rejected = tries[key]
        assert attempts > 0 and rejected == 0, key
    ((seg, V0, q_in),) = contraction
    for x in (0.0, 0.3, 0.7, 1.0):
        tau = seg.tau0 + x * (seg.tau_stop - seg.tau0)
        assert seg.eval(tau)[0] == pytest.approx(V0 + q_in * (tau - seg.tau0), rel=1e-13)
