"""A urethra that never opens (its flow stays below Q_in at any pressure up to 1e7 Pa): the
run ends at its start with one line and exit code 1, no traceback and no left-over
.partial; also when the scenario gives an opening_pressure, where the voids would never end
and the run would crawl at the coupling step."""

from __future__ import annotations

import os
import sys

import pytest

from cmmg_fmu import cli

sys.path.insert(0, os.path.dirname(__file__))
from scenario_files import scenario_text  # noqa: E402


@pytest.mark.parametrize("override", ["", "opening_pressure = 1500.0\n"])
def test_a_urethra_that_never_opens_ends_the_run_in_one_line(tmp_path, capsys, override):
    path = tmp_path / "u.toml"
    urethra = '[urethra]\nmodel = "purr"\nparameters = { p_muo = 1e8 }\n' + override
    path.write_text(scenario_text("u", sham_days=1.0, days=1.0, obstructed=False, tables=urethra))
    out = tmp_path / "out"
    assert cli.main(["run", str(path), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1] == (
        "cmmg run: urethra purr: Q stays below Q_in = 9.72222e-12 m3/s up to P = 1e+07 Pa; "
        "it never opens"
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["u.toml"]
