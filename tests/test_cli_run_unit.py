"""``cmmg run`` (cmmg_fmu/cli/run.py) on tiny per-void scenarios, in this process (issue 17):
the exit codes and one-line messages, what it prints (rows, notes, the trace-day notice,
"voiding was never restored", the target table), the ``.partial`` directory and its
checkpoint, ``--force`` and ``DIR.previous``, figures on and off. Each run takes about a
second; the FMU is built once into a session cache (``CMMG_FMU_CACHE``). Every fixture is
function-scoped, so that mutmut re-runs the test that ran the code (docs/testing.md)."""

from __future__ import annotations

import csv
import errno
import json
import re
from pathlib import Path

import pytest
from fmpy.fmi1 import FMICallException
from scenario_files import checkpoint_rows, rewrite_checkpoint_rows, scenario_text

from cmmg_fmu.cli import main
from cmmg_fmu.gr import master


@pytest.fixture(scope="session")
def fmu_cache_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("fmu_cache")


@pytest.fixture(autouse=True)
def _cache(fmu_cache_dir, monkeypatch):
    monkeypatch.setenv("CMMG_FMU_CACHE", str(fmu_cache_dir))


def scenario(
    tmp_path: Path, name: str, *, sham_days: float, days: float, obstructed: bool, **kw
) -> Path:
    """A per-void scenario file (a fifth of the reference coupling's cost, decision 18)."""
    figures = kw.pop("figures", False)
    text = scenario_text(name, sham_days=sham_days, days=days, obstructed=obstructed, **kw)
    text = text.replace("[growth]\n", '[growth]\ncoupling = "per-void"\n', 1)
    if figures:
        text = text.replace("figures = false", "figures = true")
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def sham(tmp_path: Path, days: float = 1.5, **kw) -> Path:
    """No obstruction: the sham rat voids once a day, the first void at day 1."""
    return scenario(tmp_path, "sham", sham_days=0.0, days=days, obstructed=False, **kw)


def leaky(tmp_path: Path) -> Path:
    """1.5 sham days (a void at day 1), then a day of Table 6's BOO: leaky."""
    return scenario(tmp_path, "leaky", sham_days=1.5, days=1.0, obstructed=True)


def mild(tmp_path: Path, extra: str = "") -> Path:
    """1.5 sham days, then half a day of an obstruction of 500 Pa, which the bladder voids
    through (a void at tau ~0.5)."""
    path = scenario(tmp_path, "mild", sham_days=1.5, days=0.5, obstructed=True, extra=extra)
    path.write_text(path.read_text().replace("P_c = 8487.0", "P_c = 500.0"))
    return path


def rows(out: Path) -> list[dict]:
    with open(out / "cycles.csv", newline="") as f:
        return list(csv.DictReader(f))


def run(capsys, *argv) -> tuple[int, list[str], list[str]]:
    """``cmmg run ARGV``: exit code, stdout lines, stderr lines (the progress bar left out)."""
    rc = main(["run", *map(str, argv)])
    cap = capsys.readouterr()
    err = [line for line in cap.err.replace("\r", "\n").splitlines() if line.startswith("cmmg")]
    return rc, cap.out.splitlines(), err


def fmu_file(fmu_cache_dir: Path) -> Path:
    """The bladder FMU the cache built (the first run builds it)."""
    (path,) = fmu_cache_dir.glob("*/CMMGBladder.fmu")
    return path


TARGET_LINE = re.compile(r"^  (tau = 0|4 weeks) +(.+?) +(-?[0-9.e+-]+)  .*?(inside|OUTSIDE)?$")


def target_lines(lines: list[str]) -> dict[tuple[str, str], tuple[float, str | None]]:
    """The printed target table: (when, quantity) -> (value, band word or None)."""
    table = {}
    for line in lines:
        m = TARGET_LINE.match(line)
        if m:
            table[(m[1], m[2])] = (float(m[3]), m[4])
    return table


def expected_targets(out: Path) -> dict[tuple[str, str], tuple[float, str | None]]:
    """The target table as summary.json stores it, the rows this run computed."""
    table = {}
    for t in json.loads((out / "summary.json").read_text())["targets"]:
        if t["this_run"] is None:
            continue
        band = None if t["inside_band"] is None else ("inside" if t["inside_band"] else "OUTSIDE")
        table[(t["when"], t["quantity"])] = (t["this_run"], band)
    return table


def assert_targets(lines: list[str], out: Path) -> dict:
    printed, stored = target_lines(lines), expected_targets(out)
    assert printed.keys() == stored.keys()
    for key, (value, band) in stored.items():
        assert printed[key][0] == pytest.approx(value, rel=1e-3, abs=1e-12), key
        assert printed[key][1] == band, key
    return stored


# ---------------------------------------------------------------- refused before a run


def test_a_missing_scenario_is_one_line_and_status_2(tmp_path, capsys):
    out = tmp_path / "out"
    rc, lines, err = run(capsys, tmp_path / "nowhere.toml", "--out", out)
    assert rc == 2
    assert len(err) == 1 and err[0].startswith("cmmg run: ") and "nowhere" in err[0]
    assert lines == []
    assert list(tmp_path.iterdir()) == []  # no result, no .partial


def test_an_fmu_path_that_is_no_file_is_refused(tmp_path, capsys):
    path, out = sham(tmp_path), tmp_path / "out"
    rc, lines, err = run(capsys, path, "--out", out, "--fmu", tmp_path / "none.fmu")
    assert rc == 2
    assert err == [f"cmmg run: --fmu {tmp_path / 'none.fmu'}: no such file"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sham.toml"]


def test_resume_without_a_checkpoint_says_so(tmp_path, capsys):
    path, out = sham(tmp_path), tmp_path / "out"
    rc, lines, err = run(capsys, path, "--out", out, "--resume")
    assert rc == 2
    assert err == [
        f"cmmg run: nothing to resume: no {tmp_path / 'out.partial' / 'checkpoint.json'}"
    ]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sham.toml"]  # no .partial made


def test_an_existing_result_is_not_replaced_without_force(tmp_path, capsys):
    path, out = sham(tmp_path), tmp_path / "out"
    out.mkdir()
    (out / "cycles.csv").write_text("old\n")
    rc, lines, err = run(capsys, path, "--out", out)
    assert rc == 2
    assert len(err) == 1 and "--force" in err[0]
    assert (out / "cycles.csv").read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "sham.toml"]


# ---------------------------------------------------------------- what a run prints


def test_a_sham_run_prints_its_rows_the_missed_trace_day_and_the_targets(tmp_path, capsys):
    path, out = sham(tmp_path, trace_days="[0.5, 5.0]"), tmp_path / "out"
    rc, lines, err = run(capsys, path, "--out", out)
    assert rc == 0 and err == []
    n = len(rows(out))
    assert n == 1  # the void of day 1
    assert lines[0] == f"{n} rows; results in {out}"
    assert (
        "  no void to trace at or after day 5 (the run ends at day 1.5); trace_days lists days "
        "before the end" in lines
    )
    assert not any("never restored" in line for line in lines)  # nothing was obstructed
    stored = assert_targets(lines, out)
    assert ("tau = 0", "void volume (ml)") in stored
    assert any(band == "inside" for _, band in stored.values())
    assert not out.with_name("out.partial").exists()
    assert list(out.glob("*.png")) == []  # figures = false
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "sham.toml"]


def test_the_progress_bar_counts_simulated_days_to_the_end(tmp_path, capsys):
    """Quick start: a progress bar over simulated days (sham + obstructed days in all)."""
    path = scenario(tmp_path, "bar", sham_days=0.25, days=0.5, obstructed=True)
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 0
    states = re.findall(r"bar: +(\d+)%\|[^|]*\| ([0-9.]+)/([0-9.]+) ", capsys.readouterr().err)
    assert states[0][1:] == ("0", "0.75")
    assert states[-1] == ("100", "0.75", "0.75")  # (tqdm draws at most every 0.1 s between)


def test_cmmg_help_lists_run(capsys):
    """docs/cli.md's table: run, 'run a G&R scenario through the FMU'."""
    with pytest.raises(SystemExit) as stop:
        main(["--help"])
    assert stop.value.code == 0
    assert re.search(r"^ +run +run a G&R scenario through the FMU$", capsys.readouterr().out, re.M)


def test_a_run_whose_trace_days_all_have_a_void_has_no_trace_notice(tmp_path, capsys):
    path, out = sham(tmp_path, trace_days="[0.5]"), tmp_path / "out"
    rc, lines, err = run(capsys, path, "--out", out)
    assert rc == 0
    assert not any("no void to trace" in line for line in lines)


def test_a_bladder_leaky_to_the_end_says_voiding_was_never_restored(tmp_path, capsys):
    path, out = leaky(tmp_path), tmp_path / "out"
    rc, lines, err = run(capsys, path, "--out", out)
    assert rc == 0 and err == []
    table = rows(out)
    assert {r["phase"] for r in table if float(r["tau_days"]) > 0.0} == {"leaky"}
    assert lines[0] == f"{len(table)} rows; results in {out}"
    assert "  voiding was never restored after the obstruction (leaky to the end)" in lines
    assert_targets(lines, out)


def test_a_void_after_the_obstruction_means_no_never_restored_line(tmp_path, capsys):
    """The void at tau ~0.5 is before day 1 (a threshold of 1 day would miss it)."""
    path, out = mild(tmp_path), tmp_path / "out"
    rc, lines, err = run(capsys, path, "--out", out)
    assert rc == 0 and err == []
    table = rows(out)
    after = [float(r["tau_days"]) for r in table if r["phase"] == "void"]
    assert any(0.0 < t < 1.0 for t in after)
    assert not any("never restored" in line for line in lines)
    assert_targets(lines, out)


def test_a_target_outside_its_band_is_printed_outside(tmp_path, capsys):
    """An unloaded radius of 2.8 mm instead of 3.04 (R_0): a smaller bladder voids less than
    Table 2's 0.84 +- 0.03 ml."""
    path, out = sham(tmp_path, extra="[parameters]\nR_0 = 0.0028\n"), tmp_path / "out"
    rc, lines, err = run(capsys, path, "--out", out)
    assert rc == 0
    stored = assert_targets(lines, out)
    volume, band = stored[("tau = 0", "void volume (ml)")]
    assert volume < 0.8 and band == "OUTSIDE"


def test_a_void_before_the_obstruction_alone_does_not_count_as_restored(tmp_path, capsys):
    """The leaky scenario's rows hold a void at tau = -0.5 (the sham day's): not after."""
    path, out = leaky(tmp_path), tmp_path / "out"
    rc, lines, err = run(capsys, path, "--out", out)
    assert any(r["phase"] == "void" and float(r["tau_days"]) <= 0.0 for r in rows(out))
    assert "  voiding was never restored after the obstruction (leaky to the end)" in lines


def test_figures_are_drawn_when_the_scenario_asks(tmp_path, capsys):
    path, out = sham(tmp_path, figures=True), tmp_path / "out"
    rc, lines, err = run(capsys, path, "--out", out)
    assert rc == 0
    assert (out / "radius.png").stat().st_size > 1000


def test_a_run_without_fmu_uses_the_cache_and_rebuild_builds_again(tmp_path, capsys, fmu_cache_dir):
    path = sham(tmp_path, days=0.25)
    assert run(capsys, path, "--out", tmp_path / "a")[0] == 0
    built = fmu_file(fmu_cache_dir).stat().st_mtime_ns
    rc, lines, err = run(capsys, path, "--out", tmp_path / "b")
    assert rc == 0 and fmu_file(fmu_cache_dir).stat().st_mtime_ns == built  # reused
    rc, lines, err = run(capsys, path, "--out", tmp_path / "c", "--rebuild")
    assert rc == 0 and fmu_file(fmu_cache_dir).stat().st_mtime_ns != built
    fmu = fmu_file(fmu_cache_dir)
    rc, lines, err = run(capsys, path, "--out", tmp_path / "d", "--fmu", fmu)
    assert rc == 0 and lines[0] == f"0 rows; results in {tmp_path / 'd'}"


# ---------------------------------------------------------------- --force and DIR.previous


def test_force_keeps_the_replaced_result_as_previous_and_says_so(tmp_path, capsys):
    path, out = sham(tmp_path, days=0.25), tmp_path / "out"
    previous = tmp_path / "out.previous"
    out.mkdir()
    (out / "summary.json").write_text("{}\n")  # a result: --force replaces only those
    (out / "mine.txt").write_text("old\n")
    rc, lines, err = run(capsys, path, "--out", out, "--force")
    assert rc == 0
    assert (previous / "mine.txt").read_text() == "old\n"
    assert lines[0] == f"  --force will keep the replaced result as {previous}"
    assert lines[1] == f"0 rows; results in {out}"
    rc, lines, err = run(capsys, path, "--out", out, "--force")
    assert rc == 0
    assert lines[:2] == [
        f"  --force will delete the older result {previous}",
        f"  --force will keep the replaced result as {previous}",
    ]
    assert (previous / "cycles.csv").exists() and not (previous / "mine.txt").exists()


# ---------------------------------------------------------------- failures and .partial


def disk_full(out: Path):
    def write_results(result, directory, replace=True, pool=None):
        raise OSError(errno.ENOSPC, "No space left on device", str(out / "cycles.csv"))

    return write_results


def test_a_failed_write_is_one_line_status_1_and_no_empty_partial(tmp_path, capsys, monkeypatch):
    from cmmg_fmu.results import files

    path, out = sham(tmp_path), tmp_path / "out"
    monkeypatch.setattr(files, "write_results", disk_full(out))
    rc, lines, err = run(capsys, path, "--out", out)
    assert rc == 1
    assert err == [
        f"cmmg run: cannot write the results to {out}: the disk is full ({out / 'cycles.csv'})"
    ]
    assert lines == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sham.toml"]  # 1.5 days: no checkpoint


def test_a_failed_write_keeps_the_checkpoint_and_resume_continues_from_it(
    tmp_path, capsys, monkeypatch
):
    """A 2.5-day run checkpoints at day 2 (every 2 simulated days, Quick start): the failure
    says where it is, and --resume carries its rows over (an edit no run computes)."""
    from cmmg_fmu.results import files

    path, out = sham(tmp_path, days=2.5), tmp_path / "out"
    partial = tmp_path / "out.partial"
    checkpoint = partial / "checkpoint.json"
    write_results = files.write_results
    monkeypatch.setattr(files, "write_results", disk_full(out))
    rc, lines, err = run(capsys, path, "--out", out)
    assert rc == 1
    assert err == [
        f"cmmg run: cannot write the results to {out}: the disk is full ({out / 'cycles.csv'})"
        f"; the last checkpoint is in {partial} (continue with --resume)"
    ]
    saved = checkpoint_rows(checkpoint)
    assert saved  # the void of day 1 (and of day 2)
    for row in saved:
        row["void_volume_ml"] = 123.456
    rewrite_checkpoint_rows(checkpoint, saved)

    monkeypatch.setattr(files, "write_results", write_results)
    rc, lines, err = run(capsys, path, "--out", out, "--resume")
    assert rc == 0 and err == []
    table = rows(out)
    assert [r["void_volume_ml"] for r in table[: len(saved)]] == ["123.456"] * len(saved)
    assert len(table) == 2 and lines[0] == f"2 rows; results in {out}"
    assert not partial.exists()


def test_a_partial_directory_that_was_there_is_not_removed_by_a_failure(
    tmp_path, capsys, monkeypatch
):
    from cmmg_fmu.results import files

    path, out = sham(tmp_path, days=0.25), tmp_path / "out"
    partial = tmp_path / "out.partial"
    partial.mkdir()
    monkeypatch.setattr(files, "write_results", disk_full(out))
    rc, lines, err = run(capsys, path, "--out", out)
    assert rc == 1 and len(err) == 1 and "continue with" not in err[0]
    assert partial.is_dir()


def test_a_corrupt_checkpoint_is_refused_with_status_2(tmp_path, capsys):
    path, out = sham(tmp_path, days=0.25), tmp_path / "out"
    checkpoint = tmp_path / "out.partial" / "checkpoint.json"
    checkpoint.parent.mkdir()
    checkpoint.write_text("{not json")
    rc, lines, err = run(capsys, path, "--out", out, "--resume")
    assert rc == 2
    assert len(err) == 1 and err[0].startswith("cmmg run: ")
    assert lines == [] and not out.exists()
    assert checkpoint.read_text() == "{not json"  # kept for the user to look at


def failing_run(exc: BaseException, write_checkpoint: bool = False):
    def run(sc, fmu, progress=None, checkpoint=None, resume=False):
        assert Path(fmu).name == "CMMGBladder.fmu" and checkpoint.name == "checkpoint.json"
        if write_checkpoint:
            checkpoint.write_text("{}")
        raise exc

    return run


@pytest.mark.parametrize("with_checkpoint", [False, True])
def test_a_run_that_stops_advancing_is_status_1(tmp_path, capsys, monkeypatch, with_checkpoint):
    path, out = sham(tmp_path, days=0.25), tmp_path / "out"
    partial = tmp_path / "out.partial"
    stop = master.RunError("time stopped advancing at t = 5.0 s (step 0.0 s); not run on")
    monkeypatch.setattr(master, "run", failing_run(stop, with_checkpoint))
    rc, lines, err = run(capsys, path, "--out", out)
    assert rc == 1
    kept = f"; the last checkpoint is in {partial} (continue with --resume)"
    assert err == [f"cmmg run: {stop}{kept if with_checkpoint else ''}"]
    assert partial.exists() == with_checkpoint and not out.exists()


@pytest.mark.parametrize("with_checkpoint", [False, True])
def test_an_fmu_that_refuses_a_call_is_status_1(tmp_path, capsys, monkeypatch, with_checkpoint):
    path, out = sham(tmp_path, days=0.25), tmp_path / "out"
    partial = tmp_path / "out.partial"
    refused = FMICallException("fmi2DoStep", 3)
    monkeypatch.setattr(master, "run", failing_run(refused, with_checkpoint))
    rc, lines, err = run(capsys, path, "--out", out)
    assert rc == 1
    kept = f"; the last checkpoint is in {partial} (continue with --resume)"
    assert err == [
        f"cmmg run: the FMU refused a call ({refused}); its log message says why"
        f"{kept if with_checkpoint else ''}"
    ]
    assert partial.exists() == with_checkpoint


# ---------------------------------------------------------------- Ctrl-C


def test_ctrl_c_before_a_checkpoint_says_start_again_and_leaves_nothing(
    tmp_path, capsys, monkeypatch
):
    path, out = sham(tmp_path, days=0.25), tmp_path / "out"
    monkeypatch.setattr(master, "run", failing_run(KeyboardInterrupt()))
    rc, lines, err = run(capsys, path, "--out", out)
    assert rc == 130
    assert err == [
        f"cmmg run: stopped by SIGINT; no checkpoint was written yet; start again with: "
        f"cmmg run {path} --out {out}"  # the --out the user gave
    ]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sham.toml"]


def test_ctrl_c_after_a_checkpoint_says_how_to_resume(tmp_path, capsys, monkeypatch):
    path, out = sham(tmp_path, days=0.25), tmp_path / "out"
    monkeypatch.setattr(master, "run", failing_run(KeyboardInterrupt(), write_checkpoint=True))
    rc, lines, err = run(capsys, path, "--out", out)
    assert rc == 130
    assert err == [
        f"cmmg run: stopped by SIGINT; the last checkpoint is in {tmp_path / 'out.partial'}; "
        f"continue with: cmmg run {path} --out {out} --resume"
    ]


def test_ctrl_c_with_the_default_result_directory(tmp_path, capsys, monkeypatch):
    """No --out: results/<scenario file stem>, and the hint has no --out."""
    path = sham(tmp_path, days=0.25)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(master, "run", failing_run(KeyboardInterrupt(), write_checkpoint=True))
    rc, lines, err = run(capsys, path)
    assert rc == 130
    partial = Path("results") / "sham.partial"
    assert err == [
        f"cmmg run: stopped by SIGINT; the last checkpoint is in {partial}; "
        f"continue with: cmmg run {path} --resume"
    ]
    assert (tmp_path / partial / "checkpoint.json").exists()
