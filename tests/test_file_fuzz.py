"""Issue 13: a property test (hypothesis) over scenario, parameter and checkpoint files:
typed values, extreme numbers and corruptions. Every example is either refused with the
module's own error (a one-line message, no traceback) or accepted with values the FMU's own
check passes: no silent acceptance. CI runs a bounded number of examples; set
CMMG_HYPOTHESIS_EXAMPLES for more (issue 13 asks for 1000)."""

from __future__ import annotations

import base64
import copy
import json
import math
import os
import tomllib
from pathlib import Path

import pytest
from fmpy.fmi1 import FMICallException
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cmmg_fmu import scenario
from cmmg_fmu.cosim.inprocess import InProcessHost
from cmmg_fmu.fmu import bladder_slave
from cmmg_fmu.fmu.guarded import seal, unseal
from cmmg_fmu.gr import master
from cmmg_fmu.parameters import ParameterFileError, checks, get, load_file

EXAMPLES = int(os.environ.get("CMMG_HYPOTHESIS_EXAMPLES", "30"))
ROOT = Path(__file__).resolve().parents[1]
SHAM = get("sham").values()
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)

extreme = st.sampled_from(
    [0.0, -0.0, -1.0, 1e-300, 5e-324, 1e308, -1e308, math.inf, -math.inf, math.nan, 2**63, -(2**63)]
)
values = st.one_of(
    extreme,
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**20), 10**20),
    st.booleans(),
    st.text(max_size=8),
    st.lists(st.floats(), max_size=3),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)

BASE = tomllib.loads((ROOT / "scenarios" / "boo_gf1.toml").read_text())
SCENARIO_KEYS = [(t, k) for t, keys in scenario.SCHEMA.items() for k in keys] + [
    ("parameters", k) for k in SHAM
]


def one_line(err: BaseException) -> str:
    message = str(err)
    assert message and "\n" not in message and "Traceback" not in message, message
    return message


def accepted_scenario_is_sane(sc: scenario.Scenario) -> None:
    checks.check_parameters(get(sc.parameters).values() | sc.overrides)
    for x in (sc.sham_days, sc.days, sc.leaky_step_hours, sc.time_unit_days):
        assert math.isfinite(x) and x >= 0.0
    assert 0.0 < sc.days <= scenario.file.MAX_DAYS
    assert sc.leaky_step_hours >= 0.01 and sc.time_unit_days >= 1e-3
    if sc.obstruction is not None:
        for k, x in sc.obstruction.items():
            checks.check_value(k, x)


@FUZZ
@given(changes=st.lists(st.tuples(st.sampled_from(SCENARIO_KEYS), values), min_size=1, max_size=4))
def test_scenario_values(changes):
    data = copy.deepcopy(BASE)
    for (table, key), value in changes:
        section = data if table == "" else data.setdefault(table, {})
        section[key] = value
    try:
        sc = scenario.from_dict(data, "fuzz.toml")
    except scenario.ScenarioError as err:
        assert "fuzz.toml" in one_line(err)
        return
    accepted_scenario_is_sane(sc)


def _corrupt(data: bytes, edits: list[tuple[int, int, int]]) -> bytes:
    """Byte edits: (kind, position, byte): 0 replace, 1 insert, 2 delete, 3 truncate."""
    out = bytearray(data)
    for kind, pos, byte in edits:
        if not out:
            break
        pos %= len(out)
        if kind == 0:
            out[pos] = byte
        elif kind == 1:
            out.insert(pos, byte)
        elif kind == 2:
            del out[pos]
        else:
            del out[pos:]
    return bytes(out)


edits = st.lists(
    st.tuples(st.integers(0, 3), st.integers(0, 10**6), st.integers(0, 255)), min_size=1, max_size=6
)


@FUZZ
@given(corruption=edits)
def test_corrupted_scenario_files(tmp_path_factory, corruption):
    path = tmp_path_factory.mktemp("sc") / "s.toml"
    path.write_bytes(_corrupt((ROOT / "scenarios" / "boo_gf1.toml").read_bytes(), corruption))
    try:
        sc = scenario.load(path)
    except scenario.ScenarioError as err:
        assert str(path) in one_line(err)
        return
    accepted_scenario_is_sane(sc)


PARAMETER_FILE = 'name = "fuzz"\nbase = "sham"\n[values]\nk_act = 5800.0\nR_0 = 0.003\n'


@FUZZ
@given(
    assignments=st.lists(st.tuples(st.sampled_from(sorted(SHAM)), values), min_size=1, max_size=4),
    corruption=st.one_of(st.none(), edits),
)
def test_parameter_files(tmp_path_factory, assignments, corruption):
    data = tomllib.loads(PARAMETER_FILE)
    for key, value in assignments:
        data["values"][key] = value
    lines = ['name = "fuzz"', 'base = "sham"', "[values]"]
    for key, value in data["values"].items():
        lines.append(f"{key} = {_toml(value)}")
    text = ("\n".join(lines) + "\n").encode()
    if corruption is not None:
        text = _corrupt(text, corruption)
    path = tmp_path_factory.mktemp("p") / "p.toml"
    path.write_bytes(text)
    try:
        pset = load_file(path)
    except ParameterFileError as err:
        assert str(path) in one_line(err)
        return
    checks.check_parameters(pset.values())  # accepted: the FMU's own check passes


def _toml(value) -> str:
    """A TOML literal for the generated value (nan and inf included, as TOML has them)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml(x) for x in value) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {_toml(v)}" for k, v in value.items()) + "}"


# ---------------------------------------------------------------------- checkpoints
@pytest.fixture(scope="module")
def checkpoint(bladder_fmu, tmp_path_factory):
    """A real checkpoint of a short obstructed run, its scenario and its rows file."""
    from scenario_files import write_scenario

    where = tmp_path_factory.mktemp("fuzz-ckpt")
    sc = scenario.load(write_scenario(where / "s.toml", days=2.5))
    path = where / "run.partial" / "checkpoint.json"
    path.parent.mkdir()
    master.run(sc, bladder_fmu, checkpoint=path)
    logs = {kind: master.log_path(path, kind).read_bytes() for kind in ("rows", "traces")}
    return sc, path.read_bytes(), logs


def _logged(logs: dict) -> dict:
    """The rows and traces of a checkpoint's append-only files, as read_checkpoint adds them."""
    return {kind: [json.loads(line) for line in text.splitlines()] for kind, text in logs.items()}


def _paths(obj, prefix=()):
    """Every (path, leaf) of a JSON document, lists and dicts alike."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(obj, list) and obj and len(obj) < 50:
        for i, v in enumerate(obj):
            yield from _paths(v, (*prefix, i))
    else:
        yield prefix, obj


def _set(doc, path, value):
    for p in path[:-1]:
        doc = doc[p]
    doc[path[-1]] = value


@FUZZ
@given(corruption=edits)
def test_corrupted_checkpoint_bytes(checkpoint, tmp_path_factory, corruption):
    sc, good, rows = checkpoint
    path = tmp_path_factory.mktemp("c") / "run.partial"
    path.mkdir()
    path = path / "checkpoint.json"
    bad = _corrupt(good, corruption)
    path.write_bytes(bad)
    for kind, text in rows.items():
        master.log_path(path, kind).write_bytes(text)
    try:
        data = master.read_checkpoint(path)
    except master.CheckpointError as err:
        assert "checkpoint.json" in one_line(err)
        return
    # accepted only if its content is the checkpoint's
    assert data == json.loads(good) | _logged(rows)


@FUZZ
@given(pick=st.integers(0, 10**6), value=values, fmu=st.booleans())
def test_checkpoint_values_with_a_good_checksum(checkpoint, pick, value, fmu):
    """A writer that was not sane (a checksum over bad values): every value is checked, the
    FMU state's by the slave itself; what is accepted runs."""
    sc, good, rows = checkpoint
    data = json.loads(good) | _logged(rows)
    run = master._Run(sc, get("sham").values() | sc.overrides, None, None)
    if fmu:
        state = json.loads(unseal(base64.b64decode(data["fmu_state"])))
        paths = list(_paths(state))
        path, _ = paths[pick % len(paths)]
        _set(state, path, value)
        try:
            bladder_slave._check_state(state, dict(SHAM))
        except (ValueError, checks.ParameterError) as err:
            one_line(err)
            return
        host = InProcessHost()
        try:
            host.start({})
            try:
                host.deserialize(seal(json.dumps(state).encode()), data["t"])
            except FMICallException:
                return  # refused by the slave as a whole: fine
            host.step(10.0)
            out = host.get(["V", "P", "t_next_event"])
            assert all(math.isfinite(x) for x in out.values()) and out["V"] >= 0.0
        except FMICallException as err:  # refused at the step, with fmi2Error: no silent use
            assert err.status == 3
        finally:
            host.close()
        return
    paths = [p for p in _paths(data) if p[0][0] != "fmu_state" and p[0][0] != "checksum"]
    path, _ = paths[pick % len(paths)]
    _set(data, path, value)
    data["checksum"] = master.checkpoint_checksum(data)
    try:
        changes = len(run._schedule())
        master._check_checkpoint_values(data, run.t_end, Path("checkpoint.json"), changes=changes)
    except master.CheckpointError as err:
        one_line(err)
        return
    # accepted: the restored G&R state and times are finite and in range
    assert all(math.isfinite(x) and x >= 0 for x in data["gr_state"])
    assert 0.0 <= data["t"] <= run.t_end
