"""master.run(..., host="in-process"): the FMU's slave class without FMI gives the FMU's rows."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest
from fmpy.fmi1 import FMICallException

from cmmg_fmu import scenario
from cmmg_fmu.cosim.host import FMUHost
from cmmg_fmu.cosim.inprocess import InProcessHost
from cmmg_fmu.gr import master

ROOT = Path(__file__).resolve().parents[1]


def test_in_process_run_gives_the_fmu_rows(bladder_fmu):
    # 10 days of obstruction: the failed contraction, the leaky phase and voiding again
    sc = replace(scenario.load(ROOT / "scenarios" / "boo_gf1.toml"), trace_days=[], days=10.0)
    through_fmu = master.run(sc, bladder_fmu).rows
    in_process = master.run(sc, None, host="in-process").rows
    assert {r["phase"] for r in through_fmu} == {"void", "leaky"}
    assert len(in_process) == len(through_fmu)
    for a, b in zip(in_process, through_fmu, strict=True):
        assert a.keys() == b.keys()
        for key, value in b.items():
            assert a[key] == (value if isinstance(value, str) else pytest.approx(value, rel=1e-9))


def test_in_process_host_raises_on_an_error_as_fmpy_does():
    host = InProcessHost()
    host.start({})
    host.step(3600.0)
    with pytest.raises(FMICallException, match="fmi2SetReal") as err:
        host.set({"alpha": -1.0})
    assert "alpha = -1.0" in str(err.value.__cause__)
    host.step(3600.0)  # the instance works on with the previous alpha
    assert host.get(["V"])["V"] > 0.0
    host.close()


def test_unknown_host_kind_is_refused():
    sc = scenario.load(ROOT / "scenarios" / "sham.toml")
    with pytest.raises(ValueError, match="'in process'"):
        master.run(sc, None, host="in process")


def _fresh_discrete(host) -> dict:
    """Every Integer and Boolean output read on its own, past the host's held values."""
    kinds = {"Integer": host._get_ints, "Boolean": host._get_bools}
    names = host._held._kind
    vr = host.vr if isinstance(host, FMUHost) else host._vr
    return {name: kinds[kind]([vr[name]])[0] for name, kind in names.items()}


def _held_discrete(host) -> dict:
    get = {"Integer": host.get_int, "Boolean": host.get_bool}
    return {name: get[kind](name) for name, kind in host._held._kind.items()}


@pytest.mark.parametrize("kind", ["in-process", "fmu"])
def test_held_outputs_are_the_fmus_after_every_change(kind, bladder_fmu):
    # the master reads phase, cycle_count and armed once per state of the FMU (one call per
    # type), and t_next_event with other Reals; after a step, a set and a restore the held
    # values must be the FMU's own
    host = InProcessHost() if kind == "in-process" else FMUHost(bladder_fmu)
    try:
        host.start({"Q_in": 2e-10})
        assert set(host._held._kind) == {
            "phase", "cycle_count", "armed", "can_void",
            "last_void_class.BOOI", "last_void_class.BCI",
        }  # fmt: skip
        seen = []
        for _ in range(400):  # through the first void, event to event
            assert _held_discrete(host) == _fresh_discrete(host)
            seen.append(host.get_int("phase"))
            saved = host.save()
            assert host.get(["P"])["P"] == host._get_reals(["P"])[0]
            t_next = host.get(["t_next_event"])["t_next_event"]  # held since the read of P
            assert t_next == host._get_reals(["t_next_event"])[0]
            host.step(min(max(t_next - host.t, 1e-6), 3600.0))
            if host.get_int("cycle_count") == 1:
                break
            host.free_state(saved)
        assert host.get_int("cycle_count") == 1 and set(seen) >= {0, 1, 2}
        assert _held_discrete(host) == _fresh_discrete(host)
        host.restore(saved)  # back to before the void's end
        assert host.get_int("cycle_count") == 0 == _fresh_discrete(host)["cycle_count"]
        host.free_state(saved)
        host.set({"P_c": 1e6})  # applied at the next step: no flow, a failed contraction
        assert _held_discrete(host) == _fresh_discrete(host)
    finally:
        host.close()


def _outputs(host) -> dict:
    names = [n for n, kind in host._type.items() if kind == "Real"]
    reals = host.get(names)
    return reals | {n: host.get_int(n) for n in ("phase", "cycle_count")}


@pytest.mark.parametrize("phase", [0, 2])  # filling (its trigger a root solve) and voiding
def test_a_saved_state_restores_as_its_serialized_copy_does(phase):
    # decision 50: a state the slave saved comes back unchecked with its cycle and segment;
    # the same state through bytes is decoded, checked and rebuilt: both continue alike
    host = InProcessHost()
    host.start({"Q_in": 2e-10})
    while host.get_int("phase") != phase or host.get_int("cycle_count") == 0:
        t_next = host.get(["t_next_event"])["t_next_event"]
        host.step(min(max(t_next - host.t, 1e-6), 3600.0) / (2.0 if phase else 1.0))
    saved, data, t0 = host.save(), host.serialize(), host.t

    def go_on() -> list[dict]:
        out = []
        for h in (0.01, 0.3, 7.0, 60.0, 3600.0, 40000.0):
            host.step(h)
            out.append(_outputs(host))
        return out

    reference = go_on()
    assert reference[-1]["cycle_count"] > 1 or reference[-1]["V"] != reference[0]["V"]
    host.restore(saved)
    assert host.t == t0 and go_on() == reference
    host.deserialize(data, t0)
    assert go_on() == reference
    host.close()
