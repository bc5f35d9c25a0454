"""The FMI 3.0 FMUs (`cmmg build --fmi 3`, fmu_build/fmi3.py): the FMI 2.0 slaves behind
pythonfmu3, with the error statuses, start time, modelDescription and early return that
pythonfmu3 alone lacks (docs/fmi.md)."""

from __future__ import annotations

import ctypes
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fresh_interpreter import engine_run, skip_unless

from cmmg_fmu.cli import main as cmmg
from fmu_build import SLAVES

DAY = 86400.0
ERROR = 3  # fmi3Error
FMI2_NAMES = {slave: Path(name).stem for slave, name in SLAVES.items()}


@pytest.fixture(scope="module")
def fmi3_dir(tmp_path_factory) -> Path:
    """All five FMI 3.0 FMUs, built by the command line."""
    out = tmp_path_factory.mktemp("fmi3")
    assert cmmg(["build", "--fmi", "3", "--out", str(out)]) == 0
    return out


def _fmu3(fmi3_dir: Path, slave: str) -> Path:
    return fmi3_dir / f"{FMI2_NAMES[slave]}3.fmu"


def test_the_bladder_gives_the_fmi2_fmus_last_void_bit_for_bit(fmi3_dir, bladder_fmu, tmp_path):
    """Two days at fixed 10 s steps, each FMU in a fresh interpreter without cmmg_fmu."""
    fmi2 = engine_run("fmpy-steps", bladder_fmu, 10.0, 2 * DAY, cwd=tmp_path)
    fmi3 = engine_run(
        "fmpy3-steps", _fmu3(fmi3_dir, "bladder"), 10.0, 2 * DAY, "fixed", cwd=tmp_path
    )
    assert fmi2["last"]["cycle_count"] == 2
    assert fmi3["last"] == fmi2["last"]
    assert fmi3["early_returns"] == 0
    assert not fmi3["host_modules"]["cmmg_fmu_imported"]


def test_day_steps_with_early_return_see_every_void_at_its_end(fmi3_dir, bladder_fmu, tmp_path):
    """A host stepping a day at a time, early return allowed, stops at each event of the
    cycle: each void is seen at the end of its flow, and the voids are those of 10 s steps,
    bit for bit (the FMU's events do not depend on the host's steps)."""
    fmi2 = engine_run("fmpy-steps", bladder_fmu, 10.0, 2 * DAY, cwd=tmp_path)
    early = engine_run(
        "fmpy3-steps", _fmu3(fmi3_dir, "bladder"), DAY, 2 * DAY, "early", cwd=tmp_path
    )
    assert early["last"] == fmi2["last"]
    assert len(early["seen"]) == 2
    assert early["seen"][-1] == early["last"]["last_void.t_end"]
    # all but the steps ending the days; 14 and 12 are quoted in docs/engines.md, docs/fmi.md
    assert (early["steps"], early["early_returns"]) == (14, 12)
    # without early return the same host sees both voids only at the end of the second day
    # (the first void ends 12.8 s into it)
    late = engine_run(
        "fmpy3-steps", _fmu3(fmi3_dir, "bladder"), DAY, 2 * DAY, "fixed", cwd=tmp_path
    )
    assert late["seen"] == [2 * DAY] and late["early_returns"] == 0
    assert late["last"] == fmi2["last"]


@pytest.fixture
def make_slave3(fmi3_dir):
    """Instantiates the FMI 3.0 bladder (early return allowed or not); frees it after."""
    fmu = _fmu3(fmi3_dir, "bladder")
    md = read_model_description(str(fmu))
    made = []

    def make(early_return: bool = False) -> FMU3Slave:
        slave = FMU3Slave(
            guid=md.guid,
            unzipDirectory=extract(str(fmu)),
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName="bladder",
        )
        slave.instantiate(earlyReturnAllowed=early_return)
        slave.vr = {v.name: v.valueReference for v in md.modelVariables}
        made.append(slave)
        return slave

    yield make
    for slave in made:
        slave.freeInstance()


@pytest.fixture
def slave3(make_slave3) -> FMU3Slave:
    return make_slave3()


def _error(call, *args) -> int:
    with pytest.raises(FMICallException) as caught:
        call(*args)
    return caught.value.status


def test_refusals_are_fmi3_errors_and_the_error_state_holds(slave3):
    """Each refusal is fmi3Error. Then, as the FMI 2.0 shim does, only inquiries, states and
    fmi3Reset are allowed: a doStep is refused until a state is restored or the FMU reset."""
    slave3.enterInitializationMode(startTime=0.0)
    slave3.exitInitializationMode()
    good = slave3.getFMUState()
    vr = slave3.vr
    refusals = [
        (slave3.setFloat64, [vr["alpha"]], [0.0]),
        (slave3.setFloat64, [vr["V_start"]], [float("nan")]),
        (slave3.setFloat64, [9999], [1.0]),  # no such variable
        (slave3.doStep, 500.0, 1.0),  # does not continue from t = 0
        (slave3.doStep, 0.0, -1.0),
        (slave3.setFMUState, slave3.deserializeFMUState(b"not a state")),
    ]
    for call, *args in refusals:
        assert _error(call, *args) == ERROR, call.__name__
        assert slave3.getFloat64([vr["V"]])[0] > 0.0  # an inquiry still answers
        assert _error(slave3.doStep, 0.0, 1.0) == ERROR  # the error state
        slave3.setFMUState(good)  # ends it
    assert slave3.doStep(0.0, 1.0)[3] == 1.0
    assert _error(slave3.doStep, 7.0, 1.0) == ERROR
    slave3.reset()  # ends it too
    slave3.enterInitializationMode(startTime=0.0)
    slave3.exitInitializationMode()
    assert slave3.doStep(0.0, 1.0)[3] == 1.0


def test_another_fmus_instantiation_token_is_refused(fmi3_dir):
    fmu = _fmu3(fmi3_dir, "bladder")
    md = read_model_description(str(fmu))
    slave = FMU3Slave(
        guid="{00000000-0000-0000-0000-000000000000}",
        unzipDirectory=extract(str(fmu)),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="bladder",
    )
    with pytest.raises(Exception, match="nstantiate"):
        slave.instantiate()


def test_state_pointers_it_did_not_make_are_refused_not_dereferenced(slave3):
    """pythonfmu3 takes a state pointer for a Python object: the shim refuses a pointer the
    instance did not make, or freed, instead of letting it crash the host."""
    slave3.enterInitializationMode(startTime=0.0)
    slave3.exitInitializationMode()
    good = slave3.getFMUState()
    assert _error(slave3.setFMUState, ctypes.c_void_p(0x1234560)) == ERROR
    state = slave3.getFMUState()
    freed = ctypes.c_void_p(state.value)
    slave3.freeFMUState(state)
    assert _error(slave3.setFMUState, freed) == ERROR
    slave3.setFMUState(good)  # ends the error state
    assert _error(slave3.serializeFMUState, freed) == ERROR
    slave3.setFMUState(good)
    # a state it made goes on working, serialized and back included
    slave3.doStep(0.0, 10.0)
    state = slave3.getFMUState()
    (v10,) = slave3.getFloat64([slave3.vr["V"]])
    slave3.doStep(10.0, 10.0)
    slave3.setFMUState(slave3.deserializeFMUState(slave3.serializeFMUState(state)))
    assert slave3.getFloat64([slave3.vr["V"]]) == [v10]
    assert slave3.doStep(10.0, 10.0)[3] == 20.0


def test_the_start_time_is_honoured_as_by_the_fmi2_fmu(slave3, bladder_fmu):
    """Started at 100 s, the first doStep is at 100 s, and a day later P and V are those of
    the FMI 2.0 FMU started there, bit for bit."""
    slave3.enterInitializationMode(startTime=100.0)
    slave3.exitInitializationMode()
    fmi2 = _fmi2_started_at(bladder_fmu, 100.0)
    names = ["P", "V", "t_next_event"]
    for k in range(24):
        _, _, _, last = slave3.doStep(100.0 + k * 3600.0, 3600.0)
        fmi2.doStep(100.0 + k * 3600.0, 3600.0)
    assert last == 100.0 + DAY
    fmi2_md = read_model_description(str(bladder_fmu))
    vr2 = {v.name: v.valueReference for v in fmi2_md.modelVariables}
    assert slave3.getFloat64([slave3.vr[n] for n in names]) == fmi2.getReal([vr2[n] for n in names])
    fmi2.terminate()
    fmi2.freeInstance()


def test_an_early_return_ends_at_the_trigger_of_the_inflow_just_set(make_slave3):
    """Q_in doubled before the first doStep: the day step ends at the trigger of the new
    inflow (the cycle has just left filling), about half the sham filling time."""
    slave3 = make_slave3(early_return=True)
    slave3.enterInitializationMode(startTime=0.0)
    slave3.exitInitializationMode()
    (q_in,) = slave3.getFloat64([slave3.vr["Q_in"]])
    (sham_trigger,) = slave3.getFloat64([slave3.vr["t_next_event"]])
    slave3.setFloat64([slave3.vr["Q_in"]], [2.0 * q_in])
    _, _, early, t = slave3.doStep(0.0, DAY)
    assert early and 0.4 * sham_trigger < t < 0.6 * sham_trigger
    assert slave3.getInt32([slave3.vr["phase"]]) == [1]  # contraction: the trigger was hit


def _fmi2_started_at(fmu: Path, start: float) -> FMU2Slave:
    md = read_model_description(str(fmu))
    slave = FMU2Slave(
        guid=md.guid,
        unzipDirectory=extract(str(fmu)),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="fmi2",
    )
    slave.instantiate()
    slave.setupExperiment(startTime=start)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    return slave


@pytest.mark.parametrize("slave", ["linear_urethra", "purr_urethra", "griffiths_urethra"])
def test_urethras_give_the_fmi2_flow_bit_for_bit(fmi3_dir, outlet_fmus, slave):
    fmi2 = outlet_fmus / SLAVES[slave]
    starts = {v.name: v.start for v in read_model_description(str(fmi2)).modelVariables}
    opening = next(k for k in ("P_c", "p_muo", "p_open") if k in starts)
    start = {"P": float(starts[opening]) + 1000.0}  # Pa: a flowing urethra
    runs = [
        simulate_fmu(str(f), stop_time=100.0, output_interval=10.0, start_values=start)
        for f in (fmi2, _fmu3(fmi3_dir, slave))
    ]
    assert runs[0]["Q"][-1] > 0.0
    assert np.array_equal(runs[0]["Q"], runs[1]["Q"])


def test_the_inflow_gives_the_fmi2_inflow_bit_for_bit(fmi3_dir, outlet_fmus):
    runs = [
        simulate_fmu(str(f), stop_time=DAY, output_interval=3600.0)
        for f in (outlet_fmus / SLAVES["diurnal_inflow"], _fmu3(fmi3_dir, "diurnal_inflow"))
    ]
    assert np.ptp(runs[0]["Q_in"]) > 0.0  # it varies over the day
    assert np.array_equal(runs[0]["Q_in"], runs[1]["Q_in"])


@pytest.mark.parametrize("slave", list(SLAVES))
def test_units_ranges_and_structure_are_the_fmi2_fmus(fmi3_dir, outlet_fmus, slave):
    """Every variable has the FMI 2.0 FMU's unit, display unit, range and start value;
    each output its declared dependencies; only the bladder may return early."""
    md2 = read_model_description(str(outlet_fmus / SLAVES[slave]))
    md3 = read_model_description(str(_fmu3(fmi3_dir, slave)))
    assert md3.fmiVersion == "3.0"
    assert md3.modelVariables[0].name == "time"
    fields = ("name", "causality", "variability", "unit", "displayUnit", "min", "max")
    for v2, v3 in zip(md2.modelVariables, md3.modelVariables[1:], strict=True):
        assert [getattr(v3, f) for f in fields] == [getattr(v2, f) for f in fields], v2.name
        assert v3.valueReference == v2.valueReference + 1
        if v2.causality != "output":
            assert v3.start == v2.start, v2.name
    by_vr2 = {v.valueReference: v.name for v in md2.modelVariables}
    by_vr3 = {v.valueReference: v.name for v in md3.modelVariables}
    deps2 = {u.variable.name: sorted(d.name for d in u.dependencies or []) for u in md2.outputs}
    deps3 = {u.variable.name: sorted(d.name for d in u.dependencies or []) for u in md3.outputs}
    assert deps3 == deps2 and by_vr3 and by_vr2
    assert md3.coSimulation.mightReturnEarlyFromDoStep == (slave == "bladder")
    assert md3.coSimulation.canHandleVariableCommunicationStepSize


@pytest.mark.parametrize("slave", list(SLAVES))
def test_fmutool_finds_no_semantic_error(fmi3_dir, slave, tmp_path):
    fmutool = shutil.which("fmutool")
    skip_unless(
        fmutool is not None, "fmutool is not installed (pip install fmu-manipulation-toolbox)"
    )
    proc = subprocess.run(
        [fmutool, "-input", str(_fmu3(fmi3_dir, slave)), "-check"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=300,
        check=False,
    )
    output = proc.stdout + proc.stderr
    assert proc.returncode == 0, output
    assert "This FMU seems to be compliant with FMI-3.0." in output
    assert "No semantic error against the FMI-3 standard." in output


def test_two_fmus_each_run_their_own_pythonfmu3_binary(fmi3_dir, make_slave3):
    """pythonfmu3's binary ships under a soname unique to each build: two of our FMUs in one
    process are two loaded libraries, not one shared by soname."""
    make_slave3()
    fmu = _fmu3(fmi3_dir, "linear_urethra")
    md = read_model_description(str(fmu))
    urethra = FMU3Slave(
        guid=md.guid,
        unzipDirectory=extract(str(fmu)),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="urethra",
    )
    urethra.instantiate()
    wanted = {Path(n).name for f in (_fmu3(fmi3_dir, "bladder"), fmu) for n in _inner(f)}
    # a library whose unzip directory is gone (an earlier simulate_fmu) ends in " (deleted)"
    maps = [line.split(maxsplit=5) for line in Path("/proc/self/maps").open()]
    loaded = {Path(m[5].removesuffix(" (deleted)\n").strip()).name for m in maps if len(m) > 5}
    urethra.freeInstance()
    assert len(wanted) == 2 and wanted <= loaded


def _inner(fmu: Path) -> list[str]:
    with zipfile.ZipFile(fmu) as z:
        return [n for n in z.namelist() if n.startswith("binaries/x86_64-linux/p3")]
