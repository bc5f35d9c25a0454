"""The target table, the timeline, the data-file table and the result writer on hand-built
rows (issue 17): each expectation is read off the rows written here and Table 2, not
computed by the code under test. Milliseconds each."""

from __future__ import annotations

import errno
import json
import os
import shutil
import stat
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from cmmg_fmu import scenario
from cmmg_fmu.gr.master import RunResult
from cmmg_fmu.results import files, report

ROOT = Path(__file__).resolve().parents[1]


def void(tau: float, **cells) -> dict:
    """A void row: the sham rat's Table 2 values unless given."""
    row = {
        "tau_days": tau,
        "phase": "void",
        "void_volume_ml": 0.84,
        "residual_volume_ml": 0.02,
        "void_duration_s": 12.0,
        "P_fill_max_Pa": 300.0,
        "P_max_Pa": 3900.0,
        "mass_g": 0.11,
        "R_F_mm": 5.9,
        "Q_max_ml_s": 0.11,
        "Q_mean_ml_s": 0.07,
    }
    return row | cells


def leaky(tau: float, **cells) -> dict:
    row = void(tau, **cells) | {"phase": "leaky", "void_volume_ml": 0.0}
    return row | {"Q_max_ml_s": 0.0, "Q_mean_ml_s": 0.0} | cells


def by_key(table: list[dict]) -> dict:
    return {(r["when"], r["quantity"]): r for r in table}


# ---------------------------------------------------------------------- void_at
def test_void_at_picks_the_first_void_on_or_after_the_day_else_the_last_before():
    rows = [void(-1.0), void(-0.5), leaky(0.1), void(0.3), leaky(1.0), void(2.0)]
    assert report.void_at(rows, 0.0) is rows[3]
    assert report.void_at(rows, 0.3) is rows[3]  # on the day counts
    assert report.void_at(rows, 0.5) is rows[5]  # leaky rows never count
    assert report.void_at(rows, 9.0) is rows[5]  # none after: the last one
    assert report.void_at(rows, -3.0) is rows[0]
    assert report.void_at(rows, -3.0, since=-1.0) is rows[1]  # since is strict
    assert report.void_at(rows, 0.0, since=0.3) is rows[5]
    assert report.void_at(rows, 0.0, since=2.0) is None
    assert report.void_at([leaky(0.0)], 0.0) is None
    assert report.void_at([], 0.0) is None


# ---------------------------------------------------------------------- target table
def test_target_table_of_a_sham_run_holds_both_columns_to_the_sham_rat():
    """Unobstructed: the 4-week row is held to Table 2's sham column; tau = 0 is the last
    void on or before it (leaky rows and later voids do not count)."""
    rows = [
        void(-1.0, void_volume_ml=0.70),
        leaky(-0.0001),
        void(0.0, void_volume_ml=0.86, P_fill_max_Pa=380.0),  # tau = 0 itself
        leaky(0.1),
        void(5.0, void_volume_ml=0.50),
        void(27.5, void_volume_ml=0.60),
        void(28.2, void_volume_ml=0.90, mass_g=0.2, R_F_mm=6.5),
        void(29.0, void_volume_ml=0.10),
    ]
    table = report.target_table(rows, obstructed=False)
    assert len(table) == 14  # 7 quantities, no flow falls without an obstruction
    t = by_key(table)
    v0 = t["tau = 0", "void volume (ml)"]
    assert (v0["this_run"], v0["tau_days"], v0["day"]) == (0.86, 0.0, 0.0)
    assert (v0["experiment_mean"], v0["experiment_sd"], v0["paper_model"]) == (0.84, 0.03, 0.84)
    assert v0["inside_band"] is True  # |0.86 - 0.84| <= 0.03
    edge = t["tau = 0", "max filling pressure (Pa)"]  # 300 +- 80: on the band's edge
    assert (edge["this_run"], edge["inside_band"]) == (380.0, True)
    v4 = t["4 weeks", "void volume (ml)"]
    assert (v4["this_run"], v4["day"]) == (0.90, 28.2)  # the first void on or after day 28
    assert (v4["experiment_mean"], v4["experiment_sd"]) == (0.84, 0.03)  # sham, not BOO
    assert v4["inside_band"] is False
    m4 = t["4 weeks", "bladder mass (g)"]
    assert (m4["experiment_mean"], m4["experiment_sd"], m4["paper_model"]) == (0.11, 0.005, None)
    assert m4["this_run"] == 0.2 and m4["inside_band"] is False
    r4 = t["4 weeks", "filled radius (mm)"]  # Table 2 gives no sd: no band
    assert (r4["this_run"], r4["experiment_mean"], r4["inside_band"]) == (6.5, 5.9, None)


def test_target_table_of_an_obstructed_run_holds_the_4_weeks_to_the_boo_rats():
    rows = [
        void(-1.0, Q_max_ml_s=0.12, Q_mean_ml_s=0.08),
        void(-0.6, Q_max_ml_s=0.20, Q_mean_ml_s=0.09),
        void(-0.2, Q_max_ml_s=0.10, Q_mean_ml_s=0.08),  # the last sham void
        leaky(0.5, mass_g=0.2, R_F_mm=9.0),
        void(10.0, Q_max_ml_s=0.01, Q_mean_ml_s=0.01),
        void(28.0, void_volume_ml=0.9, residual_volume_ml=1.0, Q_max_ml_s=0.03,
             Q_mean_ml_s=0.022, void_duration_s=41.0, mass_g=0.35),
        void(30.0, Q_max_ml_s=0.5, Q_mean_ml_s=0.5),
    ]  # fmt: skip
    table = report.target_table(rows, obstructed=True)
    assert len(table) == 16
    t = by_key(table)
    assert t["tau = 0", "void volume (ml)"]["day"] == -0.2
    res = t["4 weeks", "residual volume (ml)"]
    assert (res["experiment_mean"], res["experiment_sd"], res["paper_model"]) == (1.2, 0.23, 1.18)
    assert (res["this_run"], res["day"], res["inside_band"]) == (1.0, 28.0, True)
    dur = t["4 weeks", "void duration (s)"]
    assert (dur["this_run"], dur["inside_band"]) == (41.0, True)  # 45 +- 5
    assert t["tau = 0", "void duration (s)"]["experiment_mean"] == 12.0  # sham at tau = 0
    peak = t["4 weeks", "peak flow fall (1)"]
    mean = t["4 weeks", "mean flow fall (1)"]
    assert peak["this_run"] == pytest.approx(1.0 - 0.03 / 0.10)
    assert mean["this_run"] == pytest.approx(1.0 - 0.022 / 0.08)  # 0.725
    assert peak["paper_model"] == mean["paper_model"] == 0.75
    # decision 32: the peak-flow fall is held to the paper's ~75 %, the mean-flow fall is not
    assert peak["inside_band"] is (abs(peak["this_run"] - 0.75) <= 0.05)
    assert mean["inside_band"] is None
    rows[5]["Q_max_ml_s"] = 0.02  # a peak-flow fall of 0.80: on the band's edge
    assert by_key(report.target_table(rows, True))["4 weeks", "peak flow fall (1)"][
        "inside_band"
    ] is (abs((1.0 - 0.02 / 0.10) - 0.75) <= 0.05)
    rows[5]["Q_max_ml_s"] = 0.015  # 0.85
    assert (
        by_key(report.target_table(rows, True))["4 weeks", "peak flow fall (1)"]["inside_band"]
        is False
    )


def test_a_leaky_bladder_at_4_weeks_reports_its_mass_and_radius_only():
    """No void since the obstruction: the 4-week row is the first leaky state on or after
    day 28 (mass and R_F), the void quantities and flow falls are empty."""
    rows = [void(-0.5), leaky(3.0, mass_g=0.3), leaky(28.5, mass_g=0.71, R_F_mm=17.7),
            leaky(29.0, mass_g=0.8, R_F_mm=18.0)]  # fmt: skip
    t = by_key(report.target_table(rows, obstructed=True))
    assert t["4 weeks", "bladder mass (g)"]["this_run"] == 0.71
    assert t["4 weeks", "filled radius (mm)"]["this_run"] == 17.7
    for q in ("void volume (ml)", "residual volume (ml)", "peak flow fall (1)"):
        assert t["4 weeks", q]["this_run"] is None and t["4 weeks", q]["inside_band"] is None
    # a run that ends leaking a little before day 28: its last state
    rows = rows[:2] + [leaky(27.2, mass_g=0.6, R_F_mm=16.0)]
    t = by_key(report.target_table(rows, obstructed=True))
    assert t["4 weeks", "bladder mass (g)"]["this_run"] == 0.6


def test_a_run_shorter_than_four_weeks_has_no_4_week_row():
    """Within a day of day 28 (FOUR_WEEKS_SLACK) the last void counts; before, nothing."""
    for end, expected in ((26.9, None), (27.0, 0.5)):
        rows = [void(-0.5), void(end, void_volume_ml=0.5)]
        t = by_key(report.target_table(rows, obstructed=False))
        assert t["4 weeks", "void volume (ml)"]["this_run"] == expected, end
    assert report.target_table([], obstructed=True)[0]["this_run"] is None


def test_target_table_without_a_sham_void_uses_the_first_void():
    rows = [leaky(-0.5), void(0.4, void_volume_ml=0.6), void(1.0)]
    t = by_key(report.target_table(rows, obstructed=True))
    assert t["tau = 0", "void volume (ml)"]["this_run"] == 0.6
    assert t["4 weeks", "peak flow fall (1)"]["this_run"] is None  # no sham void, no fall


# ---------------------------------------------------------------------- data_table
DATA = {
    "file": "rat.csv",
    "targets": {
        "voids_per_day": {"label": "voids per 24 h", "mean": 2.0, "low": 1.0, "high": 3.0},
        "urine_ml_per_day": {"label": "urine (ml/24 h)", "mean": 1.6, "low": 1.5, "high": 1.7},
        "void_volume_ml": {"label": "void volume (ml)", "mean": 0.8, "low": 0.75, "high": 0.85},
        "missing_col": {"label": "not in the rows", "mean": 1.0, "low": 0.0, "high": 2.0},
        "P_max_Pa": {"label": "P_max (Pa)", "mean": 4000.0},
    },
}


def test_data_table_averages_the_voids_of_the_whole_run_without_obstruction():
    rows = [leaky(0.2), void(0.5, void_volume_ml=0.7), void(1.2, void_volume_ml=0.9),
            void(2.7, void_volume_ml=0.8, P_max_Pa=4100.0), leaky(2.9)]  # fmt: skip
    table = report.target_table(rows, False, {"targets": DATA["targets"], "file": "rat.csv"})
    assert [r["quantity"] for r in table] == [t["label"] for t in DATA["targets"].values()]
    t = {r["quantity"]: r for r in table}
    assert {r["when"] for r in table} == {"days 0 to 3 (3 voids)"}  # whole days around the run
    assert t["voids per 24 h"]["this_run"] == pytest.approx(3 / 3.0)
    assert t["voids per 24 h"]["inside_band"] is True
    assert t["urine (ml/24 h)"]["this_run"] == pytest.approx(2.4 / 3.0)
    assert t["urine (ml/24 h)"]["inside_band"] is False
    vv = t["void volume (ml)"]
    assert vv["this_run"] == pytest.approx(0.8) and vv["inside_band"] is True
    assert vv["experiment_band"] == [0.75, 0.85] and vv["experiment_mean"] == 0.8
    assert (vv["data_file"], vv["paper_model"], vv["experiment_sd"]) == ("rat.csv", None, None)
    assert t["not in the rows"]["this_run"] is None and t["not in the rows"]["inside_band"] is None
    p = t["P_max (Pa)"]  # no band given: not judged
    assert p["this_run"] == pytest.approx((3900.0 + 3900.0 + 4100.0) / 3)
    assert (p["experiment_band"], p["inside_band"]) == (None, None)


def test_data_table_of_an_obstructed_run_uses_the_whole_sham_days_only():
    """The data describe the unobstructed bladder: the window is the whole days before
    tau = 0 (from the first whole day of the run), the voids after it do not count."""
    rows = [leaky(-2.5), void(-1.9, void_volume_ml=0.7), void(-0.6, void_volume_ml=0.9),
            void(0.0, void_volume_ml=0.8), void(0.5, void_volume_ml=5.0)]  # fmt: skip
    t = {r["quantity"]: r for r in report.data_table(rows, True, DATA)}
    assert t["void volume (ml)"]["when"] == "days -2 to 0 (3 voids)"
    assert t["void volume (ml)"]["this_run"] == pytest.approx(0.8)
    assert t["voids per 24 h"]["this_run"] == pytest.approx(1.5)
    assert t["urine (ml/24 h)"]["this_run"] == pytest.approx(1.2)
    # a run with no sham day: an empty window, no per-day values and no means
    t = {r["quantity"]: r for r in report.data_table([void(0.5), void(1.5)], True, DATA)}
    assert t["voids per 24 h"]["when"] == "days 0 to 0 (0 voids)"
    assert t["voids per 24 h"]["this_run"] is None
    assert t["urine (ml/24 h)"]["this_run"] is None
    assert t["void volume (ml)"]["this_run"] is None


def test_target_table_uses_table_2_unless_the_data_have_targets():
    rows = [void(-0.5), void(0.5)]
    assert len(report.target_table(rows, True, {"file": "x.csv", "targets": {}})) == 16
    assert len(report.target_table(rows, True, {"file": "x.csv"})) == 16
    assert len(report.target_table(rows, True, DATA)) == len(DATA["targets"])


def test_experiment_text():
    assert report.experiment_text({"experiment_mean": None}) == ""
    row = {"experiment_mean": 0.84, "experiment_sd": 0.03}
    assert report.experiment_text(row) == "0.84 +- 0.03"
    assert report.experiment_text({"experiment_mean": 5.9, "experiment_sd": None}) == "5.9 +- 0"
    band = {"experiment_mean": 0.8, "experiment_sd": None, "experiment_band": [0.75, 0.85]}
    assert report.experiment_text(band) == "0.8 [0.75-0.85]"


# ---------------------------------------------------------------------- timeline
def test_timeline_of_an_obstructed_run():
    rows = [void(-1.0, void_volume_ml=0.84), void(-0.1, void_volume_ml=0.80),
            leaky(0.5), void(0.9, void_volume_ml=0.3), void(9.0, void_volume_ml=0.759),
            void(12.0, void_volume_ml=0.76),
            void(28.0, Q_max_ml_s=0.055, Q_mean_ml_s=0.021)]  # fmt: skip
    tl = report.timeline(rows, obstructed=True)
    assert tl["first_void_after_obstruction_day"] == 0.9
    assert tl["voiding_restored"] is True
    assert tl["void_volume_restored_day"] == 12.0  # 0.76 = 95 % of the last sham void, 0.80
    assert tl["paper"]["void_volume_restored_day"] == 14.0
    assert tl["paper"]["duration_settled_day"] == 28.0
    assert tl["paper"]["flow_fall"] == 0.75
    assert tl["peak_flow_fall_at_4_weeks"] == pytest.approx(1.0 - 0.055 / 0.11)
    assert tl["mean_flow_fall_at_4_weeks"] == pytest.approx(1.0 - 0.021 / 0.07)
    assert report.timeline(rows, obstructed=False) is None
    assert report.restored_day(rows, fraction=1.1) == float("inf")  # none >= 0.88 ml


def test_timeline_of_a_bladder_that_never_voids_again():
    rows = [void(-0.5), leaky(1.0), leaky(28.0)]
    tl = report.timeline(rows)  # obstructed by default
    assert tl["first_void_after_obstruction_day"] is None
    assert tl["voiding_restored"] is False
    assert tl["void_volume_restored_day"] is None
    assert "peak_flow_fall_at_4_weeks" not in tl
    no_sham = report.timeline([leaky(-0.5), void(2.0)])
    assert no_sham["first_void_after_obstruction_day"] == 2.0
    assert no_sham["void_volume_restored_day"] is None


# ---------------------------------------------------------------------- the writer
def _result(obstructed: bool, rows: list[dict]) -> RunResult:
    name = "boo_gf1" if obstructed else "sham"
    sc = replace(scenario.load(ROOT / "scenarios" / f"{name}.toml"), figures=False)
    return RunResult(sc, {"alpha": 1.0}, rows=rows, traces={-1.0: [{"time": 0.0, "P": 1.0}]})


def test_write_results_of_a_sham_run_has_no_timeline_and_no_flow_falls(tmp_path):
    rows = [void(-1.0), void(0.0, void_volume_ml=0.5)]
    out = files.write_results(_result(False, rows), tmp_path / "out")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["timeline"] is None
    assert len(summary["targets"]) == 14
    assert summary["targets"][0]["this_run"] == 0.5
    assert summary["parameters"] == {"alpha": 1.0}
    assert summary["scenario"]["name"] == "sham"
    assert json.loads((out / "traces.json").read_text()) == {"-1.0": [{"time": 0.0, "P": 1.0}]}
    assert files.read_cycles(out / "cycles.csv") == rows


def test_write_results_of_an_obstructed_run_has_its_timeline_and_flow_falls(tmp_path):
    rows = [void(-1.0), leaky(0.5), void(3.0)]
    out = files.write_results(_result(True, rows), tmp_path / "out")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["timeline"]["first_void_after_obstruction_day"] == 3.0
    assert len(summary["targets"]) == 16
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def test_cycles_csv_round_trip(tmp_path):
    rows = [void(1.5) | {"BOOI_class": "obstructed", "BCI_class": ""}, leaky(2.0) | {
        "BOOI_class": "", "BCI_class": "weak"}]  # fmt: skip
    files.write_csv(tmp_path / "c.csv", rows)
    header = (tmp_path / "c.csv").read_text().splitlines()[0]
    assert header.split(",") == list(rows[0])
    back = files.read_cycles(tmp_path / "c.csv")
    assert back == rows and isinstance(back[0]["tau_days"], float)
    files.write_csv(tmp_path / "empty.csv", [])
    assert (tmp_path / "empty.csv").read_text() == ""


def test_versions_name_a_missing_package(monkeypatch):
    from importlib import metadata

    real = metadata.version

    def version(name):
        if name == "matplotlib":
            raise metadata.PackageNotFoundError(name)
        return real(name)

    monkeypatch.setattr(files.metadata, "version", version)
    v = files.versions()
    assert v["matplotlib"] == "not installed"
    assert v["numpy"] == real("numpy") and v["fmpy"] == real("fmpy")
    assert set(v) == {"cmmg-fmu", "python", "pythonfmu", "fmpy", "numpy", "scipy", "matplotlib"}


# ---------------------------------------------------------------------- directories
def dead_pid() -> int:
    proc = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)  # fmt: skip
    return int(proc.stdout)


def test_the_lock_removes_only_the_temporaries_of_dead_processes(tmp_path):
    dead = dead_pid()
    out = tmp_path / "R"
    stale_dir = tmp_path / f".R-{dead}-abc_1234"  # tempfile.mkdtemp's 8 random characters
    live_dir = tmp_path / f".R-{os.getpid()}-def_5678"
    other = tmp_path / f".Rx-{dead}-abc_1234"  # another directory's
    odd = tmp_path / ".R-notapid-abc_1234"
    users = tmp_path / f".R-{dead}-notes"  # the user's: not this program's pattern
    for d in (stale_dir, live_dir, other, odd, users):
        d.mkdir()
    users_file = tmp_path / f".R-{dead}-abcd1234"  # the pattern, but a file
    users_file.write_text("mine\n")
    users_tmp = tmp_path / "R.partial" / f"notes.{dead}.tmp"
    (stale_dir / "cycles.csv").write_text("half\n")
    partial = tmp_path / "R.partial"
    partial.mkdir()
    stale_tmp = partial / f"checkpoint.json.{dead}.tmp"
    live_tmp = partial / f"checkpoint.json.{os.getpid()}.tmp"
    checkpoint = partial / "checkpoint.json"
    for f in (stale_tmp, live_tmp, checkpoint, users_tmp):
        f.write_text("{}")
    files.lock_path(out).write_text("123456789012\n")  # a killed holder's, longer than ours
    with files.result_lock(out) as lock:
        assert lock == tmp_path / ".R.lock"
        assert lock.read_text() == f"{os.getpid()}\n"
        with pytest.raises(files.ResultDirError, match=f"pid {os.getpid()}"):
            with files.result_lock(out):
                pass
    assert not files.lock_path(out).exists()
    assert not stale_dir.exists() and not stale_tmp.exists()
    assert live_dir.exists() and live_tmp.exists() and checkpoint.exists()
    assert other.exists() and odd.exists()
    assert users.exists() and users_file.exists() and users_tmp.exists()
    assert sorted(p.name for p in files.remove_stale_temporaries(out)) == []


def test_check_writable(tmp_path):
    out = tmp_path / "R"
    assert files.check_writable(out, replace=False) == []
    out.mkdir()
    (out / "summary.json").write_text("{}")  # what makes a directory a result
    with pytest.raises(files.ResultDirError, match="pass --force"):
        files.check_writable(out, replace=False)
    assert files.check_writable(out, replace=True) == [
        f"--force will keep the replaced result as {tmp_path / 'R.previous'}"
    ]
    (tmp_path / "R.previous").mkdir()
    (tmp_path / "R.previous" / "summary.json").write_text("{}")
    notes = files.check_writable(out, replace=True)
    assert (
        notes[0] == f"--force will delete the older result {tmp_path / 'R.previous'}"
        and len(notes) == 2
    )
    shutil.rmtree(tmp_path / "R.previous")
    (tmp_path / "R.previous").write_text("x")
    with pytest.raises(files.ResultDirError, match="is not a directory"):
        files.check_writable(out, replace=True)
    link = tmp_path / "L"
    link.symlink_to(out)
    with pytest.raises(files.ResultDirError, match="not a result directory"):
        files.check_writable(link, replace=True)
    (tmp_path / "F").write_text("x")
    with pytest.raises(files.ResultDirError, match="not a result directory"):
        files.check_writable(tmp_path / "F", replace=True)


def test_atomic_directory_replaces_keeps_one_previous_and_cleans_up(tmp_path):
    out = tmp_path / "R"
    with files.atomic_directory(out) as tmp:
        assert tmp.parent == tmp_path and tmp.name.startswith(f".R-{os.getpid()}-")
        (tmp / "a").write_text("1")
        (tmp / "summary.json").write_text("{}")
        assert not out.exists()
    assert (out / "a").read_text() == "1"
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o777 & ~mask
    for text in ("2", "3"):
        with files.atomic_directory(out) as tmp:
            (tmp / "a").write_text(text)
            (tmp / "summary.json").write_text("{}")
    assert (out / "a").read_text() == "3"
    assert (tmp_path / "R.previous" / "a").read_text() == "2"  # one generation kept
    with pytest.raises(RuntimeError, match="boom"):
        with files.atomic_directory(out) as tmp:
            (tmp / "a").write_text("4")
            raise RuntimeError("boom")
    assert (out / "a").read_text() == "3"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["R", "R.previous"]
    with pytest.raises(files.ResultDirError):
        with files.atomic_directory(out, replace=False):
            pass
    assert sorted(p.name for p in tmp_path.iterdir()) == ["R", "R.previous"]


def test_write_failure_is_one_line():
    full = OSError(errno.ENOSPC, "No space left on device", "/x/cycles.csv")
    assert files.write_failure(full, "/x") == (
        "cannot write the results to /x: the disk is full (/x/cycles.csv)"
    )
    ro = OSError(errno.EROFS, "Read-only file system")
    assert files.write_failure(ro, "/x") == (
        "cannot write the results to /x: the file system is read-only"
    )
    assert "permission denied" in files.write_failure(OSError(errno.EACCES, "P"), "/x")
    assert "quota" in files.write_failure(OSError(errno.EDQUOT, "Q"), "/x")
    other = OSError(errno.EIO, "Input/output error")
    assert files.write_failure(other, "/x").endswith(": Input/output error")
    assert files.write_failure(OSError("plain"), "/x").endswith(": plain")
    assert files.backup_path("/a/R") == Path("/a/R.previous")


def test_the_writers_make_the_parent_directories(tmp_path):
    out = tmp_path / "a" / "b" / "R"
    with files.result_lock(out):
        assert files.lock_path(out).parent.is_dir()
    out2 = tmp_path / "c" / "d" / "R"
    with files.atomic_directory(out2) as tmp:
        (tmp / "x").write_text("1")
    assert (out2 / "x").read_text() == "1"


def test_a_directory_that_appeared_during_the_block_is_not_replaced_without_force(tmp_path):
    out = tmp_path / "R"
    with pytest.raises(files.ResultDirError, match="pass --force"):
        with files.atomic_directory(out, replace=False) as tmp:
            (tmp / "x").write_text("new")
            out.mkdir()  # another writer's result, finished meanwhile
            (out / "x").write_text("theirs")
    assert (out / "x").read_text() == "theirs"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["R"]
