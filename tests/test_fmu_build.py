"""Smoke test of fmu_build on a throw-away slave written at test time (not the bladder)."""

from __future__ import annotations

import shutil
from ctypes import byref
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.logging import addLoggerProxy
from fmpy.validation import validate_fmu

from fmu_build import BuildError, ModelDescriptionError, build_fmu, rewrite_model_description

# Registers the interface table (the build cross-checks against it) and refuses values below
# their minimum the way the real slave must: log at error status, keep the old value.
SLAVE = """
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status
from cmmg_fmu.fmu.interface import VARIABLES


class SmokeSlave(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.values = {}
        for v in VARIABLES:
            self.values[v.name] = {"Boolean": False, "Integer": 0}.get(v.type, 1e-6)
            setter = None if v.causality == "output" else (lambda x, v=v: self._set(v, x))
            kind = {"Real": Real, "Integer": Integer, "Boolean": Boolean}[v.type]
            self.register_variable(
                kind(v.name, causality=getattr(Fmi2Causality, v.causality),
                     variability=getattr(Fmi2Variability, v.variability),
                     getter=lambda n=v.name: self.values[n], setter=setter),
                nested=False,
            )

    def _set(self, v, x):
        if v.min is not None and x < v.min:
            self.log(f"refused: {v.name} = {x} < {v.min}", Fmi2Status.error)
        else:
            self.values[v.name] = x

    def do_step(self, current_time, step_size):
        self.values["V"] += self.values["Q_in"] * step_size
        return True

    def _get_fmu_state(self):
        return dict(self.values)

    def _set_fmu_state(self, state):
        self.values = dict(state)
"""


@pytest.fixture(scope="module")
def smoke_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if not (shutil.which("cc") or shutil.which("gcc")):
        pytest.skip("no C compiler")
    work = tmp_path_factory.mktemp("smoke")
    script = work / "smoke_slave.py"
    script.write_text(SLAVE)
    return build_fmu(work / "out", str(script))


def test_fmu_validates_and_ships_the_shim(smoke_fmu: Path) -> None:
    assert validate_fmu(str(smoke_fmu)) == []
    md = read_model_description(str(smoke_fmu))
    assert md.coSimulation.needsExecutionTool is False
    unzipped = Path(extract(str(smoke_fmu)))
    assert (unzipped / "resources" / "cmmg_smoke_slave.py").is_file()
    assert (unzipped / "binaries" / "linux64" / "SmokeSlave_pythonfmu.so").is_file()
    assert not (unzipped / "binaries" / "win64").exists()


def test_refused_input_is_fmi2error_until_reset(smoke_fmu: Path) -> None:
    md = read_model_description(str(smoke_fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    messages: list[tuple[int, str]] = []
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(
        lambda env, name, status, category, message: messages.append((status, message.decode()))
    )
    addLoggerProxy(byref(callbacks))
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=extract(str(smoke_fmu)),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="smoke",
    )
    fmu.instantiate(callbacks=callbacks, loggingOn=False)
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        with pytest.raises(FMICallException) as refused:
            fmu.setReal([vr["Q_in"]], [-1.0])
        assert refused.value.status == 3
        assert (3, "refused: Q_in = -1.0 < 0.0") in messages
        with pytest.raises(FMICallException):
            fmu.doStep(0.0, 1.0)  # error state: refused
        assert fmu.getReal([vr["Q_in"]]) == [1e-6]  # inquiries still work
        fmu.reset()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.doStep(0.0, 1.0)
    finally:
        fmu.freeInstance()


def test_missing_compiler_is_an_error(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("CC", "no-such-compiler")
    with pytest.raises(BuildError, match="no C compiler"):
        build_fmu(tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_slave_disagreeing_with_the_table_is_rejected() -> None:
    xml = (
        '<fmiModelDescription fmiVersion="2.0" modelName="X" guid="g"><ModelVariables>'
        '<ScalarVariable name="Q_in" valueReference="0" causality="output"><Real/>'
        "</ScalarVariable></ModelVariables></fmiModelDescription>"
    )
    with pytest.raises(ModelDescriptionError, match="Q_in: slave causality output"):
        rewrite_model_description(xml)
