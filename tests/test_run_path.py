"""``cmmg run``'s result handling observed from outside (issue 17): a resume that carries
the checkpoint over instead of re-running, ``--force`` that keeps ``DIR.previous``, results
that appear only complete, and every file read back (summary.json's scenario, parameters,
versions, targets and timeline; the figures)."""

from __future__ import annotations

import csv
import json
import os
import platform
import shutil
import signal
import subprocess
import sys
import tomllib
from importlib import metadata
from pathlib import Path

import pytest
from scenario_files import checkpoint_rows, rewrite_checkpoint_rows

from cmmg_fmu import __version__, scenario
from cmmg_fmu.cli import main
from cmmg_fmu.gr import master
from cmmg_fmu.parameters import get

ROOT = Path(__file__).resolve().parents[1]
FIGURES = (
    "radius.png",
    "void_metrics.png",
    "smc_growth.png",
    "collagen.png",
    "pv_loop.png",
    "urodynamics.png",
    "pressure_flow.png",
    "uroflow.png",
    "pressure_flow_ics.png",
    "bladder_diary.png",
)  # no model_vs_experiment.png: the 8-day run has no 4-week row to compare


def short_boo(tmp_path: Path, figures: bool = False) -> Path:
    """boo_gf1 for 2 sham days and 8 obstructed days (voiding returns on day ~6)."""
    data = tomllib.loads((ROOT / "scenarios" / "boo_gf1.toml").read_text())
    lines = ['name = "short_boo"\nparameter_set = "sham"\n']
    lines.append("[protocol]\nsham_days = 2.0\ndays = 8.0\n")
    for table in ("obstruction", "growth"):
        lines.append(f"[{table}]\n" + "".join(f"{k} = {v!r}\n" for k, v in data[table].items()))
    lines.append(
        f"[output]\ntrace_days = [-1.0, 7.0]\nfigures = {'true' if figures else 'false'}\n"
    )
    path = tmp_path / "short_boo.toml"
    path.write_text("\n".join(lines).replace("'", '"'))
    return path


def read_rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def reference(bladder_fmu, tmp_path_factory):
    """An uninterrupted run through the CLI, with figures: (scenario file, result dir)."""
    tmp = tmp_path_factory.mktemp("reference")
    path = short_boo(tmp, figures=True)
    out = tmp / "out"
    assert main(["run", str(path), "--out", str(out), "--fmu", str(bladder_fmu)]) == 0
    return path, out


def test_resume_carries_the_checkpoint_over(bladder_fmu, reference, tmp_path, monkeypatch):
    """A checkpoint whose earlier rows were altered: the resumed run keeps them (it did not
    re-run that part) and computes the rest as the uninterrupted run did. Checkpoints every
    2 simulated days whatever the wall time, so that the last one falls in the obstruction."""
    monkeypatch.setattr(master, "CHECKPOINT_SECONDS", 0.0)
    path, uninterrupted = reference
    out = tmp_path / "out"
    checkpoint = tmp_path / "out.partial" / "checkpoint.json"
    checkpoint.parent.mkdir()
    master.run(scenario.load(path), bladder_fmu, checkpoint=checkpoint)  # leaves the last one
    data = json.loads(checkpoint.read_text())
    t_checkpoint = data["t"] / 86400.0 - 2.0  # tau, days
    assert 4.0 < t_checkpoint < 8.0
    saved = checkpoint_rows(checkpoint)
    n_before = len(saved)
    for row in saved:
        row["void_volume_ml"] = 123.456  # a value no run computes
    rewrite_checkpoint_rows(checkpoint, saved)  # an edit the checksums accept

    assert main(["run", str(path), "--out", str(out), "--fmu", str(bladder_fmu), "--resume"]) == 0
    resumed, full = read_rows(out / "cycles.csv"), read_rows(uninterrupted / "cycles.csv")
    assert len(resumed) == len(full)
    assert [r["void_volume_ml"] for r in resumed[:n_before]] == ["123.456"] * n_before
    assert resumed[n_before:] == full[n_before:]  # the part after the checkpoint, re-run
    assert any(r["phase"] == "void" for r in resumed[n_before:])
    assert not checkpoint.parent.exists()


def test_resume_refuses_another_scenarios_checkpoint(bladder_fmu, reference, tmp_path):
    path, _ = reference
    checkpoint = tmp_path / "out.partial" / "checkpoint.json"
    checkpoint.parent.mkdir()
    master.run(scenario.load(path), bladder_fmu, checkpoint=checkpoint)
    data = json.loads(checkpoint.read_text())
    data["scenario"]["beta_m"] = 4.0
    data["checksum"] = master.checkpoint_checksum(data)  # refused for its scenario alone
    checkpoint.write_text(json.dumps(data))
    argv = ["run", str(path), "--out", str(tmp_path / "out"), "--fmu", str(bladder_fmu)]
    assert main([*argv, "--resume"]) == 2
    assert not (tmp_path / "out").exists()


def test_force_keeps_the_old_result_as_previous(bladder_fmu, tmp_path):
    path = short_boo(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    (out / "cycles.csv").write_text("old result\n")
    (out / "summary.json").write_text("{}\n")  # what makes it a result --force may replace
    argv = ["run", str(path), "--out", str(out), "--fmu", str(bladder_fmu)]
    assert main(argv) == 2  # refused without --force, untouched
    assert (out / "cycles.csv").read_text() == "old result\n"
    assert not out.with_name("out.previous").exists()
    assert main([*argv, "--force"]) == 0
    assert (out.with_name("out.previous") / "cycles.csv").read_text() == "old result\n"
    first = (out / "cycles.csv").read_bytes()
    assert first.startswith(b"phase,") or b"tau_days" in first.splitlines()[0]
    assert main([*argv, "--force"]) == 0  # a second --force: the first new result is previous
    assert (out.with_name("out.previous") / "cycles.csv").read_bytes() == first
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_a_failure_while_writing_leaves_no_result_and_the_old_one_intact(
    bladder_fmu, tmp_path, monkeypatch
):
    from cmmg_fmu.results import figures

    path = short_boo(tmp_path, figures=True)
    out = tmp_path / "out"
    argv = ["run", str(path), "--out", str(out), "--fmu", str(bladder_fmu)]

    def crash(result, directory, *pool_and_names):
        assert (Path(directory) / "cycles.csv").exists()  # written, not yet in place
        raise OSError("disk full (simulated)")

    monkeypatch.setattr(figures, "run_figures", crash)
    assert main(argv) == 1  # a failed write is one line, rc 1 (issue 13)
    assert not out.exists()
    out.mkdir()
    (out / "cycles.csv").write_text("old result\n")
    (out / "summary.json").write_text("{}\n")  # what makes it a result --force may replace
    assert main([*argv, "--force"]) == 1
    assert (out / "cycles.csv").read_text() == "old result\n"
    assert not out.with_name("out.previous").exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


KILL_WHILE_WRITING = """
import os, signal, sys
from cmmg_fmu.results import figures
from cmmg_fmu.cli import main

def killed(result, directory, *rest):  # the process dies with the tables written, figures not
    os.kill(os.getpid(), signal.SIGKILL)

figures.run_figures = killed
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize("existing", [False, True])
def test_a_run_killed_while_writing_leaves_nothing_that_looks_finished(
    bladder_fmu, tmp_path, existing
):
    """Seen from another process: SIGKILL in the middle of writing the results."""
    path = short_boo(tmp_path, figures=True)
    out = tmp_path / "out"
    if existing:
        out.mkdir()
        (out / "cycles.csv").write_text("old result\n")
        (out / "summary.json").write_text("{}\n")  # a result: --force may replace it
    argv = ["run", str(path), "--out", str(out), "--fmu", str(bladder_fmu), "--force"]
    proc = subprocess.run(
        [sys.executable, "-c", KILL_WHILE_WRITING, *argv], capture_output=True, timeout=300
    )
    assert proc.returncode == -signal.SIGKILL, proc.stderr[-2000:]
    if existing:
        assert sorted(os.listdir(out)) == ["cycles.csv", "summary.json"]
        assert (out / "cycles.csv").read_text() == "old result\n"
    else:
        assert not out.exists()
    assert not out.with_name("out.previous").exists()


def test_every_file_of_a_run_reads_back(reference):
    path, out = reference
    sc = scenario.load(path)
    rows = read_rows(out / "cycles.csv")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scenario"] == json.loads(json.dumps(sc.to_dict()))
    sham = get("sham").values()
    assert summary["parameters"]["alpha"] == sham["alpha"]
    assert summary["parameters"]["R_0"] == sham["R_0"]
    versions = summary["versions"]
    assert versions["cmmg-fmu"] == __version__
    assert versions["python"] == platform.python_version()
    for package in ("fmpy", "pythonfmu", "numpy", "scipy", "matplotlib"):
        assert versions[package] == metadata.version(package), package

    # the target table: 7 quantities at tau = 0 and at 4 weeks, plus the peak- and mean-flow
    # falls (decision 32), from cycles.csv
    voids = [r for r in rows if r["phase"] == "void"]
    sham_voids = [r for r in voids if float(r["tau_days"]) <= 0.0]
    after = [r for r in voids if float(r["tau_days"]) > 0.0]
    assert len(sham_voids) == 2 and after
    targets = {(t["when"], t["quantity"]): t for t in summary["targets"]}
    assert len(targets) == 16
    t0 = targets["tau = 0", "void duration (s)"]
    assert t0["this_run"] == pytest.approx(float(sham_voids[-1]["void_duration_s"]), rel=1e-12)
    assert (t0["experiment_mean"], t0["experiment_sd"]) == (12.0, 0.4)  # Table 2
    assert t0["inside_band"] == (abs(t0["this_run"] - 12.0) <= 0.4)
    t4 = targets["4 weeks", "residual volume (ml)"]  # the run ends on day 8: no 4-week row
    assert t4["this_run"] is None and t4["inside_band"] is None
    assert (t4["experiment_mean"], t4["experiment_sd"]) == (1.2, 0.23)
    assert targets["4 weeks", "mean flow fall (1)"]["this_run"] is None

    timeline = summary["timeline"]
    assert timeline["voiding_restored"] is True
    assert timeline["first_void_after_obstruction_day"] == pytest.approx(
        float(after[0]["tau_days"]), rel=1e-12
    )
    assert timeline["paper"]["void_volume_restored_day"] == 14.0
    # the run ends on day 8: no 4-week void, so no flow fall is reported (issue 13)
    assert "peak_flow_fall_at_4_weeks" not in timeline

    traces = json.loads((out / "traces.json").read_text())
    assert sorted(map(float, traces)) == [-1.0, 7.0]
    drawn = sorted(p.name for p in out.glob("*.png"))
    assert drawn == ["radius.png", "void_metrics.png"]  # the key ones of an 8-day run
    for png in drawn:
        assert_nontrivial_png(out / png)


TRACE_HEADER = ["day [d]", "t [s]", "P [Pa]", "Q [m3/s]", "V [m3]", "S [1]", "phase"]
VOIDING, LEAKING = 2, 4  # the FMU's phase codes (cmmg_fmu.fmu.interface.PHASES)


def test_traces_csv_is_traces_json_as_one_table(reference):
    _, out = reference
    traces = json.loads((out / "traces.json").read_text())
    with open(out / "traces.csv", newline="") as f:
        header, *rows = list(csv.reader(f))
    assert header == TRACE_HEADER
    expected = [
        [float(day), s["time"], s["P"], s["Q"], s["V"], s["S"], s["phase"]]
        for day in sorted(traces, key=float)
        for s in traces[day]
    ]
    assert [[float(x) for x in row] for row in rows] == expected  # bit for bit
    for day in (-1.0, 7.0):  # each trace holds its void: flow only while voiding (or leaking)
        trace = [r for r in expected if r[0] == day]
        # a relaxation starts at the flow stop, where Eq. 13 leaves a flow of rounding size
        flowing = 1e-9 * max(r[3] for r in trace)
        assert any(r[6] == VOIDING and r[3] > flowing for r in trace)
        assert all(r[6] in (VOIDING, LEAKING) for r in trace if r[3] > flowing)


def test_the_docs_lines_read_traces_csv(reference):
    """Each one-line reader of docs/quickstart.md gives the file's numbers."""
    import fmpy.util
    import numpy
    import pandas

    _, out = reference
    page = (ROOT / "docs" / "quickstart.md").read_text()
    label = "runs these lines on a run's traces.csv -->\n```python\n"
    block = page.split(label, 1)[1].split("```", 1)[0]
    lines = [line.split("  #")[0] for line in block.splitlines()]
    assert len(lines) == 3
    with open(out / "traces.csv", newline="") as f:
        rows = [[float(x) for x in row] for row in list(csv.reader(f))[1:]]
    columns = list(zip(*rows, strict=True))
    modules = {"pandas": pandas, "numpy": numpy, "fmpy": fmpy}
    for line in lines:
        code = line.replace('"results/boo_gf1/traces.csv"', repr(str(out / "traces.csv")))
        scope: dict = {}
        exec(code, modules, scope)
        table = scope["traces"]
        names = list(table.columns) if hasattr(table, "columns") else list(table.dtype.names)
        assert len(names) == len(TRACE_HEADER), line
        for name, column in zip(names, columns, strict=True):
            assert list(map(float, table[name])) == list(column), (line, name)


def test_cmmg_figures_draws_the_rest(reference, tmp_path, capsys):
    """Every figure from the files of a finished run, the key ones drawn again."""
    _, out = reference
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    assert main(["figures", str(copy)]) == 0
    assert capsys.readouterr().out.startswith(f"{len(FIGURES)} figures drawn in {copy}: ")
    for png in FIGURES:
        assert_nontrivial_png(copy / png)


def assert_nontrivial_png(path: Path, min_bytes: int = 10_000) -> None:
    """A PNG file of real size whose pixels are not all one colour."""
    import matplotlib.image

    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path.name
    assert len(data) > min_bytes, (path.name, len(data))
    pixels = matplotlib.image.imread(path)
    assert pixels.shape[0] > 200 and pixels.shape[1] > 200, path.name
    assert pixels[..., :3].std() > 0.01, path.name  # not blank
