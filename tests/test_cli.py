"""The command line at its edges: one-line errors with the valid choices, the FMU cache,
shipped scenarios, result permissions, figures that show what the run did."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from scenario_files import scenario_text

from cmmg_fmu.cli import parser
from cmmg_fmu.cosim import fmu_cache
from cmmg_fmu.results import figures
from cmmg_fmu.results.files import atomic_directory
from cmmg_fmu.scenario import shipped

ROOT = Path(__file__).resolve().parents[1]


def cmmg(*args, cwd=None, env=None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "cmmg_fmu.cli", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=cwd,
        env=(env or os.environ) | {"PYTHONPATH": str(ROOT)},
    )


def one_line_error(done: subprocess.CompletedProcess, code: int = 2) -> str:
    assert done.returncode == code, done.stderr
    assert "Traceback" not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    return lines[0]


def test_compare_of_a_missing_directory_is_one_line(tmp_path):
    line = one_line_error(cmmg("compare", tmp_path / "nope", "--out", tmp_path / "c"))
    assert "nope is not a result directory" in line


def test_scenarios_of_a_missing_directory_is_one_line(tmp_path):
    line = one_line_error(cmmg("scenarios", "--dir", tmp_path / "nope"))
    assert "no such directory" in line


def test_an_unknown_scenario_says_where_the_names_are(tmp_path):
    line = one_line_error(cmmg("run", "nosuch", cwd=tmp_path))
    assert line.startswith("cmmg run: nosuch: no such scenario file") and "cmmg scenarios" in line


def test_a_listing_piped_into_a_reader_that_stops_early_says_nothing():
    """``cmmg scenarios | head -1``: the reader closes the pipe; no 'Broken pipe' line."""
    listing = subprocess.Popen(
        [sys.executable, "-m", "cmmg_fmu.cli", "scenarios"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=os.environ | {"PYTHONPATH": str(ROOT)},
    )
    listing.stdout.close()  # as head does after its line: every write now fails with EPIPE
    assert listing.wait(timeout=120) == 1
    assert listing.stderr.read() == b""


def test_an_unknown_model_names_the_valid_ones():
    done = cmmg("build", "--model", "purrr")
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert "'purrr' is not a model; choose one of: all, bladder, linear_urethra" in done.stderr


def test_build_accepts_the_names_scenario_files_use():
    assert parser().parse_args(["build", "--model", "purr"]).model == "purr_urethra"


def test_calibrate_gr_writes_nowhere_unasked():
    with pytest.raises(SystemExit):
        parser().parse_args(["calibrate-gr", "scenarios/boo_gf1.toml"])


def _every_help() -> list[str]:
    top = parser()
    texts = [top.format_help()]
    for action in top._subparsers._group_actions:
        texts += [p.format_help() for p in action.choices.values()]
    return texts


def test_help_texts_have_no_markup():
    for text in _every_help():
        assert "`" not in text, text


def test_result_directories_get_the_normal_permissions(tmp_path):
    old = os.umask(0o022)
    try:
        with atomic_directory(tmp_path / "r") as tmp:
            (tmp / "x").write_text("1")
    finally:
        os.umask(old)
    assert (tmp_path / "r").stat().st_mode & 0o777 == 0o755


def test_the_fmu_cache_reuses_a_build_until_its_inputs_change(tmp_path, monkeypatch):
    monkeypatch.setenv("CMMG_FMU_CACHE", str(tmp_path / "cache"))
    first = fmu_cache.fmu("bladder")
    built = first.stat().st_mtime_ns
    assert fmu_cache.fmu("bladder") == first and first.stat().st_mtime_ns == built  # reused
    assert fmu_cache.fmu("bladder", rebuild=True).stat().st_mtime_ns != built  # --rebuild
    # an edit to anything that goes into the FMU selects another cache directory
    extra = tmp_path / "edited.py"
    extra.write_text("x = 1\n")
    sources = fmu_cache._sources()
    monkeypatch.setattr(fmu_cache, "_sources", lambda: [*sources, extra])
    before = fmu_cache.digest()
    extra.write_text("x = 2\n")
    assert fmu_cache.digest() != before
    assert fmu_cache.cache_dir() != first.parent


def test_the_digest_covers_the_package_subset_and_the_builder():
    # relative to where the packages are imported from: the checkout, or site-packages
    where = Path(fmu_cache.__file__).resolve().parents[2]
    names = {p.resolve().relative_to(where).as_posix() for p in fmu_cache._sources()}
    assert "cmmg_fmu/fmu/bladder_slave.py" in names
    assert "cmmg_fmu/physics/membrane.py" in names
    assert "fmu_build/shim/fmi2_status_shim.c" in names
    assert not any(n.startswith(("cmmg_fmu/cli/", "cmmg_fmu/gr/")) for n in names)


def test_an_installed_package_ships_the_scenarios(tmp_path):
    lib = tmp_path / "lib"
    done = subprocess.run(
        [sys.executable, "setup.py", "-q", "build_py", "--build-lib", str(lib)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert (lib / "cmmg_fmu" / "scenario" / "shipped" / "boo_gf1.toml").is_file()
    assert (lib / "cmmg_fmu" / "scenario" / "shipped" / "data" / "inflow_example.csv").is_file()
    listed = subprocess.run(
        [sys.executable, "-m", "cmmg_fmu.cli", "scenarios"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=os.environ | {"PYTHONPATH": str(lib)},
    )
    assert listed.returncode == 0, listed.stderr
    assert str(lib / "cmmg_fmu" / "scenario" / "shipped") in listed.stdout
    assert "boo_gf1.toml" in listed.stdout


def test_a_shipped_scenario_is_found_by_name_from_anywhere(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for name in ("boo_gf1", "boo_gf1.toml", "scenarios/boo_gf1.toml"):
        assert shipped.resolve(name) == shipped.directory() / "boo_gf1.toml"
    assert shipped.resolve("nope.toml") == Path("nope.toml")


def test_a_trace_day_at_the_end_of_the_run_is_reported(bladder_fmu, tmp_path):
    scenario = tmp_path / "short.toml"
    scenario.write_text(
        scenario_text("short", sham_days=1.0, days=2.0, obstructed=False, trace_days="[0.5, 2.0]")
    )
    done = cmmg("run", scenario, "--out", tmp_path / "r", "--fmu", bladder_fmu)
    assert done.returncode == 0, done.stderr
    assert "no void to trace at or after day 2 (the run ends at day 2)" in done.stdout


# ----------------------------------------------------------------------------- figures
def _rows(spec):
    return [{"tau_days": t, "phase": p, "v": v} for t, p, v in spec]


def test_a_void_metric_line_never_bridges_the_leaky_phase():
    rows = _rows([(-1, "void", 1.0), (0.5, "leaky", 0.0), (3, "leaky", 0.0), (6, "void", 0.3)])
    assert figures.segments(rows, "v", "void") == [([-1], [1.0]), ([6], [0.3])]
    assert figures.leaky_spans(rows) == [(0.5, 6)]


def test_a_flat_series_is_drawn_flat():
    plt = figures._plt()
    fig, ax = plt.subplots()
    v = 0.8359092871844862
    ax.plot([0, 1, 2], [v, v + 2e-16, v - 1e-16])
    ax.axvline(1.0)  # a marker line (axes coordinates 0..1 in y) is not data
    figures.flat_limits(ax)
    lo, hi = ax.get_ylim()
    assert lo == pytest.approx(0.95 * v) and hi == pytest.approx(1.05 * v)
    fig.canvas.draw()
    assert ax.yaxis.get_major_formatter().get_offset() == ""  # no 1e-10+8.359e-1 axis
    plt.close(fig)


def test_calibrate_makes_the_directory_of_its_output(tmp_path):
    out = tmp_path / "new" / "dir" / "params.toml"
    done = cmmg("calibrate", ROOT / "scenarios" / "data" / "sham_rat.toml", "--out", out)
    assert done.returncode == 0, done.stderr
    assert out.is_file()


def test_an_unwritable_output_is_one_line(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    done = cmmg(
        "calibrate", ROOT / "scenarios" / "data" / "sham_rat.toml", "--out", blocker / "p.toml"
    )
    assert str(blocker) in one_line_error(done, code=1)


def test_figures_of_a_missing_run_is_one_line(tmp_path):
    line = one_line_error(cmmg("figures", tmp_path / "nope"))
    assert "is not a result directory of cmmg run" in line
