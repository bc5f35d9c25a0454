"""A run that ends OK but whose physics says an input is wrong (often its unit) warns with
a PhysicsWarning: no void and no leak at all, or a filled volume more than GROWN_VOLUME_FACTOR times
the first void's (docs/model.md, decision 56)."""

from __future__ import annotations

import dataclasses
import os
import sys
import warnings

import pytest

from cmmg_fmu import scenario
from cmmg_fmu.gr import master

sys.path.insert(0, os.path.dirname(__file__))
from scenario_files import scenario_text  # noqa: E402


def _run(tmp_path, tables: str = ""):
    path = tmp_path / "w.toml"
    path.write_text(scenario_text("w", sham_days=1.0, days=2.0, obstructed=False, tables=tables))
    return master.run(scenario.load(path), None, host="in-process")


def test_a_run_without_a_void_warns(tmp_path):
    """Q_in a thousand times too small: the bladder never fills to the urethra's opening."""
    words = r"^w: no void and no leak in 3 days; check the units"
    with pytest.warns(master.PhysicsWarning, match=words):
        result = _run(tmp_path, "[parameters]\nQ_in = 9.72e-15\n")
    assert result.rows == []


def test_a_run_that_voids_and_grows_little_does_not_warn(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error", master.PhysicsWarning)
        result = _run(tmp_path)
    assert sum(r["phase"] == "void" for r in result.rows) >= 1


def test_an_obstructed_run_that_only_leaks_does_not_warn(tmp_path):
    """It filled to the obstructed urethra's opening: its rows are leaky steps."""
    path = tmp_path / "o.toml"
    path.write_text(scenario_text("o", sham_days=1.0, days=2.0))
    with warnings.catch_warnings():
        warnings.simplefilter("error", master.PhysicsWarning)
        result = master.run(scenario.load(path), None, host="in-process")
    assert result.rows and {r["phase"] for r in result.rows} == {"leaky"}


@pytest.mark.parametrize(("stretch", "warned"), [(9.9, False), (10.1, True)])
def test_a_volume_past_the_bound_warns(tmp_path, stretch, warned):
    """The rows of a real run, the radii after its first row stretched: 9.9**3 = 970 and
    10.1**3 = 1030 times the first void's volume, either side of the bound of 1000."""
    result = _run(tmp_path)
    assert result.rows[0]["phase"] == "void"
    rows = result.rows[:1] + [r | {"R_F_mm": r["R_F_mm"] * stretch} for r in result.rows[1:]]
    grown = max(r["R_F_mm"] for r in rows) / rows[0]["R_F_mm"]
    messages = master.physics_warnings(dataclasses.replace(result, rows=rows))
    assert messages == ([
        f"w: the filled volume grew {grown**3:.3g} times that of the first void (more than "
        "1000, past any bladder); check the units of the inputs"
    ] if warned else [])  # fmt: skip
