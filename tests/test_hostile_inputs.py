"""Issue 13: hostile or careless input never gives a silent wrong number, a hang or a
traceback. Parameter values, scenario numbers, checkpoints and FMU states are checked before
they are used, by one checker that the FMU applies too (issue 15, item 2)."""

from __future__ import annotations

import base64
import json
import math
from pathlib import Path

import pytest
from fmpy.fmi1 import FMICallException
from scenario_files import scenario_text, write_scenario

from cmmg_fmu import scenario
from cmmg_fmu.fmu import bladder_slave
from cmmg_fmu.fmu.guarded import seal, unseal
from cmmg_fmu.gr import master
from cmmg_fmu.parameters import ParameterFileError, checks, load_file
from cmmg_fmu.physics import dopri
from cmmg_fmu.results.report import target_table

ROOT = Path(__file__).resolve().parents[1]
FMI_ERROR = 3


# ---------------------------------------------------------------------- one checker
def test_the_scenario_check_is_the_fmus_own_code():
    assert bladder_slave.check_parameters is checks.check_parameters
    assert bladder_slave.ParameterError is checks.ParameterError


@pytest.mark.parametrize(
    ("line", "reason"),
    [
        ("R_0 = 0.0", "R_0 = 0.0 m is outside its range"),
        ("lambda_Rc_LP_min = 3.0", "the LP recruitment distribution needs"),
        ("k_act = 1e308", "k_act = 1e+308 Pa is outside its range"),
        ("alpha = true", "alpha = True must be a finite number"),
        ("membrane_folding = 3.5", "membrane_folding = 3.5 must be true or false"),
        ("V_start = 1e308", "V_start = 1e+308 m3 is outside its range"),
    ],
)
def test_parameters_table_gets_the_fmus_check(tmp_path, line, reason):
    path = write_scenario(tmp_path / "s.toml", extra=f"[parameters]\n{line}\n")
    with pytest.raises(scenario.ScenarioError) as err:
        scenario.load(path)
    message = str(err.value)
    assert str(path) in message and reason in message and "\n" not in message


@pytest.mark.parametrize(
    ("values", "reason"),
    [
        ("alpha = true", "must be a finite number"),
        ("membrane_folding = 3.5", "must be true or false"),
        ("k_act = 1e308", "outside its range"),
        ('R_0 = "3 mm"', "must be a finite number"),
    ],
)
def test_parameter_files_are_typed_and_bounded(tmp_path, values, reason):
    path = tmp_path / "p.toml"
    path.write_text(f'name = "p"\nbase = "sham"\n[values]\n{values}\n')
    with pytest.raises(ParameterFileError, match=reason):
        load_file(path)


def test_parameter_files_that_are_no_files(tmp_path):
    (tmp_path / "d.toml").mkdir()
    (tmp_path / "b.toml").write_bytes(b"\xff\xfe\x00binary")
    (tmp_path / "self.toml").write_text('base = "self.toml"\n')
    for name, reason in (
        ("d.toml", "is a directory"),
        ("b.toml", "not UTF-8"),
        ("self.toml", "comes back to itself"),
    ):
        path = write_scenario(tmp_path / f"s-{name}", pset=name)
        with pytest.raises(scenario.ScenarioError, match=reason):
            scenario.load(path)


def test_parameter_file_base_is_relative_to_the_file_and_a_bom_is_read(tmp_path, monkeypatch):
    sub = tmp_path / "sets"
    sub.mkdir()
    (sub / "base.toml").write_bytes('\ufeffbase = "sham"\n[values]\nk_act = 6000.0\n'.encode())
    (sub / "top.toml").write_text('base = "base.toml"\n[values]\nk_nc = 1200.0\n')
    monkeypatch.chdir(tmp_path)  # not the files' folder
    pset = load_file(sub / "top.toml")
    assert (pset.value("k_act"), pset.value("k_nc")) == (6000.0, 1200.0)


def test_zero_inflow_says_no_void_can_come(tmp_path):
    path = write_scenario(tmp_path / "s.toml", extra="[parameters]\nQ_in = 0.0\n")
    with pytest.raises(scenario.ScenarioError, match="can produce no void"):
        scenario.load(path)


@pytest.mark.parametrize(
    ("table", "line"),
    [
        ("protocol", "days = 1e308"),
        ("output", "leaky_step_hours = 1e-300"),
        ("growth", "time_unit_days = 1e-300"),
        ("obstruction", "alpha = 1e308"),
    ],
)
def test_numbers_that_would_hang_a_run_are_refused(tmp_path, table, line):
    text = scenario_text("short", sham_days=1.0, days=2.0)
    key = line.split(" =")[0]
    text = "\n".join(
        ln
        for ln in text.splitlines()
        if not (ln.startswith(f"{key} =") and table in ("protocol", "obstruction", "growth"))
    )
    text = text.replace(f"[{table}]\n", f"[{table}]\n{line}\n")
    path = tmp_path / "s.toml"
    path.write_text(text)
    with pytest.raises(scenario.ScenarioError, match=f"{table}.{key}"):
        scenario.load(path)


def test_fmu_refuses_a_start_volume_it_cannot_run(make_driver):
    d = make_driver()
    try:
        with pytest.raises(FMICallException) as err:
            d.start(V_start=1e308)
        assert err.value.status == FMI_ERROR
        assert any("V_start" in m for _, m in d.messages), d.messages
    finally:
        d.slave.freeInstance()


# ---------------------------------------------------------------------- no hangs
def test_dopri_stops_on_a_nan_instead_of_looping():
    sol = dopri.solve(lambda t, y: [math.nan], (0.0, 1.0), [1.0], rtol=1e-6, atol=1e-9)
    assert sol.status == -1
    sol = dopri.solve(lambda t, y: [-y[0]], (0.0, 1.0), [math.nan], rtol=1e-6, atol=1e-9)
    assert sol.status == -1 and "not finite" in sol.message


# ---------------------------------------------------------------------- reports
def test_a_run_that_ended_before_day_28_has_no_four_week_row():
    rows = [
        {"tau_days": d, "phase": "void", "void_volume_ml": 0.8, "mass_g": 0.1, "R_F_mm": 6.0}
        for d in (-1.0, 0.5, 5.0, 10.0)
    ]
    table = target_table(rows, obstructed=True)
    assert all(r["this_run"] is None for r in table if r["when"] == "4 weeks")
    assert any(r["this_run"] is not None for r in table if r["when"] == "tau = 0")


# ---------------------------------------------------------------------- checkpoints
@pytest.fixture(scope="module")
def checkpointed(bladder_fmu, tmp_path_factory):
    """A short run's scenario and its checkpoint file (written at day 2)."""
    where = tmp_path_factory.mktemp("ckpt")
    sc = scenario.load(write_scenario(where / "s.toml", days=2.5))
    ckpt = where / "run.partial" / "checkpoint.json"
    ckpt.parent.mkdir()
    master.run(sc, bladder_fmu, checkpoint=ckpt)
    return sc, ckpt


def _resume_with(bladder_fmu, checkpointed, tmp_path, edit):
    sc, ckpt = checkpointed
    target = tmp_path / "run.partial" / "checkpoint.json"
    target.parent.mkdir()
    target.write_text(edit(ckpt.read_text()))
    for kind in ("rows", "traces"):
        master.log_path(target, kind).write_bytes(master.log_path(ckpt, kind).read_bytes())
    return lambda: master.run(sc, bladder_fmu, checkpoint=target, resume=True)


def test_a_tampered_checkpoint_is_refused(bladder_fmu, checkpointed, tmp_path):
    def tamper(text):
        data = json.loads(text)
        data["gr_state"][10] *= 1.5  # m_smc
        return json.dumps(data)

    run = _resume_with(bladder_fmu, checkpointed, tmp_path, tamper)
    with pytest.raises(master.CheckpointError, match="checksum does not match"):
        run()


def test_a_corrupt_checkpoint_names_the_file_and_the_way_out(bladder_fmu, checkpointed, tmp_path):
    run = _resume_with(bladder_fmu, checkpointed, tmp_path, lambda text: text[: len(text) // 2])
    with pytest.raises(master.CheckpointError) as err:
        run()
    message = str(err.value)
    assert "checkpoint.json" in message and "without --resume" in message


def test_a_nan_in_a_checkpoint_with_a_good_checksum_is_refused(bladder_fmu, checkpointed, tmp_path):
    def poison(text):
        data = json.loads(text)
        data["gr_state"][0] = math.nan
        data["checksum"] = master.checkpoint_checksum(data)
        return json.dumps(data)

    run = _resume_with(bladder_fmu, checkpointed, tmp_path, poison)
    with pytest.raises(master.CheckpointError, match="gr_state"):
        run()


def test_a_checkpoint_whose_fmu_state_has_a_negative_volume_is_refused(
    bladder_fmu, checkpointed, tmp_path
):
    def negative_volume(text):
        data = json.loads(text)
        state = json.loads(unseal(base64.b64decode(data["fmu_state"])))
        state["cycle"]["V0"] = -1e-6
        data["fmu_state"] = base64.b64encode(seal(json.dumps(state).encode())).decode()
        data["checksum"] = master.checkpoint_checksum(data)
        return json.dumps(data)

    run = _resume_with(bladder_fmu, checkpointed, tmp_path, negative_volume)
    with pytest.raises(master.CheckpointError, match="refused its saved state"):
        run()


# ---------------------------------------------------------------------- FMU states
def _serialized(d) -> dict:
    state = d.slave.getFMUstate()
    data = json.loads(unseal(bytes(d.slave.serializeFMUstate(state))))
    d.slave.freeFMUstate(state)
    return data


def _set_state_bytes(d, data: bytes) -> None:
    state = d.slave.deSerializeFMUstate(data)
    try:
        d.slave.setFMUstate(state)
    finally:
        d.slave.freeFMUstate(state)


@pytest.mark.parametrize(
    "corrupt",
    [
        lambda s: s["cycle"].update(V0=-1e-6),
        lambda s: s["cycle"].update(phase=7),
        lambda s: s["values"].update(R_0=-1.0),
        lambda s: s["values"].pop("k_act"),
        lambda s: s.update(initialized="yes"),
    ],
)
def test_set_fmu_state_validates_what_it_restores(make_driver, corrupt):
    d = make_driver().start()
    try:
        d.step(3600.0)
        data = _serialized(d)
        corrupt(data)
        with pytest.raises(FMICallException) as err:
            _set_state_bytes(d, seal(json.dumps(data).encode()))
        assert err.value.status == FMI_ERROR
        d.slave.reset()  # the instance is usable again
        d.start()
        d.step(100.0)
    finally:
        d.close()


def test_a_deeply_nested_state_is_an_error_not_fatal(make_driver):
    d = make_driver().start()
    try:
        with pytest.raises(FMICallException) as err:
            _set_state_bytes(d, seal(b"[" * 100_000 + b"]" * 100_000))
        assert err.value.status == FMI_ERROR
        d.slave.reset()
        d.start()
        d.step(100.0)
    finally:
        d.close()
