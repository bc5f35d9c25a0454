"""Input files are read only if they are regular files of bounded size, and parsed without a
traceback: a FIFO blocked the program at 0 % CPU, /dev/zero read until MemoryError, a deeply
nested TOML ended in RecursionError."""

from __future__ import annotations

import os
import threading

import pytest

from cmmg_fmu import scenario
from cmmg_fmu.cosim.inflow import InflowError, read_csv
from cmmg_fmu.parameters import ParameterFileError, input_files, load_file
from cmmg_fmu.parameters.lab_data import DataError
from cmmg_fmu.parameters.lab_data import load as load_data


def _fifo(tmp_path):
    path = tmp_path / "fifo.toml"
    os.mkfifo(path)
    return path


def _in_time(call):
    """``call()``'s exception, which must come within 10 s (a blocked read never returns)."""
    caught: list[BaseException] = []

    def target():
        try:
            call()
        except BaseException as err:  # noqa: BLE001 - handed to the test thread
            caught.append(err)

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(10.0)
    assert not thread.is_alive(), "the read blocked"
    assert caught, "the special file was accepted"
    return caught[0]


@pytest.mark.parametrize(
    "load, error, what",
    [
        (scenario.load, scenario.ScenarioError, "scenario file"),
        (load_file, ParameterFileError, "parameter file"),
        (load_data, DataError, "data file"),
        (read_csv, InflowError, "CSV inflow series"),
    ],
    ids=["scenario", "parameters", "lab data", "csv inflow"],
)
@pytest.mark.parametrize("special", ["fifo", "/dev/zero", "/dev/null"])
def test_a_special_file_is_refused_by_name(tmp_path, load, error, what, special):
    path = _fifo(tmp_path) if special == "fifo" else special
    err = _in_time(lambda: load(path))
    assert isinstance(err, error), repr(err)
    message = str(err)
    kind = "a FIFO (named pipe)" if special == "fifo" else "a character device"
    assert message == f"{path}: is {kind}, not a regular file; a {what} must be a file"


def test_a_file_over_the_limit_is_refused(tmp_path):
    path = tmp_path / "big.toml"
    path.write_bytes(b"# " + b"x" * input_files.TOML_LIMIT + b"\n")
    with pytest.raises(scenario.ScenarioError) as err:
        scenario.load(path)
    assert str(err.value) == (
        f"{path}: is larger than {input_files.TOML_LIMIT:,} bytes, more than an input file of "
        "this kind; a scenario file must be a file"
    )


def test_a_deeply_nested_toml_is_an_error_not_a_recursion_error(tmp_path):
    path = tmp_path / "deep.toml"
    path.write_text("a = " + "[" * 100_000 + "]" * 100_000 + "\n")
    with pytest.raises(scenario.ScenarioError) as err:
        scenario.load(path)
    assert str(err.value) == f"{path}: not a scenario file: nested too deep for the TOML parser"


def test_a_regular_file_is_read_whole(tmp_path):
    path = tmp_path / "f"
    path.write_bytes(b"x" * 1000)
    assert input_files.read_bytes(path, 1000) == b"x" * 1000
    with pytest.raises(input_files.InputFileError):
        input_files.read_bytes(path, 999)


@pytest.mark.parametrize(
    "data, message",
    [
        ("bladder_mass = 110.0", "data.bladder_mass = 110.0 must be a mass in kg"),  # mg
        ("bladder_mass = -1e-4", "data.bladder_mass = -0.0001 must be a mass in kg"),
        ('bladder_mass = "0.1"', "data.bladder_mass = '0.1' must be a mass in kg"),
        ("targets.P_max_Pa = { mean = 3000.0 }", "must be a table with a label"),
        ('targets.P_max_Pa = { label = "P", mean = 3000.0, low = 4000.0 }', "low <= mean"),
        ('targets.P_max_Pa = { label = "P", mean = nan }', "low <= mean <= high"),
        ("mass = 1.0", "unknown key data.mass"),
    ],
)
def test_a_parameter_files_data_is_checked_at_load(tmp_path, data, message):
    """[data] was used only after the run (a mass typed in mg was reported as 110,000 g with
    rc 0; a target without a label failed with KeyError after the whole run)."""
    path = tmp_path / "p.toml"
    path.write_text(f'name = "p"\nbase = "sham"\n[data]\n{data}\n')
    with pytest.raises(ParameterFileError) as err:
        load_file(path)
    assert message in str(err.value) and str(path) in str(err.value)


def test_the_shipped_parameter_files_data_passes():
    from cmmg_fmu.parameters import get

    for name in ("human_adult_female", "human_adult_male"):
        assert get(name).meta["bladder_mass"] > 0.0


@pytest.mark.parametrize(
    "steps, message",
    [
        ("[[10.0, 2.0e7, 3.0e10]]", "obstruction.steps[0] (day 10): P_c = 20000000.0 Pa"),
        ("[[5.0, 3000.0, 3.0e10], [10.0, 4000.0, 1e17]]", "obstruction.steps[1] (day 10): alpha"),
    ],
)
def test_obstruction_steps_are_checked_at_load(tmp_path, steps, message):
    """They were checked by the FMU only when the run reached them, days into it."""
    from scenario_files import scenario_text

    tables = f"[obstruction]\nP_c = 3000.0\nalpha = 3.0e10\nsteps = {steps}\n"
    path = tmp_path / "s.toml"
    path.write_text(scenario_text("s", sham_days=1.0, days=20.0, obstructed=False, tables=tables))
    with pytest.raises(scenario.ScenarioError) as err:
        scenario.load(path)
    assert message in str(err.value) and "outside its range" in str(err.value)
