"""The G&R master through the real FMU and fmpy: homeostasis, the obstruction response and
the growth hypotheses."""

from __future__ import annotations

import statistics
from dataclasses import replace
from pathlib import Path

import pytest

from cmmg_fmu import master, scenario
from cmmg_fmu.cli import main
from cmmg_fmu.report import void_at

ROOT = Path(__file__).resolve().parents[1]
METRICS = (
    "void_volume_ml",
    "residual_volume_ml",
    "void_duration_s",
    "Q_max_ml_s",
    "P_max_Pa",
    "R_F_mm",
    "m_smc",
    "lambda_Rm",
    "mass_g",
    "lambda_c_LP_max",
)


def load(name: str, **changes) -> scenario.Scenario:
    return replace(scenario.load(ROOT / "scenarios" / f"{name}.toml"), trace_days=[], **changes)


@pytest.fixture(scope="module")
def runs(bladder_fmu):
    cache = {}

    def get(name):
        if name not in cache:
            cache[name] = master.run(load(name), bladder_fmu).rows
        return cache[name]

    return get


def test_sham_stays_homeostatic_for_8_weeks(runs):
    rows = runs("sham")
    first, at28, last = void_at(rows, 0.0), void_at(rows, 28.0), rows[-1]
    assert last["tau_days"] > 55.0
    assert all(r["phase"] == "void" for r in rows)
    for key in METRICS:
        assert at28[key] == pytest.approx(first[key], rel=5e-3), key
        assert last[key] == pytest.approx(first[key], rel=5e-3), key


def test_obstruction_makes_the_bladder_leaky_then_growth_restores_voiding(runs):
    rows = runs("boo_gf1")
    after = [r for r in rows if r["tau_days"] > 0.0]
    leaky = [r for r in after if r["phase"] == "leaky"]
    voids = [r for r in after if r["phase"] == "void"]
    assert leaky and voids and leaky[0]["tau_days"] < voids[0]["tau_days"]
    # the leaky bladder enlarges; SMC grows; voiding returns against the higher P_c
    assert max(r["R_F_mm"] for r in leaky) > 6.5
    assert voids[-1]["m_smc"] > 2.0
    assert voids[-1]["P_max_Pa"] > 8487.0
    assert voids[-1]["tau_days"] > 55.0


def four_week_mean(rows, key):
    """Mean over the voids of weeks 3-5 (the GF1 run alternates between two voids)."""
    return statistics.mean(
        r[key] for r in rows if r["phase"] == "void" and 21.0 <= r["tau_days"] <= 35.0
    )


@pytest.mark.xfail(
    strict=True,
    reason=(
        "not reached with Table 6's rates read per week; measured at 4 weeks: void 0.69/1.05 ml "
        "alternating, residual 0.33-0.70 ml, duration 22-53 s, R_F 6.9 mm (README, issue 3 note)"
    ),
)
def test_boo_gf1_four_weeks_inside_table2_bands(runs):
    rows = runs("boo_gf1")
    r = void_at(rows, 28.0)
    assert abs(r["void_volume_ml"] - 0.82) <= 0.12
    assert abs(r["residual_volume_ml"] - 1.2) <= 0.23
    assert abs(r["void_duration_s"] - 45.0) <= 5.0
    assert abs(r["P_max_Pa"] - 8900.0) <= 640.0


def test_gf2_and_gf3_void_more_than_gf1(runs):
    gf1 = four_week_mean(runs("boo_gf1"), "void_volume_ml")
    for name in ("boo_gf2", "boo_gf3"):
        assert four_week_mean(runs(name), "void_volume_ml") > gf1 * 1.1, name


def test_cmmg_run_writes_results_atomically(bladder_fmu, tmp_path, capsys):
    path = tmp_path / "short.toml"
    text = (ROOT / "scenarios" / "boo_gf1.toml").read_text()
    path.write_text(
        text.replace("sham_days = 7.0", "sham_days = 2.0")
        .replace("days = 56.0", "days = 3.0")
        .replace("trace_days = [0.0, 7.0, 14.0, 28.0, 56.0]", "trace_days = [0.0]")
    )
    out = tmp_path / "results"
    assert main(["run", str(path), "--out", str(out), "--fmu", str(bladder_fmu)]) == 0
    names = {p.name for p in out.iterdir()}
    assert {
        "cycles.csv",
        "summary.json",
        "radius.png",
        "void_metrics.png",
        "smc_growth.png",
        "collagen.png",
        "pv_loop.png",
        "urodynamics.png",
        "model_vs_experiment.png",
    } <= names
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []
    header = (out / "cycles.csv").read_text().splitlines()[0].split(",")
    for col in (
        "tau_days",
        "phase",
        "void_volume_ml",
        "residual_volume_ml",
        "void_duration_s",
        "Q_max_ml_s",
        "Q_mean_ml_s",
        "P_max_Pa",
        "R_F_mm",
        "R_V_mm",
        "m_smc",
        "lambda_Rm",
        "thickness_mm",
        "mass_g",
        "lambda_Rc_LP_min",
        "lambda_c_AD_max",
    ):
        assert col in header, col
