"""``cmmg calibrate --out`` and ``cmmg export-ssp --out`` overwrote any existing file, the
calibration's own input included: now an existing file needs --force, an input never."""

from __future__ import annotations

from pathlib import Path

import pytest

from cmmg_fmu.cli import main

DATA = Path(__file__).resolve().parents[1] / "scenarios" / "data" / "sham_rat.toml"


def test_calibrate_refuses_an_existing_out_without_force(tmp_path, capsys):
    out = tmp_path / "p.toml"
    out.write_text("mine\n")
    assert main(["calibrate", str(DATA), "--out", str(out)]) == 2
    assert capsys.readouterr().err == f"cmmg calibrate: {out} exists; pass --force to replace it\n"
    assert out.read_text() == "mine\n"
    assert main(["calibrate", str(DATA), "--out", str(out), "--force"]) == 0
    assert out.read_text().startswith("# ")  # the parameter file


def test_calibrate_never_writes_over_its_input(tmp_path, capsys):
    data = tmp_path / "data.toml"
    data.write_bytes(DATA.read_bytes())
    assert main(["calibrate", str(data), "--out", str(data), "--force"]) == 2
    assert capsys.readouterr().err == (
        f"cmmg calibrate: --out {data} is one of this command's inputs; write the result "
        "elsewhere\n"
    )
    assert data.read_bytes() == DATA.read_bytes()


@pytest.mark.parametrize("command", [["calibrate", str(DATA)], ["export-ssp"]])
def test_out_that_is_a_directory_is_refused(tmp_path, capsys, command):
    assert main([*command, "--out", str(tmp_path)]) == 2
    assert "is a directory; give the name of a file" in capsys.readouterr().err


def test_export_ssp_refuses_an_existing_out_without_force(tmp_path, capsys):
    out = tmp_path / "system.ssp"
    out.write_text("mine\n")
    assert main(["export-ssp", "--out", str(out)]) == 2
    assert capsys.readouterr().err == (
        f"cmmg export-ssp: {out} exists; pass --force to replace it\n"
    )
    assert out.read_text() == "mine\n"
