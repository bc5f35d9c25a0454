"""Runs survive interruption and never overwrite finished results."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from fmpy.fmi1 import FMICallException

from cmmg_fmu.physics import micturition

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "boo_gf1.toml"


def short_boo(directory: Path) -> Path:
    """boo_gf1 cut to 2 sham days and 12 obstructed days (leak, restored voiding, the
    production coupling; a sham and a day-7 trace), so that a kill lands mid-run and the
    three runs of a resume test take seconds, not minutes."""
    text = SCENARIO.read_text()
    for old, new in (
        ("sham_days = 7.0", "sham_days = 2.0"),
        ("days = 56.0", "days = 12.0"),
        ("trace_days = [-1.0, 7.0, 14.0, 28.0, 55.0]", "trace_days = [-1.0, 7.0]"),
    ):
        assert old in text, old
        text = text.replace(old, new)
    path = directory / "boo_gf1.toml"
    path.write_text(text)
    return path


def cmmg(*args, **kw):
    return subprocess.run(
        [sys.executable, "-m", "cmmg_fmu.cli", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=600,
        **kw,
    )


@pytest.fixture(scope="module")
def short_scenario(tmp_path_factory) -> Path:
    return short_boo(tmp_path_factory.mktemp("scenario"))


@pytest.fixture(scope="module")
def uninterrupted(bladder_fmu, short_scenario, tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "full"
    done = cmmg("run", short_scenario, "--out", out, "--fmu", bladder_fmu)
    assert done.returncode == 0, done.stderr
    return out


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_killed_run_resumes_to_identical_results(
    bladder_fmu, short_scenario, uninterrupted, tmp_path, sig
):
    out = tmp_path / "killed"
    checkpoint = tmp_path / "killed.partial" / "checkpoint.json"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "cmmg_fmu.cli",
            "run",
            str(short_scenario),
            "--out",
            str(out),
            "--fmu",
            str(bladder_fmu),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while not checkpoint.exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.02)
    assert proc.poll() is None, "the run ended before it could be interrupted"
    os.kill(proc.pid, sig)
    proc.wait(timeout=60)
    assert not out.exists()  # nothing half-written looks finished
    resumed = cmmg("run", short_scenario, "--out", out, "--fmu", bladder_fmu, "--resume")
    assert resumed.returncode == 0, resumed.stderr
    for name in ("cycles.csv", "traces.json"):
        assert (out / name).read_bytes() == (uninterrupted / name).read_bytes(), name
    assert not checkpoint.parent.exists()


def test_existing_results_are_not_overwritten_without_force(
    bladder_fmu, short_scenario, uninterrupted
):
    before = (uninterrupted / "cycles.csv").read_bytes()
    refused = cmmg("run", short_scenario, "--out", uninterrupted, "--fmu", bladder_fmu)
    assert refused.returncode == 2 and "--force" in refused.stderr
    assert (uninterrupted / "cycles.csv").read_bytes() == before


def test_resume_without_checkpoint_is_refused(bladder_fmu, tmp_path):
    refused = cmmg("run", SCENARIO, "--out", tmp_path / "x", "--fmu", bladder_fmu, "--resume")
    assert refused.returncode == 2 and "nothing to resume" in refused.stderr


def test_a_year_of_sham_voids_does_not_drift(make_driver):
    keys = ("volume", "residual", "duration", "Q_max", "P_max", "lambda_V")
    d = make_driver().start()
    d.step(2 * 86400.0)
    reference = {k: d.get(f"last_void.{k}") for k in keys}
    for _ in range(363):
        d.step(86400.0)
    assert d.get("cycle_count") >= 365
    for k in keys:  # measured: 7.4e-14 at most (the void volume), the rest identical
        assert d.get(f"last_void.{k}") == pytest.approx(reference[k], rel=1e-12), k
    d.close()


def test_a_year_of_boo_growth_and_remodelling_stays_finite(bladder_fmu):
    import math
    from dataclasses import replace

    from cmmg_fmu import scenario
    from cmmg_fmu.gr import master

    sc = replace(scenario.load(SCENARIO), trace_days=[], days=365.0)
    rows = master.run(sc, bladder_fmu).rows
    assert rows[-1]["tau_days"] > 360.0
    assert all(math.isfinite(v) for r in rows for v in r.values() if isinstance(v, float))
    assert rows[-1]["void_volume_ml"] == pytest.approx(0.836, rel=0.01)  # still homeostatic


def test_a_failing_cycle_is_an_fmi_error_naming_where(driver, unzipped, monkeypatch):
    """A cycle that cannot finish a step (here: the event-loop guard, lowered and widened so
    that a 10-day step trips it) gives fmi2Error with a message naming the phase and the
    time, and reset makes the instance usable again. The FMU runs its own copy of the
    package, not the host's (docs/engines.md), so the guard is lowered in that copy."""
    driver.start()
    entry = (Path(unzipped) / "resources" / "slavemodule.txt").read_text().strip()
    shipped = sys.modules[f"{entry.removesuffix('_slave')}.physics.micturition"]
    assert shipped is not micturition
    monkeypatch.setattr(shipped, "MAX_TRANSITIONS", 20)
    monkeypatch.setattr(shipped, "STALL_WINDOW", 1e9)  # every event counts as standing still
    with pytest.raises(FMICallException) as err:
        driver.step(10 * 86400.0)
    assert err.value.status == 3  # fmi2Error
    failed = [m for s, m in driver.messages if s == 3]
    assert failed and "IntegrationError" in failed[-1]
    assert "more than 20 events within 1e+09 s at t = " in failed[-1]
    assert "(phase" in failed[-1]
    monkeypatch.undo()
    driver.slave.reset()
    driver.t = 0.0
    driver.start()
    driver.step(2 * 86400.0)
    assert driver.get("cycle_count") == 2
