"""Scenario files: the shipped ones load; bad ones are refused with file, key and what is
allowed."""

from __future__ import annotations

from pathlib import Path

import pytest

from cmmg_fmu.cli import main
from cmmg_fmu.scenario import ScenarioError, load

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted((ROOT / "scenarios").glob("*.toml"))
GOOD = (ROOT / "scenarios" / "boo_gf1.toml").read_text()


def test_shipped_scenarios_load():
    names = {load(p).name for p in SHIPPED}
    assert {"sham", "boo_gf1", "boo_gf2", "boo_gf3"} <= names


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (('law = "GF1"', 'law = "GF4"'), "growth.law = 'GF4' is not allowed; expected one of GF1"),
        (("alpha_c = 3.6", "alpha_c = -3.6"), "growth.alpha_c = -3.6"),
        (("days = 56.0", "dayz = 56.0"), "unknown key 'protocol.dayz'; allowed: sham_days, days"),
        (("[output]", "[outputs]"), "unknown key 'outputs'"),
        (("beta_m = 5.0", ""), "missing key 'growth.beta_m'"),
        (("P_c = 8487.0", 'P_c = "high"'), "obstruction.P_c = 'high'"),
        (("[growth]", "[parameters]\nk_act = -1.0\n\n[growth]"), "parameters.k_act = -1.0"),
        (("[growth]", "[parameters]\nk_zzz = 1.0\n\n[growth]"), "unknown key 'parameters.k_zzz'"),
    ],
)
def test_bad_scenario_is_refused_with_file_key_and_allowed(tmp_path, edit, message):
    path = tmp_path / "bad.toml"
    path.write_text(GOOD.replace(*edit))
    with pytest.raises(ScenarioError) as err:
        load(path)
    assert str(path) in str(err.value) and message in str(err.value)


def test_malformed_toml_is_one_line_error(tmp_path, capsys):
    path = tmp_path / "broken.toml"
    path.write_text('name = "x"\n[growth\n')
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "not valid TOML" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()
