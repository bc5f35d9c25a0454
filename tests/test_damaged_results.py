"""``cmmg figures`` and ``cmmg compare`` on damaged result files (truncated, garbled or
edited cycles.csv, summary.json, traces.json): one line naming the file and what is wrong,
exit code 2, never a traceback."""

from __future__ import annotations

import os
import shutil
import sys

import pytest

from cmmg_fmu import cli

sys.path.insert(0, os.path.dirname(__file__))
from scenario_files import scenario_text  # noqa: E402


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A real result directory of a two-day run with one trace."""
    from cmmg_fmu import scenario
    from cmmg_fmu.gr import master
    from cmmg_fmu.results import files

    root = tmp_path_factory.mktemp("finished")
    path = root / "s.toml"
    path.write_text(scenario_text("s", sham_days=1.0, days=2.0, trace_days="[1.0]"))
    out = root / "out"
    files.write_results(master.run(scenario.load(path), None, host="in-process"), out)
    return out


def _cut(path, keep: float) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])


DAMAGES = {
    "summary.json truncated": ("summary.json", lambda p: _cut(p, 0.5), "not valid JSON"),
    "summary.json garbled": ("summary.json", lambda p: p.write_bytes(b"\xa6\x91" * 500),
                             "not valid JSON"),
    "summary.json a list": ("summary.json", lambda p: p.write_text("[1, 2]"), "holds a list"),
    "summary.json no scenario": ("summary.json", lambda p: p.write_text("{}"), "no scenario"),
    "summary.json edited scenario": (
        "summary.json",
        lambda p: p.write_text(p.read_text().replace('"sham_days"', '"zz"')),
        "damaged scenario",
    ),
    "traces.json truncated": ("traces.json", lambda p: _cut(p, 0.5), "not valid JSON"),
    "traces.json a list": ("traces.json", lambda p: p.write_text("[1, 2]"), "holds a list"),
    "traces.json key not a day": ("traces.json", lambda p: p.write_text('{"x": []}'),
                                  "not a day"),
    "traces.json samples not objects": ("traces.json", lambda p: p.write_text('{"1.0": [1]}'),
                                        "not a list of samples"),
    "cycles.csv garbled": ("cycles.csv", lambda p: p.write_bytes(b"\xbf\xa6" * 1500),
                           "not a cycles table"),
    "cycles.csv cut in a row": ("cycles.csv", lambda p: _cut(p, 0.5), "not a cycles table"),
}  # fmt: skip


@pytest.mark.parametrize("damage", DAMAGES)
def test_figures_of_a_damaged_file_is_one_line(finished, tmp_path, capsys, damage):
    name, spoil, words = DAMAGES[damage]
    run = tmp_path / "run"
    shutil.copytree(finished, run)
    spoil(run / name)
    assert cli.main(["figures", str(run)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith(f"cmmg figures: {run / name}: damaged")
    assert words in err[0]


def test_compare_of_a_damaged_cycles_table_is_one_line(finished, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(finished, run)
    _cut(run / "cycles.csv", 0.5)
    assert cli.main(["compare", str(finished), str(run), "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [err[0]] and err[0].startswith(f"cmmg compare: {run / 'cycles.csv'}: damaged")
