"""The FMU in a host that is not Python: tests/c_host/cmmg_c_host.c, compiled here, dlopens the
FMU's binary and runs the sham cycle; its numbers must be fmpy's (docs/c_host.md)."""

from __future__ import annotations

import shutil
import subprocess
import sysconfig
from pathlib import Path

import pytest
from conftest import Driver
from fmpy import read_model_description
from test_sham_fmu import TARGETS

SOURCE = Path(__file__).parent / "c_host" / "cmmg_c_host.c"
STEP = 600.0  # s
N_STEPS = 288  # two days: the first void ends early on day 2, the second is the steady one


@pytest.fixture(scope="module")
def c_host(tmp_path_factory) -> Path:
    """The C host, compiled with the system compiler."""
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        pytest.skip("no C compiler (cc or gcc) on this machine to build the C test host")
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        pytest.skip(
            "this Python has no shared libpython (built without --enable-shared), which a "
            "non-Python host needs to run the FMU (docs/c_host.md)"
        )
    exe = tmp_path_factory.mktemp("c_host") / "cmmg_c_host"
    command = [compiler, "-std=c99", "-Wall", "-Wextra", "-Werror", "-O2"]
    subprocess.run([*command, "-o", str(exe), str(SOURCE), "-ldl"], check=True)
    return exe


def _host_arguments(fmu: Path) -> list[str]:
    """modelIdentifier, GUID and the variables to print, with value references from the XML."""
    md = read_model_description(str(fmu))
    wanted = [v for v in md.modelVariables if v.name.startswith("last_void.")]
    wanted += [v for v in md.modelVariables if v.name == "cycle_count"]
    kinds = {"Real": "r", "Integer": "i"}
    args = [f"{kinds[v.type]}:{v.valueReference}:{v.name}" for v in wanted]
    return [md.coSimulation.modelIdentifier, md.guid, repr(STEP), str(N_STEPS), *args]


def _run(c_host: Path, unzipped: str, fmu: Path, env: dict[str, str]):
    return subprocess.run(
        [str(c_host), unzipped, *_host_arguments(fmu)],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
        check=False,
    )


@pytest.fixture(scope="module")
def c_metrics(c_host, unzipped, bladder_fmu) -> dict[str, float]:
    """What the C host prints, run with an empty environment: nothing set by the user."""
    done = _run(c_host, unzipped, bladder_fmu, env={})
    assert done.returncode == 0, done.stdout + done.stderr
    lines = done.stdout.splitlines()
    assert lines[-1] == "status=ok", done.stdout
    return {key: float(value) for key, value in (line.split("=") for line in lines[:-1])}


@pytest.fixture(scope="module")
def fmpy_metrics(bladder_fmu, unzipped) -> dict[str, float]:
    """The same steps through fmpy in this process."""
    d = Driver(bladder_fmu, unzipped, "fmpy_reference").start()
    for _ in range(N_STEPS):
        d.step(STEP)
    metrics = {f"last_void.{k}": v for k, v in d.last_void().items()}
    metrics["cycle_count"] = float(d.get("cycle_count"))
    d.close()
    return metrics


def test_c_host_prints_what_fmpy_gives(c_metrics, fmpy_metrics):
    assert set(c_metrics) == set(fmpy_metrics)
    assert c_metrics["cycle_count"] == fmpy_metrics["cycle_count"] == 2
    for name, value in fmpy_metrics.items():
        # the same Python code on the same inputs: equal up to the printed 17 digits
        assert c_metrics[name] == pytest.approx(value, rel=1e-12, abs=0.0), name


@pytest.mark.parametrize("metric", TARGETS)
def test_c_host_sham_void_matches_table2_within_sd(c_metrics, metric):
    mean, sd = TARGETS[metric]
    assert abs(c_metrics[f"last_void.{metric}"] - mean) <= sd, c_metrics


def test_wrong_pythonhome_is_an_error_not_an_abort(c_host, unzipped, bladder_fmu, tmp_path):
    """CPython aborts the process without its standard library; the FMU refuses first."""
    done = _run(c_host, unzipped, bladder_fmu, env={"PYTHONHOME": str(tmp_path)})
    assert done.returncode == 3, done.stdout + done.stderr  # fmi2Instantiate returned NULL
    assert f"fmu-log Error logStatusError: fmi2Instantiate: PYTHONHOME={tmp_path}" in done.stderr
    assert "has no Python" in done.stderr


def test_instances_freed_after_python_is_finalized_do_not_crash_the_host(
    c_host, unzipped, bladder_fmu
):
    """A host that embeds Python may free its FMUs after Py_FinalizeEx (OMSimulator does, from
    a C++ static destructor): pythonfmu would take the GIL of an interpreter that is gone, a
    segmentation fault at exit. The shim refuses the doStep with fmi2Error and a message,
    leaks the instance in fmi2FreeInstance (called here from atexit) and the host exits 0."""
    md = read_model_description(str(bladder_fmu))
    args = [md.coSimulation.modelIdentifier, md.guid, repr(STEP), "3"]
    done = subprocess.run(
        [str(c_host), "--free-after-finalize", unzipped, *args],
        capture_output=True,
        text=True,
        env={},
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.splitlines() == ["after_finalize_doStep=3", "status=ok"]  # fmi2Error
    gone = "the Python interpreter this FMU runs in has been finalized"
    assert f"fmu-log Error logStatusError: fmi2DoStep refused: {gone}" in done.stderr
    assert f"fmu-log Warning logStatusWarning: fmi2FreeInstance refused: {gone}" in done.stderr
