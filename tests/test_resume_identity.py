"""A resumed run continues the run that wrote the checkpoint, or is refused with one line
naming what changed: the scenario, a parameter value (a parameter file edited between stop
and --resume), the FMU build; and a schedule of any length resumes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from scenario_files import scenario_text

from cmmg_fmu import scenario
from cmmg_fmu.gr import master

STEPS = """[obstruction]
P_c = 3000.0
alpha = 3.0e10
steps = [[0.25, 4000.0, 3.5e10], [0.5, 5000.0, 4.0e10], [0.75, 6000.0, 4.5e10]]
"""


def _files(where: Path, H_0: float = 7.8e-4) -> Path:
    """A scenario on a parameter file, obstructed at day 1 in four changes (all before the
    checkpoint at day 2), run for 3 days in all."""
    (where / "p.toml").write_text(f'name = "p"\nbase = "sham"\n[values]\nH_0 = {H_0}\n')
    path = where / "s.toml"
    text = scenario_text("steps", sham_days=1.0, days=2.0, parameter_set="p.toml",
                         obstructed=False, tables=STEPS)  # fmt: skip
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def stepped(tmp_path_factory):
    """The uninterrupted run's rows and the checkpoint it left (written at day 2)."""
    where = tmp_path_factory.mktemp("steps")
    path = _files(where)
    ckpt = where / "run.partial" / "checkpoint.json"
    ckpt.parent.mkdir()
    rows = master.run(scenario.load(path), None, host="in-process", checkpoint=ckpt).rows
    assert json.loads(ckpt.read_text())["master"]["changes_done"] == 4
    return where, rows, ckpt


def _resume(where: Path, ckpt: Path, host: str = "in-process", fmu=None):
    return master.run(scenario.load(where / "s.toml"), fmu, host=host, checkpoint=ckpt, resume=True)


def test_a_schedule_of_four_changes_resumes_to_the_same_rows(stepped):
    """Was refused: "master.changes_done = 4 must be 0, 1 or 2"."""
    where, rows, ckpt = stepped
    assert _resume(where, ckpt).rows == rows


def test_a_parameter_file_edited_before_resume_is_refused(tmp_path):
    """The thickness column jumped 10x mid-table while the FMU kept the old values."""
    path = _files(tmp_path)
    ckpt = tmp_path / "run.partial" / "checkpoint.json"
    ckpt.parent.mkdir()
    master.run(scenario.load(path), None, host="in-process", checkpoint=ckpt)
    _files(tmp_path, H_0=7.8e-3)  # the wall ten times thicker
    with pytest.raises(master.CheckpointError) as err:
        _resume(tmp_path, ckpt)
    message = str(err.value)
    assert "\n" not in message
    assert "a parameter value" in message and "H_0 was 0.00078 and is 0.0078 now" in message


def test_a_checkpoint_of_another_build_is_refused(stepped, bladder_fmu):
    """The checkpoint was written in-process; this FMU is another build of the slave."""
    where, _, ckpt = stepped
    with pytest.raises(master.CheckpointError, match=r"the FMU \(another build") as err:
        _resume(where, ckpt, host="fmu", fmu=bladder_fmu)
    assert "guid is only in this run" in str(err.value)
