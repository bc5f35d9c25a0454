"""A user's first hour: every ``cmmg`` command's success path run from a folder other than the
checkout (shipped scenarios found wherever cmmg runs, the FMU from the cache), and the
messages a newcomer meets on the way. Long commands run on short scenario variants, said
where they do."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from argparse import Namespace
from pathlib import Path

import pytest

from cmmg_fmu.cli.run import _resume_hint, summary_lines
from cmmg_fmu.cosim import fmu_cache
from cmmg_fmu.parameters import get
from cmmg_fmu.results import report

ROOT = Path(__file__).resolve().parents[1]


def cmmg(*args, cwd: Path, env: dict | None = None) -> subprocess.CompletedProcess:
    """``cmmg ARGS`` in a fresh process started in ``cwd``, this checkout's package imported."""
    return subprocess.run(
        [sys.executable, "-m", "cmmg_fmu.cli", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=1200,
        cwd=cwd,
        env=(env or os.environ) | {"PYTHONPATH": str(ROOT)},
    )


def ok(done: subprocess.CompletedProcess) -> str:
    assert done.returncode == 0, done.stdout + done.stderr
    assert "Traceback" not in done.stderr
    return done.stdout


@pytest.fixture(scope="module")
def elsewhere(tmp_path_factory) -> Path:
    """A working directory outside the checkout, with no scenarios/ beside it."""
    return tmp_path_factory.mktemp("elsewhere")


@pytest.fixture(scope="module")
def finished_run(elsewhere) -> Path:
    """``cmmg run sham_csv_inflow`` (a shipped scenario by name: 3 sham days, a CSV inflow
    at a path relative to the scenario file, the linear urethra FMU) run from elsewhere."""
    printed = ok(cmmg("run", "sham_csv_inflow", "--out", "run", cwd=elsewhere))
    assert printed.splitlines()[0].endswith("results in run")
    return elsewhere / "run"


def test_figures_redraws_every_figure_of_a_finished_run(finished_run, elsewhere):
    for png in finished_run.glob("*.png"):
        png.unlink()
    printed = ok(cmmg("figures", "run", cwd=elsewhere))
    drawn = sorted(p.name for p in finished_run.glob("*.png"))
    assert len(drawn) >= 6
    head, _, names = printed.strip().partition(": ")
    assert head == f"{len(drawn)} figures drawn in run"
    assert sorted(names.split(", ")) == drawn


def test_a_rat_runs_clinical_classes_say_they_are_criteria_for_men(finished_run):
    from cmmg_fmu.results.files import NOT_A_RAT_CLASS, read_cycles

    voids = [r for r in read_cycles(finished_run / "cycles.csv") if r["phase"] == "void"]
    assert voids
    for r in voids:
        for key in ("BOOI_class", "BCI_class"):
            klass = r[key].removesuffix(NOT_A_RAT_CLASS)
            assert r[key].endswith(NOT_A_RAT_CLASS) and klass in {
                "unobstructed", "equivocal", "obstructed", "weak", "normal", "strong"
            }, r[key]  # fmt: skip


def test_reproduce_finds_the_shipped_scenarios_and_uses_the_cached_fmu(elsewhere, tmp_path):
    """GF1-3 at full length (about half a minute of CPU each): from elsewhere, with no
    --dir and no --fmu, and no FMU built outside the cache."""
    temporary = tmp_path / "tmp"
    temporary.mkdir()
    env = os.environ | {"TMPDIR": str(temporary)}
    printed = ok(cmmg("reproduce", "--out", "rep", "--no-variants", cwd=elsewhere, env=env))
    assert "wrote rep/reproduction.md and rep/reproduction.png" in printed
    assert (elsewhere / "rep" / "reproduction.md").stat().st_size > 1000
    assert (elsewhere / "rep" / "reproduction.png").stat().st_size > 10_000
    assert not list(temporary.glob("cmmg_reproduce_*"))
    assert (fmu_cache.cache_dir() / "CMMGBladder.fmu").is_file()


def test_reproduce_of_a_directory_without_the_scenarios_is_one_line(elsewhere):
    done = cmmg("reproduce", "--out", "rep2", "--dir", "nowhere", "--no-variants", cwd=elsewhere)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.strip() == "cmmg reproduce: --dir nowhere: no boo_gf1.toml"
    assert not (elsewhere / "rep2").exists()


def test_scenarios_lists_the_shipped_files_from_anywhere(elsewhere):
    lines = ok(cmmg("scenarios", cwd=elsewhere)).splitlines()
    assert lines[0].startswith("scenario files in ")
    assert len(lines) - 1 == len(list((ROOT / "scenarios").glob("*.toml")))


def test_build_writes_an_fmu_into_a_relative_directory(elsewhere):
    ok(cmmg("build", "--out", "fmus", "--model", "linear_urethra", cwd=elsewhere))
    assert [p.name for p in (elsewhere / "fmus").glob("*.fmu")] == ["LinearUrethra.fmu"]


def test_sham_writes_where_run_does_and_says_so(elsewhere):
    printed = ok(cmmg("sham", "--days", "0.5", cwd=elsewhere))  # before the first void
    assert printed.splitlines() == [
        "0 voids in 0.5 days: the sham bladder voids about once a day (give --days 2 or more)",
        "results in results/sham",  # as docs/results.md shows
    ]
    assert (elsewhere / "results" / "sham" / "voids.csv").is_file()


def test_compare_draws_two_runs(finished_run, elsewhere):
    printed = ok(cmmg("compare", "run", "run", "--out", "cmp", cwd=elsewhere))
    assert printed.strip() == "figure written to cmp/growth_laws.png"
    assert (elsewhere / "cmp" / "growth_laws.png").stat().st_size > 10_000


def test_export_ssp_writes_the_package(elsewhere):
    ok(cmmg("export-ssp", "--out", "system.ssp", cwd=elsewhere))
    assert (elsewhere / "system.ssp").stat().st_size > 10_000


def test_calibrate_explains_its_three_alphas(elsewhere):
    data = ROOT / "scenarios" / "data" / "sham_rat.toml"
    printed = ok(cmmg("calibrate", data, "--out", "p.toml", cwd=elsewhere))
    fitted = float(re.search(r"\n  alpha +(\S+) Pa.s/m3", printed)[1])
    line = next(x for x in printed.splitlines() if x.startswith("alpha: "))
    assert f"{fitted:.5g} Pa.s/m3 is fitted here" in line
    assert "Table 6 prints 1.98e+10" in line
    assert f"the shipped sham set uses {get('sham').value('alpha'):.6g}" in line
    assert "decision 9" in line
    # the matrix prefactor c of sigma_nc is named, not a bare "1" inside the formula
    assert "P_fill = 2 H0 / (R0 lam^3) * c k_nc lam^2 (1 - lam^-6), c = 1 (decision 2)" in printed
    assert (elsewhere / "p.toml").is_file()


def test_calibrate_alpha_from_anywhere(elsewhere):
    printed = ok(cmmg("calibrate-alpha", cwd=elsewhere))
    assert float(re.match(r"alpha = (\S+) Pa.s/m3", printed)[1]) == pytest.approx(
        get("sham").value("alpha"), rel=1e-4
    )


def test_a_copied_scenario_says_where_it_looked_for_its_csv(elsewhere):
    shutil.copy(ROOT / "scenarios" / "sham_csv_inflow.toml", elsewhere / "mine.toml")
    done = cmmg("run", "mine.toml", "--out", "mine", cwd=elsewhere)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    looked = elsewhere.resolve() / "data" / "inflow_example.csv"
    assert done.stderr.strip() == (
        "cmmg run: mine.toml: inflow.csv = 'data/inflow_example.csv' (relative to the "
        f"scenario file): {looked}: cannot be read (No such file or directory)"
    )


def test_sensitivity_of_a_folder_that_is_no_sweep_is_a_usage_error(elsewhere):
    done = cmmg("sensitivity", "nope", cwd=elsewhere)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.strip() == (
        "cmmg sensitivity: nope is not the directory of a cmmg sweep (no sweep.json)"
    )


@pytest.mark.parametrize("command", ["figures", "calibrate", "reproduce"])
def test_help_describes_the_command(command, elsewhere):
    printed = ok(cmmg(command, "--help", cwd=elsewhere))
    description = printed.split("\n\n")[1]
    assert not description.startswith(("positional", "options")), printed
    assert len(description.split()) >= 20
    if command == "reproduce":
        assert "s of CPU" in description and "nine runs take about" in description


def test_a_stop_before_the_first_checkpoint_keeps_the_out_flag(tmp_path):
    args = Namespace(scenario="boo_gf1", out=str(tmp_path / "mine"))
    assert _resume_hint(args) == (
        f"no checkpoint was written yet; start again with: cmmg run boo_gf1 --out {args.out}"
    )


def test_summary_columns_stay_aligned_for_long_labels():
    def row(when, quantity, value):
        return {"when": when, "quantity": quantity, "this_run": value, "inside_band": True,
                "experiment_mean": 1.0, "experiment_sd": 0.1}  # fmt: skip

    table = [
        row("tau = 0", "void volume (ml)", 0.8359),
        row("days 0 to 7 (31 voids)", "wall thickness at capacity (mm)", 1.499),
        row("4 weeks", "voids per 24 h", 6.0),
    ]
    lines = summary_lines(table, report.experiment_text)
    starts = {line.index("+-") for line in lines}
    assert len(starts) == 1, lines
    assert len({line.index("inside") for line in lines}) == 1, lines
