"""Issue 13: one writer per result directory; --force says what it deletes; the commands
answer a wrong --fmu, a blocked DIR.previous, a full disk and a corrupt checkpoint with one
line, not a traceback."""

from __future__ import annotations

import errno
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from scenario_files import write_scenario

from cmmg_fmu.cli import main
from cmmg_fmu.results import files


def cmmg(*args):
    return subprocess.Popen(
        [sys.executable, "-m", "cmmg_fmu.cli", *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def one_line_error(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.startswith("cmmg")]
    assert "Traceback" not in err, err
    assert len(lines) == 1, err
    return lines[0]


def test_concurrent_runs_on_one_directory_lose_nothing(bladder_fmu, tmp_path):
    sc = write_scenario(tmp_path / "s.toml")
    out = tmp_path / "R"
    procs = [cmmg("run", sc, "--out", out, "--fmu", bladder_fmu) for _ in range(3)]
    done = [(p.wait(timeout=600), *p.communicate()) for p in procs]
    ok = [d for d in done if d[0] == 0]
    refused = [d for d in done if d[0] != 0]
    assert len(ok) >= 1
    for rc, _, err in refused:  # refused at once, or after the first finished: never lost
        assert rc == 2
        line = one_line_error(err)
        assert "being written by another process (pid" in line or "exists; pass --force" in line
    assert (out / "cycles.csv").exists()
    assert not files.lock_path(out).exists()
    assert not out.with_name("R.partial").exists()
    assert not out.with_name("R.previous").exists()  # nobody replaced without --force
    leftovers = [p.name for p in tmp_path.iterdir() if p.name.startswith(".R-")]
    assert leftovers == []


def test_a_held_lock_names_its_holder(tmp_path):
    out = tmp_path / "R"
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time; from cmmg_fmu.results.files import result_lock\n"
            f"with result_lock({str(out)!r}):\n    print('held', flush=True); time.sleep(60)",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(files.ResultDirError, match=f"pid {holder.pid}"):
            with files.result_lock(out):
                pass
    finally:
        holder.kill()
        holder.wait()
    with files.result_lock(out):  # a killed holder leaves no stale lock
        pass


def test_force_says_what_it_deletes(bladder_fmu, tmp_path, capsys):
    sc = write_scenario(tmp_path / "s.toml", days=1.0)
    out = tmp_path / "R"
    base = ["run", str(sc), "--out", str(out), "--fmu", str(bladder_fmu)]
    assert main(base) == 0
    assert main(base) == 2
    assert "exists; pass --force" in capsys.readouterr().err
    assert main([*base, "--force"]) == 0
    assert "will keep the replaced result as" in capsys.readouterr().out
    assert main([*base, "--force"]) == 0
    assert "will delete the older result" in capsys.readouterr().out


def test_a_previous_that_is_a_file_is_refused_before_the_run(bladder_fmu, tmp_path, capsys):
    sc = write_scenario(tmp_path / "s.toml", days=1.0)
    out = tmp_path / "R"
    out.mkdir()
    (out / "summary.json").write_text("{}\n")
    (tmp_path / "R.previous").write_text("not a directory")
    rc = main(["run", str(sc), "--out", str(out), "--fmu", str(bladder_fmu), "--force"])
    assert rc == 2
    assert "R.previous exists and is not a directory" in capsys.readouterr().err
    assert not (tmp_path / "R.partial").exists()


@pytest.mark.parametrize("kind", ["text", "directory", "wrong"])
def test_a_wrong_fmu_is_one_line(outlet_fmus, tmp_path, capsys, kind):
    sc = write_scenario(tmp_path / "s.toml", days=1.0)
    fmu = {
        "text": tmp_path / "x.fmu",
        "directory": tmp_path,
        "wrong": outlet_fmus / "LinearUrethra.fmu",
    }[kind]
    if kind == "text":
        fmu.write_text("hello")
    assert main(["run", str(sc), "--out", str(tmp_path / "R"), "--fmu", str(fmu)]) == 2
    assert "--fmu" in one_line_error(capsys.readouterr().err)


@pytest.mark.parametrize(
    ("code", "reason"),
    [(errno.ENOSPC, "the disk is full"), (errno.EROFS, "the file system is read-only")],
)
def test_a_full_disk_is_one_line_and_keeps_the_checkpoint(
    bladder_fmu, tmp_path, capsys, monkeypatch, code, reason
):
    sc = write_scenario(tmp_path / "s.toml", days=2.5)

    def full(path, rows):
        raise OSError(code, os.strerror(code), str(path))

    monkeypatch.setattr(files, "write_csv", full)
    rc = main(["run", str(sc), "--out", str(tmp_path / "R"), "--fmu", str(bladder_fmu)])
    err = capsys.readouterr().err
    assert rc == 1
    line = one_line_error(err)
    assert reason in line and "continue with --resume" in line
    assert (tmp_path / "R.partial" / "checkpoint.json").exists()
    assert [p for p in tmp_path.iterdir() if p.name.startswith(".R-")] == []


def test_a_corrupt_checkpoint_on_resume_is_one_line(bladder_fmu, tmp_path, capsys):
    sc = write_scenario(tmp_path / "s.toml", days=1.0)
    (tmp_path / "R.partial").mkdir()
    (tmp_path / "R.partial" / "checkpoint.json").write_text("")
    rc = main(["run", str(sc), "--out", str(tmp_path / "R"), "--fmu", str(bladder_fmu), "--resume"])
    assert rc == 2
    line = one_line_error(capsys.readouterr().err)
    assert "checkpoint.json: not a readable checkpoint" in line and "afresh" in line


def test_a_refused_fmu_call_is_not_followed_by_a_refused_terminate(bladder_fmu, capfd):
    from fmpy.fmi1 import FMICallException

    from cmmg_fmu.cosim.host import FMUHost

    host = FMUHost(bladder_fmu)
    host.start({})
    with pytest.raises(FMICallException):
        host.step(-1.0)
    host.close()
    assert "fmi2Terminate refused" not in "".join(capfd.readouterr())


def test_checkpoints_are_written_through_a_temporary_file_of_this_process(bladder_fmu, tmp_path):
    from cmmg_fmu import scenario
    from cmmg_fmu.gr import master

    sc = scenario.load(write_scenario(tmp_path / "s.toml", days=2.5))
    ckpt = tmp_path / "checkpoint.json"
    written = []
    original = Path.write_text

    def spy(self, *a, **k):
        written.append(self.name)
        return original(self, *a, **k)

    Path.write_text = spy
    try:
        master.run(sc, bladder_fmu, checkpoint=ckpt)
    finally:
        Path.write_text = original
    import os

    assert written and all(name == f"checkpoint.json.{os.getpid()}.tmp" for name in written)
    assert json.loads(ckpt.read_text())["checksum"]


def test_what_a_killed_run_left_behind_is_removed_by_the_next_writer(tmp_path):
    """SIGKILL runs no code: the next writer of the directory removes the temporary result
    directory and checkpoint temporary of the dead process, and FMU extractions of dead
    processes go when the next FMU is opened."""
    import tempfile

    from cmmg_fmu.cosim import host

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()  # fmt: skip
    out = tmp_path / "R"
    left = tmp_path / f".R-{dead}-abc12345"  # mkdtemp: 8 random characters
    left.mkdir()
    (tmp_path / "R.partial").mkdir()
    ckpt_tmp = tmp_path / "R.partial" / f"checkpoint.json.{dead}.tmp"
    ckpt_tmp.write_text("{}")
    mine = tmp_path / f".R-{os.getpid()}-live"
    mine.mkdir()
    extraction = Path(tempfile.gettempdir()) / f"{host.EXTRACT_PREFIX}{dead}-xyz"
    extraction.mkdir()
    with files.result_lock(out):
        pass
    assert not left.exists() and not ckpt_tmp.exists() and mine.exists()
    host.remove_stale_extractions()
    assert not extraction.exists()


def test_a_failure_before_any_checkpoint_points_to_none_and_leaves_nothing(
    bladder_fmu, tmp_path, capsys, monkeypatch
):
    from cmmg_fmu.gr import master

    sc = write_scenario(tmp_path / "s.toml", days=1.0)

    def stops(*args, **kwargs):
        raise master.RunError("time stopped advancing at t = 5.0 s (step 0.0 s); not run on")

    monkeypatch.setattr(master, "run", stops)
    rc = main(["run", str(sc), "--out", str(tmp_path / "R"), "--fmu", str(bladder_fmu)])
    line = one_line_error(capsys.readouterr().err)
    assert rc == 1 and "time stopped advancing" in line and "partial" not in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]
