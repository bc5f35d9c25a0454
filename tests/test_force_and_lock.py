"""Files the program owns are opened so that nothing planted is followed, and --force
replaces only what is recognisably a result (its summary.json)."""

from __future__ import annotations

import os

import pytest

from cmmg_fmu.results import files


def test_a_symlink_planted_as_the_lock_is_refused_and_its_target_kept(tmp_path):
    """The lock was opened through the link and its target truncated (a user's file)."""
    target = tmp_path / "thesis.tex"
    target.write_text("years of work\n")
    out = tmp_path / "out"
    os.symlink(target, files.lock_path(out))
    with pytest.raises(files.ResultDirError) as err, files.result_lock(out):
        pass
    assert str(err.value) == (
        f"{files.lock_path(out)} is a symbolic link, not this program's lock file; remove it"
    )
    assert target.read_text() == "years of work\n"


def test_a_fifo_planted_as_the_lock_is_refused(tmp_path):
    out = tmp_path / "out"
    os.mkfifo(files.lock_path(out))
    with pytest.raises(files.ResultDirError, match="is not a regular file"), files.result_lock(out):
        pass


def test_the_lock_still_locks(tmp_path):
    out = tmp_path / "out"
    with files.result_lock(out) as path:
        assert path.read_text() == f"{os.getpid()}\n"
    assert not path.exists()


@pytest.mark.parametrize("where", ["out", "out.previous"])
def test_force_replaces_only_a_result(tmp_path, where):
    """--force moved any directory to .previous, and a second --force deleted it."""
    out = tmp_path / "out"
    for d in (out, tmp_path / "out.previous"):
        d.mkdir()
        (d / "summary.json").write_text("{}")
    user = tmp_path / where
    (user / "summary.json").unlink()
    (user / "thesis.tex").write_text("years of work\n")
    with pytest.raises(files.ResultDirError) as err:
        files.check_writable(out, replace=True)
    assert str(err.value) == (
        f"{user} has no summary.json, so it is not a result of this program; --force replaces "
        "only results: move it away yourself or use another --out"
    )
    assert (user / "thesis.tex").read_text() == "years of work\n"


def test_force_on_a_result_says_what_it_will_do(tmp_path):
    out = tmp_path / "out"
    for d in (out, tmp_path / "out.previous"):
        d.mkdir()
        (d / "summary.json").write_text("{}")
    assert files.check_writable(out, replace=True) == [
        f"--force will delete the older result {tmp_path / 'out.previous'}",
        f"--force will keep the replaced result as {tmp_path / 'out.previous'}",
    ]


@pytest.mark.parametrize("out", ["/", ".", "..", "results/.."])
def test_an_out_that_names_no_new_directory_is_one_line(out, capsys, tmp_path, monkeypatch):
    """--out / or . ended in a ValueError traceback."""
    from pathlib import Path

    from cmmg_fmu.cli import main

    monkeypatch.chdir(tmp_path)
    scenario = Path(__file__).resolve().parents[1] / "scenarios" / "sham.toml"
    assert main(["run", str(scenario), "--out", out]) == 2
    err = capsys.readouterr().err
    assert err == (
        f"cmmg run: --out {Path(out)} is not a directory a result can be moved to (the root, "
        "the current or a parent directory); give a new directory, e.g. results/run1\n"
    )
