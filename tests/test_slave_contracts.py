"""The bladder slave's FMI contracts that the other in-process tests leave open (issue 17,
written against the mutants that survived them): the outputs before initialisation written
out, a start time other than 0, the tolerance on the host's communication point, states
saved before initialisation and states that are not this FMU's, and the refusal messages of
the setters. The slave is driven as pythonfmu's binary drives it (``cosim.inprocess``).
"""

from __future__ import annotations

import json
import math

import pytest
from fmpy.fmi1 import FMICallException
from pythonfmu.enums import Fmi2Status

from cmmg_fmu.cosim.inprocess import InProcessHost
from cmmg_fmu.fmu.guarded import seal, unseal
from cmmg_fmu.parameters import get

SHAM = get("sham").values()
Q_IN = SHAM["Q_in"]


def errors(slave) -> list[str]:
    queue, slave.log_queue = slave.log_queue, []
    return [m.msg for m in queue if m.status.value >= Fmi2Status.error.value]


def trigger_volume() -> float:
    """4/3 pi (R_0 lambda_Rm lambda_m,h)^3: the SMC stretch reaches lambda_m,h."""
    return 4.0 / 3.0 * math.pi * (SHAM["R_0"] * SHAM["lambda_Rm"] * SHAM["lambda_m_h"]) ** 3


def test_outputs_before_initialisation_are_the_start_geometry():
    """The sphere of V_start: R = (3 V / 4 pi)^(1/3), lambda = R / R_0, lambda_m = lambda /
    lambda_Rm; filling (phase 0), nothing voided, no event pending (1e300)."""
    host = InProcessHost()
    R = (3.0 * SHAM["V_start"] / (4.0 * math.pi)) ** (1.0 / 3.0)
    out = host.get(["R", "lambda", "lambda_m", "t_next_event", "V_outflow", "last_void.volume"])
    assert out["R"] == pytest.approx(R, rel=1e-12)
    assert out["lambda"] == pytest.approx(R / SHAM["R_0"], rel=1e-12)
    assert out["lambda_m"] == pytest.approx(R / SHAM["R_0"] / SHAM["lambda_Rm"], rel=1e-12)
    assert out["t_next_event"] == 1e300 and out["V_outflow"] == 0.0
    assert out["last_void.volume"] == 0.0
    assert host.get_int("phase") == 0 and host.get_int("cycle_count") == 0
    # the sham bladder can void against its P_c (Table 2: it voids daily) and is armed
    assert host.get_bool("can_void") is True and host.get_bool("armed") is True
    host.start({})
    after = host.get(["R", "lambda", "lambda_m"])
    assert after == pytest.approx({k: out[k] for k in after}, rel=1e-12)
    assert host.get_int("phase") == 0
    host.close()


def test_a_start_time_other_than_zero_is_the_cycles_clock():
    """setupExperiment(t0 = 5000 s): doStep continues from t0, the bladder fills from
    V_start at Q_in from t0, and the trigger comes (V_trigger - V_start) / Q_in after t0."""
    t0 = 5000.0
    host = InProcessHost()
    host.start({}, start_time=t0)
    t_trigger = t0 + (trigger_volume() - SHAM["V_start"]) / Q_IN
    assert host.get(["t_next_event"])["t_next_event"] == pytest.approx(t_trigger, rel=1e-12)
    host.step(1000.0)
    V = host.get(["V"])["V"]
    assert V == pytest.approx(SHAM["V_start"] + Q_IN * 1000.0, rel=1e-12)
    host.step(t_trigger - host.t + 60.0)
    assert host.get_int("cycle_count") == 1
    assert host.get(["last_void.t_trigger"])["last_void.t_trigger"] == pytest.approx(
        t_trigger, rel=1e-12
    )
    host.close()


def test_the_communication_point_may_differ_from_the_fmus_time_by_rounding():
    """A host that computes its time as t0 + n h rather than by sums is off by rounding:
    within 1e-9 of the time (relative, at t = 1e5 s: 1e-4 s) the step is taken; further off
    it is refused and the FMU's time stays."""
    host = InProcessHost()
    host.start({})
    host.step(1e5)
    slave = host.slave
    V0 = host.get(["V"])["V"]
    slave.do_step(1e5 + 1e-6, 10.0)  # rounding-sized: accepted
    assert errors(slave) == []
    assert slave._cycle.state.t == 1e5 + 1e-6 + 10.0
    assert host.get(["V"])["V"] == pytest.approx(V0 + Q_IN * (10.0 + 1e-6), rel=1e-12)
    t = slave._cycle.state.t
    slave.do_step(t + 1e-3, 10.0)  # not the FMU's time: refused
    (message,) = errors(slave)
    assert "does not continue from the FMU's time" in message
    assert slave._cycle.state.t == t
    host.close()


# ------------------------------------------------------------------ saved states
def test_a_state_saved_before_initialisation_restores():
    """FMI 2.0 allows getFMUstate in the instantiated state: restoring it gives an FMU that
    initialises as a fresh one."""
    host = InProcessHost()
    data = host.serialize()
    host.set({"Q_in": 2.0 * Q_IN})
    host.deserialize(data, 0.0)  # no error
    assert host.get(["Q_in"])["Q_in"] == Q_IN
    host.start({})
    host.step(1000.0)
    assert host.get(["V"])["V"] == pytest.approx(SHAM["V_start"] + Q_IN * 1000.0, rel=1e-12)
    host.close()


def _edited(data: bytes, edit) -> bytes:
    state = json.loads(unseal(data))
    edit(state)
    return seal(json.dumps(state).encode())  # a good checksum: the content is what is refused


@pytest.mark.parametrize(
    "edit, named",
    [
        (lambda s: s["values"].update(foo=1.0), "values does not hold this FMU's parameters"),
        (lambda s: s["applied"].pop("alpha"), "applied does not hold this FMU's parameters"),
        (lambda s: s["applied"].update(alpha=-1.0), "alpha = -1.0"),
        (lambda s: s["values"].update(k_nc=0.0), "k_nc = 0.0"),
    ],
)
def test_a_state_with_parameters_that_are_not_this_fmus_is_refused(edit, named):
    """The parameters a state carries, those set and those the cycle ran on, are checked as
    at initialisation: a key too many or too few, a value out of range, and the FMU keeps
    its own state."""
    host = InProcessHost()
    host.start({})
    host.step(1000.0)
    data = host.serialize()
    V = host.get(["V"])["V"]
    with pytest.raises(FMICallException) as err:
        host.deserialize(_edited(data, edit), 1000.0)
    assert named in str(err.value.__cause__)
    assert host.get(["V"])["V"] == V
    host.deserialize(data, 1000.0)  # the state itself is fine
    host.close()


# ------------------------------------------------------------------ refusal messages
def test_every_setter_names_the_unknown_value_reference():
    host = InProcessHost()
    slave = host.slave
    for setter, value in (
        (slave.set_real, 1.0),
        (slave.set_integer, 1),
        (slave.set_boolean, True),
        (slave.set_string, "x"),
    ):
        setter([99999], [value])
        (message,) = errors(slave)
        assert "value references [99999]" in message, setter.__name__
    phase = host._vr["phase"]  # an Integer output: not settable
    slave.set_integer([phase], [3])
    (message,) = errors(slave)
    assert f"value references [{phase}]" in message
    assert host.get_int("phase") == 0
    host.close()


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda h: h.set({"alpha": 0.0}), "refused: alpha = 0.0 Pa.s/m3 must be > 0"),
        (
            lambda h: h.set({"R_0": 2e-3}),
            "refused: R_0 is a fixed parameter and cannot change after initialisation "
            "(tried 0.002); reset the FMU first",
        ),
        (
            lambda h: h.slave.do_step(h.t, 0.0),
            "doStep refused: communication step size 0.0 must be > 0",
        ),
    ],
)
def test_a_refusal_says_what_was_refused_and_why(call, message):
    host = InProcessHost()
    host.start({})
    try:
        call(host)
    except FMICallException as err:
        assert str(err.__cause__) == message
    else:
        assert errors(host.slave) == [message]
    assert host.get(["alpha", "R_0"]) == {"alpha": SHAM["alpha"], "R_0": SHAM["R_0"]}
    host.close()


def test_a_host_that_skips_setup_experiment_starts_at_zero():
    """fmi2SetupExperiment not called: the FMU initialises with the start time 0 s."""
    host = InProcessHost()
    slave = host.slave
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    assert errors(slave) == []
    slave.do_step(0.0, 1000.0)
    assert errors(slave) == []
    assert host.get(["V"])["V"] == pytest.approx(SHAM["V_start"] + Q_IN * 1000.0, rel=1e-12)
    host.close()


def test_a_relaxation_is_integrated_by_the_step_that_enters_it(monkeypatch):
    """Decision 46: a relaxation (a segment without events) is built at the flow stop but
    integrated only when a step goes past its start (in that doStep) or its trajectory is
    read. So a step that ends at the flow stop, and reads of the cycle's state there,
    integrate nothing more, and an RK45 failure in the relaxation fails the doStep that
    enters it (fmi2Error naming the phase)."""
    from cmmg_fmu.physics.kernel_loader import KERNEL

    host = InProcessHost()
    host.start({})
    while host.get_int("cycle_count") == 0:
        t_next = host.get(["t_next_event"])["t_next_event"]
        host.step(max(t_next - host.t, 4.0 * math.ulp(host.t)))
    assert host.get_int("phase") == 3  # the flow has just stopped: relaxation
    solves = []

    def failing_solve(segment, t0, t1, y0, y1, rtol, atol):
        solves.append(len(segment.event_kinds()))
        return KERNEL.Solution(-1, "injected failure", -1, math.nan, None, (y0, y1), 0, 0, 0)

    monkeypatch.setattr(KERNEL, "solve", failing_solve)
    t_next = host.get(["t_next_event"])["t_next_event"]  # read at the relaxation's start
    assert host.get_int("phase") == 3 and host.get_int("cycle_count") == 1
    assert solves == [] and t_next > host.t
    with pytest.raises(FMICallException) as raised:
        host.step(0.5)
    assert "RK45 failed in phase 3" in str(raised.value.__cause__)
    assert solves == [0]
    host.close()


def test_a_serialized_state_with_one_digit_changed_is_refused():
    """Without a checksum 19 of 20 one-digit edits of a serialized state were restored: each
    is the valid state of another bladder. Every digit edited is refused now, and the state
    as written still restores."""
    host = InProcessHost()
    host.start({})
    host.step(1000.0)
    data = host.serialize()
    V = host.get(["V"])["V"]
    body = unseal(data)
    digits = [i for i, c in enumerate(body) if chr(c).isdigit()]
    start = len(data) - len(body)
    for i in digits[:: max(1, len(digits) // 20)][:20]:
        edited = bytearray(data)
        edited[start + i] = ord("1") if body[i] != ord("1") else ord("2")
        with pytest.raises(FMICallException) as err:
            host.deserialize(bytes(edited), 1000.0)
        assert "SHA-256 does not match" in str(err.value.__cause__)
    assert host.get(["V"])["V"] == V
    host.deserialize(data, 1000.0)
    host.close()
