"""Every SSP reader we can run reads the package `cmmg export-ssp` writes by default, without
a stop time given (decision 60): the SSP 1.0 schema, pyssp-standard, fmpy and libcosim."""

from __future__ import annotations

import importlib.util
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import fmpy
import pytest
import xmlschema
from fmpy import read_model_description
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import read_ssd
from fresh_interpreter import engine_run, skip_unless

from cmmg_fmu.cli import main as cmmg
from cmmg_fmu.cosim.ssp import OSP, SSC, SSD, fmpy_parameter_set

#: the SSP 1.0 XSDs as fmpy ships them
SCHEMA = Path(fmpy.__file__).parent / "ssp" / "schema"
STEP = 0.01  # s, the default step of export-ssp (decision 60)
NS = 1_000_000_000


@pytest.fixture(scope="module")
def package(outlet_fmus, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ssp") / "system.ssp"
    args = ["export-ssp", "--out", str(out), "--bladder", str(outlet_fmus / "CMMGBladder.fmu")]
    args += ["--urethra", str(outlet_fmus / "LinearUrethra.fmu")]
    assert cmmg(args) == 0
    return out


def _ssd(package: Path) -> ET.Element:
    with zipfile.ZipFile(package) as z:
        return ET.fromstring(z.read("SystemStructure.ssd"))


def test_the_default_experiment_is_the_bladders_with_the_coupling_step(package, outlet_fmus):
    bladder = read_model_description(str(outlet_fmus / "CMMGBladder.fmu")).defaultExperiment
    experiment = _ssd(package).find(f"{{{SSD}}}DefaultExperiment")
    assert float(experiment.get("startTime")) == float(bladder.startTime) == 0.0
    assert float(experiment.get("stopTime")) == float(bladder.stopTime) == 180000.0
    path = f"{{{SSD}}}Annotations/{{{SSC}}}Annotation/{{{OSP}}}Algorithm"
    path += f"/{{{OSP}}}FixedStepAlgorithm"
    (fixed,) = experiment.findall(path)
    assert float(fixed.get("baseStepSize")) == STEP


def test_every_file_is_valid_against_the_ssp_1_0_schema(package):
    schemas = {
        ".ssd": xmlschema.XMLSchema10(str(SCHEMA / "SystemStructureDescription.xsd")),
        ".ssv": xmlschema.XMLSchema10(str(SCHEMA / "SystemStructureParameterValues.xsd")),
    }
    checked = []
    with zipfile.ZipFile(package) as z:
        for name in z.namelist():
            if Path(name).suffix in schemas:
                schemas[Path(name).suffix].validate(z.read(name).decode())
                checked.append(name)
    assert sorted(checked) == [
        "SystemStructure.ssd",
        "resources/bladder.ssv",
        "resources/urethra.ssv",
    ]


def test_pyssp_standard_reads_it_and_finds_it_compliant(package):
    from pyssp_standard.ssp import SSP

    with SSP(package, mode="r") as ssp:
        ssd = ssp.system_structure
        ssd.__check_compliance__()  # its own copy of the SSP 1.0 XSDs
        assert (ssd.default_experiment.start_time, ssd.default_experiment.stop_time) == (
            0.0,
            180000.0,
        )
        assert sorted(c.name for c in ssd.system.elements) == ["bladder", "urethra"]
        for ssv in ssp.ssv:
            ssv.__check_compliance__()


def test_fmpy_reads_and_runs_it_at_its_step(package):
    """fmpy reads no DefaultExperiment (docs/ssp.md), so the test hands it the package's
    start and step; the coupled run of a void through fmpy is in test_ssp_export."""
    experiment = _ssd(package).find(f"{{{SSD}}}DefaultExperiment")
    assert read_ssd(str(package)).system.name == "BladderUrethra"  # validates as it reads
    n = 100
    result = simulate_ssp(
        str(package),
        start_time=float(experiment.get("startTime")),
        stop_time=n * STEP,
        step_size=STEP,
        parameter_set=fmpy_parameter_set(package),
    )
    # one row per step, labelled with the step's start (docs/ssp.md)
    assert result["time"].tolist() == pytest.approx([k * STEP for k in range(n)], abs=1e-12)
    assert result["bladder.P"].tolist() == result["urethra.P"].tolist()


def test_libcosim_steps_at_the_packages_step(package, tmp_path):
    skip_unless(
        importlib.util.find_spec("libcosimpy") is not None,
        "libcosimpy is not installed (pip install libcosimpy)",
    )
    run = engine_run("libcosim-ssp-own-step", package, 250, cwd=tmp_path)
    assert run["current_time_ns"] == 250 * round(STEP * NS)
    assert not run["host_modules"]["cmmg_fmu_imported"]
