"""The G&R master through the real FMU and fmpy: homeostasis, the obstruction response and
the growth hypotheses."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import pytest

from cmmg_fmu import scenario
from cmmg_fmu.cli import main
from cmmg_fmu.gr import master
from cmmg_fmu.results import report
from cmmg_fmu.results.report import void_at
from cmmg_fmu.studies.gr_calibration import restored_day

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
def runs(shipped_runs):
    return shipped_runs  # the session's runs of the shipped scenarios (no traces)


def test_sham_stays_homeostatic_for_8_weeks(runs):
    rows = runs("sham")
    first, at28, last = void_at(rows, 0.0), void_at(rows, 28.0), rows[-1]
    assert last["tau_days"] > 55.0
    assert all(r["phase"] == "void" for r in rows)
    for key in METRICS:  # measured: 2.4e-9 at most (the residual volume); 4x that
        assert at28[key] == pytest.approx(first[key], rel=1e-8), key
        assert last[key] == pytest.approx(first[key], rel=1e-8), key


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


def test_boo_gf1_four_weeks_inside_table2_bands(runs):
    r = void_at(runs("boo_gf1"), 28.0)
    assert abs(r["void_volume_ml"] - 0.82) <= 0.12
    assert abs(r["residual_volume_ml"] - 1.2) <= 0.23
    assert abs(r["void_duration_s"] - 45.0) <= 5.0
    assert abs(r["P_max_Pa"] - 8900.0) <= 640.0
    assert abs(r["P_fill_max_Pa"] - 280.0) <= 70.0
    assert r["R_F_mm"] == pytest.approx(7.8, rel=0.05)  # the paper's model radius (Fig. 18)


def test_boo_gf1_timeline(runs):
    """Section 4.2: leaky first; voiding back within a week; the void volume restored at about
    2 weeks (the calibration target, Table 2's SD of 0.03 ml as tolerance); duration settled
    by 4 weeks; collagen a protective sheath again (fibre stretches below 1) by 4 weeks."""
    rows = runs("boo_gf1")
    voids = [r for r in rows if r["phase"] == "void" and r["tau_days"] > 0.0]
    assert 1.0 < voids[0]["tau_days"] < 7.0
    assert restored_day(rows) == pytest.approx(14.0, abs=1.5)
    assert void_at(rows, 14.0)["void_volume_ml"] == pytest.approx(0.84, abs=0.03)
    d2, d4, d5 = (void_at(rows, d)["void_duration_s"] for d in (14.0, 28.0, 35.0))
    assert d2 < 0.8 * d4 and d5 == pytest.approx(d4, rel=0.05)
    r4 = void_at(rows, 28.0)
    assert max(r4[f"lambda_c_{layer}_max"] for layer in ("LP", "AD")) < 1.0


def test_committed_calibration_meets_its_targets(runs):
    """The scenario files carry `cmmg calibrate-gr`'s result: it still hits both targets."""
    rows = runs("boo_gf1")
    assert restored_day(rows) == pytest.approx(14.0, abs=1.0)
    assert void_at(rows, 28.0)["void_duration_s"] == pytest.approx(45.0, abs=0.5)


def test_boo_gf1_flow_falls_and_which_one_is_judged(runs):
    """Section 4.2.1's "maximum flow rate ... ~75 %" is judged on the peak-flow fall (decision
    32), with the paper's "approximately" as the band (5 points); the mean-flow fall,
    1 - 12/45 = 73 % from the two fitted durations, stands beside it unjudged and checks the
    fit. The flat active pressure near lambda_m,h makes the peak-flow fall the smaller."""
    falls = report.flow_falls(runs("boo_gf1"))
    assert falls["mean_flow_fall_at_4_weeks"] == pytest.approx(1 - 12 / 45, abs=0.01)
    assert 0.5 < falls["peak_flow_fall_at_4_weeks"] < falls["mean_flow_fall_at_4_weeks"]
    table = {r["quantity"]: r for r in report.target_table(runs("boo_gf1"), True)}
    peak = table["peak flow fall (1)"]
    assert peak["this_run"] == falls["peak_flow_fall_at_4_weeks"]
    assert peak["inside_band"] is (abs(peak["this_run"] - 0.75) <= 0.05)
    assert table["mean flow fall (1)"]["inside_band"] is None


def test_growth_hypotheses_ordering(runs):
    """Section 4.3: same radius; GF2 and GF3 void more than GF1; GF3 needs the most SMC and
    the highest pressure."""
    at4 = {name: void_at(runs(name), 28.0) for name in ("boo_gf1", "boo_gf2", "boo_gf3")}
    radii = [r["R_F_mm"] for r in at4.values()]
    assert max(radii) == pytest.approx(min(radii), rel=0.01)
    for name in ("boo_gf2", "boo_gf3"):
        assert at4[name]["void_volume_ml"] > 1.2 * at4["boo_gf1"]["void_volume_ml"], name
    assert at4["boo_gf3"]["m_smc"] == max(r["m_smc"] for r in at4.values())
    assert at4["boo_gf3"]["P_max_Pa"] == max(r["P_max_Pa"] for r in at4.values())


def test_cmmg_run_writes_results_atomically(bladder_fmu, tmp_path, capsys):
    path = tmp_path / "short.toml"
    text = (ROOT / "scenarios" / "sham.toml").read_text()
    path.write_text(text.replace("days = 56.0", "days = 3.0"))
    out = tmp_path / "results"
    assert main(["run", str(path), "--out", str(out), "--fmu", str(bladder_fmu)]) == 0
    names = {p.name for p in out.iterdir()}
    # the key figures only (3 days: no 4-week row for model_vs_experiment.png); the rest are
    # cmmg figures' (test_run_path.py)
    assert {"cycles.csv", "summary.json", "radius.png", "void_metrics.png"} <= names
    assert not names & {"smc_growth.png", "collagen.png", "pv_loop.png", "uroflow.png"}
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


def test_deobstruction_reverses_smc_growth(runs):
    """P_c and alpha back to sham at 4 weeks: the SMC atrophies and the peak pressure falls
    back towards sham (the radius stays: in this G&R, lambda_Rm cannot shrink while every void
    is triggered at lambda_m_h)."""
    rows = runs("deobstruction")
    before, after = void_at(rows, 27.0), rows[-1]
    assert after["m_smc"] < 0.3 * before["m_smc"]
    assert after["P_max_Pa"] < 0.25 * before["P_max_Pa"]
    assert after["R_F_mm"] == pytest.approx(before["R_F_mm"], rel=1e-3)


def test_severe_obstruction_with_bounded_growth_stays_leaky_to_the_end(runs):
    """P_c = 20 kPa with SMC growth bounded at 10x sham: the bladder never voids again, the
    run reaches its end in the leaky state with finite values, and the summary says so."""
    rows = runs("severe_obstruction")
    after = [r for r in rows if r["tau_days"] > 0.0]
    assert after[-1]["tau_days"] == pytest.approx(56.0, abs=1.0 / 24.0)
    assert {r["phase"] for r in after} == {"leaky"}
    assert all(math.isfinite(v) for r in rows for v in r.values() if isinstance(v, float))
    m = [r["m_smc"] for r in after]
    assert max(m) < 10.0 and m[-1] > 9.9  # approaches the bound from below
    assert report.timeline(rows)["voiding_restored"] is False
    four_weeks = {r["quantity"]: r["this_run"] for r in report.target_table(rows, True)[1::2]}
    assert four_weeks["void volume (ml)"] is None  # no void to report, not a sham one


def test_the_paper_growth_overcomes_the_same_obstruction(bladder_fmu):
    """Without the bound (the paper's Eqs. 20-22) the SMC grows past 10x sham in the leaky
    state and the 20 kPa obstruction is voided against again: the reason for decision 22."""
    sc = load("severe_obstruction", m_smc_max=None, days=40.0)
    rows = master.run(sc, bladder_fmu).rows
    voids = [r for r in rows if r["phase"] == "void" and r["tau_days"] > 0.0]
    assert voids, "expected voiding to return without the SMC bound"
    assert 28.0 < voids[0]["tau_days"] < 40.0
    assert voids[0]["P_max_Pa"] > 20000.0
    leaky = [r for r in rows if r["phase"] == "leaky"]
    assert leaky[-1]["m_smc"] > 10.0


def test_reproduction_report_is_current(shipped_runs):
    """docs/reproduction.md's main section (Table 2, Sections 4.2-4.3 from boo_gf1-3) is what
    the shipped scenarios give now. The runs are the session's (shared with the tests above; in
    this file so that a parallel run, which splits by file, runs them once); the
    variants' section needs six more runs and is regenerated by `cmmg reproduce` only: here
    only its presence is checked."""
    from cmmg_fmu.studies import reproduction

    runs = {name: shipped_runs(name) for name in reproduction.MAIN}
    expected = reproduction.markdown(reproduction.main_section(runs, ROOT / "scenarios"), None)
    committed = (ROOT / "docs" / "reproduction.md").read_text()
    main, _, variants = committed.partition("\n## Variants")
    assert main == expected, "run: cmmg reproduce --out docs"
    for name in reproduction.VARIANTS:
        assert f"| {name} |" in variants, name


def test_the_common_unit_misses_appendix_b_targets(shipped_runs):
    """Decision 20: 7.84 mm is the radius of Table 2's BOO V_F = 0.82 + 1.2 ml, Appendix B's
    target for alpha_c; with the common time unit R_F is 7.98 mm when the volume is restored,
    and the leak's SMC stretch stays 0.05 above lambda_m,h (Appendix B: restored within a
    week), as the reproduction report's rows say."""
    from cmmg_fmu.physics.membrane import radius_from_volume
    from cmmg_fmu.studies import gr_calibration as g

    assert radius_from_volume(2.02e-6) * 1e3 == pytest.approx(g.R_F_RESTORED_MM, abs=0.005)
    rows = shipped_runs("boo_gf1")
    assert g.restored_radius(rows) == pytest.approx(7.984, abs=0.001)
    assert g.leak_stretch(rows) == pytest.approx(1.5503, abs=1e-4)
