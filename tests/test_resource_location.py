"""fmi2Instantiate with resource locations and resources pythonfmu cannot use: NULL and one
logged line, never a crash of the host (pythonfmu 0.7.0 dereferences the class of a module it
failed to import). Each case runs in its own process, since the failure was a SIGSEGV."""

from __future__ import annotations

import subprocess
import sys

import pytest

INSTANTIATE = """
import os, shutil, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
fmu, where, edit = sys.argv[1:4]
extract(fmu, where)
resources = os.path.join(where, "resources")
if edit == "no slavemodule.txt":
    os.remove(os.path.join(resources, "slavemodule.txt"))
elif edit == "names a missing module":
    open(os.path.join(resources, "slavemodule.txt"), "w").write("not_there\\n")
elif edit == "names a module that raises":
    open(os.path.join(resources, "slavemodule.txt"), "w").write("raises\\n")
    open(os.path.join(resources, "raises.py"), "w").write("raise RuntimeError('boom')\\n")
md = read_model_description(fmu)
slave = FMU2Slave(guid=md.guid, unzipDirectory=where,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="x")
try:
    slave.instantiate()
except Exception:
    print("refused")
else:
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    slave.doStep(0.0, 2.0)
    print("V", slave.getReal([%d])[0])
    slave.terminate()
    slave.freeInstance()
"""


def _instantiate(bladder_fmu, where, edit: str = "") -> subprocess.CompletedProcess:
    from fmpy import read_model_description

    md = read_model_description(str(bladder_fmu))
    vr = next(v.valueReference for v in md.modelVariables if v.name == "V")
    return subprocess.run(
        [sys.executable, "-c", INSTANTIATE % vr, str(bladder_fmu), str(where), edit],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


@pytest.mark.parametrize("directory", ["ü", "a#b", "p%41", "s;c", "sp ace"])
def test_a_percent_encoded_resource_uri_names_its_directory(bladder_fmu, tmp_path, directory):
    """fmpy passes pathlib's as_uri(): UTF-8 and '#', '%', ';', ' ' percent-encoded, which
    pythonfmu does not decode (it only turns %20 into a space)."""
    done = _instantiate(bladder_fmu, tmp_path / directory)
    assert done.returncode == 0, done.stderr
    # one 2 s step of sham filling from V_start: the volume the physics gives in any directory
    baseline = _instantiate(bladder_fmu, tmp_path / "plain")
    assert done.stdout.splitlines()[-1].startswith("V ")
    assert done.stdout.splitlines()[-1] == baseline.stdout.splitlines()[-1]


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        ("no slavemodule.txt", "slavemodule.txt is missing or its first line is not a Python"),
        ("names a missing module", "the slave module not_there named by slavemodule.txt has no"),
        (
            "names a module that raises",
            "the slave module raises (resources/raises.py) does not import: boom",
        ),
    ],
)
def test_broken_resources_give_null_and_a_message(bladder_fmu, tmp_path, edit, message):
    done = _instantiate(bladder_fmu, tmp_path / "fmu", edit)
    assert done.returncode == 0, done.stderr  # was -11: pythonfmu called a NULL class
    assert done.stdout.splitlines()[-1] == "refused"
    assert message in done.stdout  # fmpy prints what the FMU logs


def test_a_path_pythonfmu_would_rewrite_is_refused(bladder_fmu, tmp_path):
    """pythonfmu turns any "%20" of the path it is given into a space: refused, not misread."""
    done = _instantiate(bladder_fmu, tmp_path / "x%20y")
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[-1] == "refused"
    assert 'contains "%20" or "file://", which pythonfmu would rewrite' in done.stdout
