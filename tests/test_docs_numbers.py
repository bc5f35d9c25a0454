"""Numbers the README and docs quote outside an output block or a generated table (issue 15,
item 5). Each is read from the page and compared, at the rounding the page prints, with what
the code gives today: a parameter set's value, one in-process sham void (milliseconds), one
in-process run of severe_obstruction (a few seconds), or the generated table or output block
the prose restates (so that regenerating the table without the prose fails here). Numbers from
long runs, sweeps and timings are not rerun: the pages quote them as measured once, with the
date, the machine, the load and the command."""

from __future__ import annotations

import re
from dataclasses import replace
from functools import cache
from pathlib import Path

import pytest

from cmmg_fmu import scenario
from cmmg_fmu.gr import master
from cmmg_fmu.parameters import get, read_toml
from cmmg_fmu.physics.appendix_b import active_modulus
from cmmg_fmu.physics.membrane import radius_from_volume, wall_thickness
from cmmg_fmu.results import report
from cmmg_fmu.studies.calibration import calibrate_alpha, sham_void

ROOT = Path(__file__).resolve().parents[1]
ML, MM, DAY = 1e-6, 1e-3, 86400.0
PA_PER_ML_S = 1e6  # Pa.s/m3 per Pa/(ml/s)
CMH2O = 98.0665  # Pa


@cache
def page(name: str) -> str:
    """A page of docs/ (or README.md) with its line breaks and indentation folded to spaces."""
    path = ROOT / name if name == "README.md" else ROOT / "docs" / name
    return " ".join(path.read_text().split())


def quoted(name: str, pattern: str) -> tuple[str, ...]:
    """The numbers that the groups of ``pattern`` match on a page, as printed."""
    m = re.search(pattern, page(name))
    assert m, f"docs/{name} no longer says {pattern!r}: update this test with the page"
    return m.groups()


def assert_rounds_to(value: float, printed: str, slack: float = 0.0) -> None:
    """``value`` (in the page's unit) is what ``printed`` shows: within half a unit of its last
    digit (plus ``slack`` where the value is itself derived from rounded numbers)."""
    digits = len(printed.split(".")[1]) if "." in printed else 0
    half = 0.5 * 10.0**-digits
    assert abs(value - float(printed)) <= half * (1 + 1e-9) + slack, (value, printed)


def table(name: str, marker: str) -> dict[str, list[str]]:
    """A generated table between ``<!-- marker -->`` and ``<!-- /marker -->``: first cell ->
    the other cells."""
    text = (ROOT / "docs" / name).read_text()
    block = text.split(f"<!-- {marker} -->\n", 1)[1].split(f"<!-- /{marker} -->", 1)[0]
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in block.splitlines()[2:]]
    return {r[0]: r[1:] for r in rows}


def markdown_rows(name: str) -> list[list[str]]:
    """Every row of every Markdown table on a page, as cells."""
    lines = (ROOT / "docs" / name).read_text().splitlines()
    return [[c.strip() for c in ln.strip().strip("|").split("|")] for ln in lines if ln[:1] == "|"]


SHAM = get("sham").values()


@cache
def void(**changes) -> object:
    """The second void of the sham bladder with ``changes`` (in-process physics, ~30 ms)."""
    return sham_void({**SHAM, **changes})


# ------------------------------------------------------------------ parameter values quoted


def test_sham_values_quoted_in_results_and_urodynamics():
    r_0, h_0 = quoted("results.md", r"R_0 = (\S+) mm \(R_F / lambda_F\), H_0 = (\S+) mm")
    assert_rounds_to(SHAM["R_0"] / MM, r_0)
    assert_rounds_to(SHAM["H_0"] / MM, h_0)
    fractions = quoted("results.md", r"r_LP/r_DL/r_AD = (\S+)/(\S+)/(\S+) ")
    for key, printed in zip(("r_LP", "r_DL", "r_AD"), fractions, strict=True):
        assert_rounds_to(SHAM[key], printed)
    k_act, p_c = quoted("results.md", r"k_m\^act = (\d+) Pa and P_c = (\d+) Pa from Table 6")
    assert (float(k_act), float(p_c)) == (SHAM["k_act"], SHAM["P_c"])
    (alpha,) = quoted("results.md", r"`cmmg calibrate-alpha` .{0,60}?gives (\d+) Pa/\(ml/s\)")
    assert_rounds_to(SHAM["alpha"] / PA_PER_ML_S, alpha)
    (alpha,) = quoted("model.md", r"2\.2207e10 Pa\.s/m3 = (\d+) Pa/\(ml/s\) for 12 s")
    assert_rounds_to(SHAM["alpha"] / PA_PER_ML_S, alpha)


def test_urodynamics_parameter_table_is_the_shipped_sets():
    """docs/urodynamics.md's sham rat / human_adult_male table against the two sets (the
    shipped human file is checked against its data file by test_urodynamics.py)."""
    human = get("human_adult_male").values()
    rows = {r[0]: r[1:] for r in markdown_rows("urodynamics.md") if len(r) == 3}
    units = {  # row -> (SI per printed unit)
        "Q_in": ML / DAY,
        "R_0": MM,
        "H_0": MM,
        "k_nc": 1.0,
        "k_act": 1.0,
        "P_c": 1.0,
        "alpha": PA_PER_ML_S,
        "V_start": ML,
    }
    for key, unit in units.items():
        for values, cell in zip((SHAM, human), rows[key], strict=True):
            assert_rounds_to(values[key] / unit, cell.split()[0])
    (cm,) = quoted("urodynamics.md", r"\| P_c \| 1450 Pa \| 1341 Pa \((\S+) cmH2O\)")
    assert_rounds_to(human["P_c"] / CMH2O, cm)


def test_female_set_values_quoted():
    female = get("human_adult_female").values()
    alpha, p_c, k_act = quoted(
        "urodynamics.md",
        r"`human_adult_female` \(alpha (\d+) Pa/\(ml/s\), P_c (\d+) Pa, k_act (\d+) Pa;",
    )
    assert_rounds_to(female["alpha"] / PA_PER_ML_S, alpha)
    assert_rounds_to(female["P_c"], p_c)
    assert_rounds_to(female["k_act"], k_act)
    (wall,) = quoted("urodynamics.md", r"the wall at capacity is (\S+) mm against 1\.68")
    lambda_f = female["lambda_Rm"] * female["lambda_m_h"]  # the trigger stretch
    assert_rounds_to(wall_thickness(female["H_0"], lambda_f) / MM, wall)


def test_human_geometry_of_decision_38():
    human = get("human_adult_male").values()
    r_0, h_0, wall, half = quoted(
        "model.md",
        r"R_0 = (\S+) mm, H_0 = (\S+) mm and a wall of (\S+) mm at capacity .{0,200}?"
        r"the model's 1\.50 mm at capacity to (\S+) mm at half of it",
    )
    assert_rounds_to(human["R_0"] / MM, r_0)
    assert_rounds_to(human["H_0"] / MM, h_0)
    lambda_f = human["lambda_Rm"] * human["lambda_m_h"]
    assert_rounds_to(wall_thickness(human["H_0"], lambda_f) / MM, wall)
    assert_rounds_to(wall_thickness(human["H_0"], lambda_f / 2.0 ** (1 / 3)) / MM, half)


def test_urethra_reference_flow_and_pressure():
    """Decision 24: Q_REF, and the pressure at which Eq. 13 passes it."""
    from cmmg_fmu.fmu.urethra_slaves import Q_REF

    q_ref, p_ref = quoted("model.md", r"Q_REF = (\S+) ml/s at the .{0,60}?Q_REF = (\d+) Pa\)")
    assert_rounds_to(Q_REF / ML, q_ref)
    assert_rounds_to(SHAM["P_c"] + SHAM["alpha"] * Q_REF, p_ref)
    (short,) = quoted("cosimulation.md", r"pass the sham peak flow \((\S+) ml/s\)")
    assert_rounds_to(Q_REF / ML, short)


def test_large_bladder_data_file_as_quoted():
    """docs/calibration.md: what scenarios/data/large_bladder.toml holds (test_calibrate.py
    checks that its calibration voids as these data say)."""
    data = read_toml(ROOT / "scenarios/data/large_bladder.toml", ValueError, "data file")
    volume, duration = quoted("calibration.md", r"that voids (\S+) ml in (\d+) s as its data say")
    flat = {k: v for table in data.values() if isinstance(table, dict) for k, v in table.items()}
    flat |= {k: v for k, v in data.items() if not isinstance(v, dict)}
    assert float(volume) == flat["void_volume"]
    assert float(duration) == flat["void_duration"]


def test_shipped_time_units_and_obstruction_of_decision_20():
    claim = (
        "every shipped scenario gives 33.41, except the `boo_gf*_per_month.toml` variants, 30, "
        "and `human_boo.toml`, 100"
    )
    assert claim in page("model.md")
    for path in sorted((ROOT / "scenarios").glob("*.toml")):
        expected = (
            30.0 if "_per_month" in path.name else 100.0 if path.stem == "human_boo" else 33.41
        )
        assert scenario.load(path).time_unit_days == expected, path.name
    obstruction = scenario.load(ROOT / "scenarios" / "boo_gf1.toml").obstruction
    (alpha,) = quoted(
        "results.md", r"alpha_BOO = (\d+) Pa/\(ml/s\) so that the 4-week void lasts 45 s"
    )
    assert_rounds_to(obstruction["alpha"] / PA_PER_ML_S, alpha)
    (p_c,) = quoted("results.md", r"P_c\^BOO stays at Table 6's (\d+) Pa")
    assert obstruction["P_c"] == float(p_c)


def test_checkpoint_interval_quoted_in_the_quick_start():
    days, seconds = quoted(
        "quickstart.md",
        r"checkpoints its whole state \(the FMU's included\) every (\d+) simulated days .*?"
        r"at most once in (\d+) s of wall time",
    )
    assert (master.CHECKPOINT_DAYS, master.CHECKPOINT_SECONDS) == (float(days), float(seconds))


def test_default_experiment_quoted_in_fmi_notes():
    from cmmg_fmu.fmu.bladder_slave import CMMGBladder

    stop, step = quoted("fmi.md", r"a DefaultExperiment \(two sham cycles, (\d+) s at (\d+) s\)")
    experiment = CMMGBladder.default_experiment
    assert (experiment.stop_time, experiment.step_size) == (float(stop), float(step))


def test_matrix_peak_of_decision_40():
    """The neo-Hookean matrix's passive pressure ~ 1/lambda - 1/lambda^7 (collagen slack)."""
    at, ratio = quoted("model.md", r"which peaks at lambda = 7\^\(1/6\) = (\S+) at (\S+) times its")
    peak = 7.0 ** (1 / 6)
    lambda_f = SHAM["lambda_Rm"] * SHAM["lambda_m_h"]

    def shape(lam: float) -> float:
        return 1 / lam - 1 / lam**7

    assert_rounds_to(peak, at)
    assert_rounds_to(shape(peak) / shape(lambda_f), ratio)


# ------------------------------------------------------------- one sham void, in-process


def test_sham_void_numbers_of_the_decisions():
    shipped = void()
    (p_fill,) = quoted("model.md", r"k_nc = 1\.17 kPa it gives (\d+) Pa at lambda_F")
    assert_rounds_to(shipped.P_fill_max, p_fill)
    # decision 2, c = 4: the collagen is slack at lambda_F, so the passive pressure there is
    # the matrix's, linear in the prefactor (with c = 4 the bladder leaks before its trigger)
    (c4,) = quoted("model.md", r"`c = 4` is Appendix B as printed \((\S+) kPa\)")
    assert_rounds_to(4.0 * shipped.P_fill_max / 1e3, c4)
    (residual,) = quoted("model.md", r"with folding the bladder empties to (\S+) ml")
    assert_rounds_to(shipped.residual / ML, residual)
    (residual,) = quoted("calibration.md", r"Table 6's value leaves (\S+) ml in our model")
    assert_rounds_to(shipped.residual / ML, residual)
    (ratio,) = quoted("model.md", r"it is (\S+) for the sham void and")
    assert_rounds_to(shipped.Q_max / shipped.Q_mean, ratio)


def test_integrator_tolerance_of_the_numerics_section():
    """docs/model.md, Numerics: rtol 1e-8 instead of the shipped 1e-6 moves the sham void's
    metrics by less than the bound quoted."""
    (rtol, bound) = quoted(
        "model.md", r"at `rtol` = (\S+) \((\S+) changes the sham void's metrics by less than (\S+),"
    )[1:]
    assert SHAM["rtol"] == 1e-6
    shipped, fine = void(), void(rtol=float(rtol))
    for key in ("volume", "residual", "duration", "Q_max", "P_max", "P_fill_max", "lambda_V"):
        assert getattr(fine, key) == pytest.approx(getattr(shipped, key), rel=float(bound)), key


def test_literal_neo_hookean_void_of_decision_1():
    literal = void(membrane_folding=False)
    r_end, left = quoted("model.md", r"our sham void stops at r = (\S+) mm, leaving (\S+) ml")
    assert_rounds_to(radius_from_volume(literal.residual) / MM, r_end)
    assert_rounds_to(literal.residual / ML, left)


def test_table_6_alpha_void_duration():
    table6 = void(alpha=19800.0 * PA_PER_ML_S)
    (d,) = quoted("results.md", r"Table 6 prints 19800, with which our void lasts (\S+) s")
    assert_rounds_to(table6.duration, d)
    (d,) = quoted(
        "model.md", r"Table 6 prints 19800 Pa/\(ml/s\), with which our model voids in (\S+) s"
    )
    assert_rounds_to(table6.duration, d)


def test_appendix_b_active_modulus_of_decision_7():
    """Eq. 25 with P_act^max = 3900 - 300 Pa at lambda_m,h: 5761 Pa with Table 6's rounded
    geometry (R_0 = 3.0 mm, so lambda_F = 5.9 / 3.0), 5605 Pa with ours; with 5605 Pa alpha
    calibrates (brentq through the void, ~0.2 s) to a void with the quoted peak pressure."""
    rounded, ours, p_max, alpha = quoted(
        "model.md",
        r"R_0 = 3\.0 mm: (\d+) Pa, a test\), and gives (\d+) Pa with R_0 = 3\.04 mm\. .{0,80}?"
        r"the peak void pressure is (\d+) Pa and alpha calibrates to (\d+) Pa/\(ml/s\)",
    )
    m = (SHAM["lambda_m_h"], SHAM["lambda_m_min"], SHAM["lambda_m_max"])
    table6 = active_modulus(3600.0, SHAM["H_0"], 3.0e-3, 5.9 / 3.0 / SHAM["lambda_m_h"], *m)
    assert_rounds_to(table6, rounded)
    k_act = active_modulus(3600.0, SHAM["H_0"], SHAM["R_0"], SHAM["lambda_Rm"], *m)
    assert_rounds_to(k_act, ours)
    fitted = calibrate_alpha({**SHAM, "k_act": float(ours)}, 12.0)
    assert_rounds_to(fitted / PA_PER_ML_S, alpha)
    assert_rounds_to(void(k_act=float(ours), alpha=fitted).P_max, p_max)


def test_appendix_b_cut_off_pressure_of_decision_8():
    """Appendix B's P_c: Eq. 25 at S = 1, m = 1 at the voided stretch lambda_V = R_V / R_0,
    written out, for R_V from Table 2's residual volume and for Table 2's R_V."""
    from_residual, r_v_mm, from_r_v = quoted(
        "model.md",
        r"gives (\d+) Pa with R_V from Table 2's residual of 0\.02 ml \(([\d.]+) mm\) and "
        r"(\d+) Pa with Table 2's R_V = 1\.7 mm",
    )
    lam_min, lam_max = SHAM["lambda_m_min"], SHAM["lambda_m_max"]

    def eq25(R_V: float) -> float:
        lam = R_V / SHAM["R_0"]
        lam_m = lam / SHAM["lambda_Rm"]
        shape = (lam_m**4 + lam_m**2) * (lam_m - lam_min) * (lam_max - lam_m)
        return 2.0 * SHAM["H_0"] / (SHAM["R_0"] * lam**3) * SHAM["k_act"] * shape

    R_V = (3.0 * 0.02 * ML / (4.0 * 3.141592653589793)) ** (1.0 / 3.0)
    assert_rounds_to(R_V / MM, r_v_mm)
    assert_rounds_to(eq25(R_V), from_residual)
    assert_rounds_to(eq25(1.7 * MM), from_r_v)


def test_human_voiding_time_prediction():
    """Decision 39: with alpha fitted to Q_max the voiding time is a prediction."""
    human = sham_void(get("human_adult_male").values())
    (d,) = quoted("model.md", r"the voiding time becomes a prediction \((\S+) s against")
    assert_rounds_to(human.duration, d)


# --------------------------------------------- severe_obstruction, one in-process run (~4 s)


def test_severe_obstruction_numbers():
    """Decision 22 and docs/reliability.md: bounded SMC growth at P_c = 20 kPa."""
    sc = scenario.load(ROOT / "scenarios" / "severe_obstruction.toml")
    rows = master.run(sc, None, host="in-process").rows
    four = {r["quantity"]: r["this_run"] for r in report.target_table(rows, True)[1::2]}
    last = rows[-1]
    mass4, mass8, rf4, rf8 = quoted(
        "model.md",
        r"it gives (\S+) g at 4 weeks and (\S+) g at 8, against 0\.35 g .{0,160}?"
        r"\(R_F (\S+) mm at 4 weeks, (\S+) mm at 8\)",
    )
    assert_rounds_to(four["bladder mass (g)"], mass4)
    assert_rounds_to(last["mass_g"], mass8)
    assert_rounds_to(four["filled radius (mm)"], rf4)
    assert_rounds_to(last["R_F_mm"], rf8)
    mass4, rf4, rf8 = quoted(
        "reliability.md",
        r"reports only mass \((\S+) g\) and R_F \((\S+) mm\), .{0,80}?\(R_F (\S+) mm at 8 weeks\)",
    )
    assert_rounds_to(four["bladder mass (g)"], mass4)
    assert_rounds_to(four["filled radius (mm)"], rf4)
    assert_rounds_to(last["R_F_mm"], rf8)


def test_unbounded_growth_overcomes_20_kpa():
    """Decision 22 and docs/reliability.md: without the bound the 20 kPa bladder voids again
    (one in-process run of 40 days, ~4 s)."""
    sc = replace(scenario.load(ROOT / "scenarios" / "severe_obstruction.toml"), m_smc_max=None)
    rows = master.run(replace(sc, days=40.0, trace_days=[]), None, host="in-process").rows
    first = next(r for r in rows if r["phase"] == "void" and r["tau_days"] > 0.0)
    leaky = [r for r in rows if r["phase"] == "leaky"][-1]
    rf, day, fold = quoted(
        "model.md",
        r"at P_c = 20 kPa the leaky bladder \(R_F (\S+) mm\) voids again on day (\d+), "
        r"after m_smc has grown about (\d+)-fold",
    )
    assert int(first["tau_days"]) == int(day)
    assert_rounds_to(leaky["R_F_mm"], rf)
    assert first["m_smc"] == pytest.approx(float(fold), rel=0.1)  # "about"
    day, rf, fold = quoted(
        "reliability.md", r"at 20 kPa on day (\d+) \(R_F = (\S+) mm, SMC about (\d+)x sham;"
    )
    assert int(first["tau_days"]) == int(day)
    assert_rounds_to(leaky["R_F_mm"], rf)
    assert first["m_smc"] == pytest.approx(float(fold), rel=0.1)


# ------------------------------------ prose that restates a generated table or output block


def percent(cell: str) -> float:
    return float(cell.rstrip(" %"))


def run_output_4_weeks() -> dict[str, str]:
    """The 4-week column of `cmmg run scenarios/boo_gf1.toml` as docs/results.md quotes it (an
    output block, rerun and compared by test_docs_outputs.py)."""
    text = (ROOT / "docs" / "results.md").read_text()
    block = text.split("<!-- output: cmmg run scenarios/boo_gf1.toml -->", 1)[1]
    rows = re.findall(r"^  4 weeks  (.+?)\s{2,}(\S+)", block.split("<!-- /output -->")[0], re.M)
    return dict(rows)


def test_benchmark_tables_of_model_md_are_of_todays_boo_gf1():
    """The time-unit and sensitivities tables of docs/model.md are written by benchmarks that
    no test reruns; their shipped-boo_gf1 rows (4-week values by the same rule as the target
    table) must equal what `cmmg run scenarios/boo_gf1.toml` prints today, so that a change of
    the model fails here until the tables are regenerated (benchmarks/time_unit.py,
    benchmarks/sensitivities.py, both with --write-docs)."""
    printed = run_output_4_weeks()
    ours = [
        printed[k]
        for k in (
            "filled radius (mm)",
            "void volume (ml)",
            "residual volume (ml)",
            "void duration (s)",
            "bladder mass (g)",
        )
    ]
    assert table("model.md", "time-unit")["33.41"][2:7] == ours
    shipped = next(
        v for k, v in table("model.md", "sensitivities").items() if k.startswith("shipped")
    )
    assert shipped[3:9] == [
        ours[1],
        ours[2],
        ours[3],
        printed["max void pressure (Pa)"],
        ours[4],
        ours[0],
    ]


def test_the_two_convergence_tables_share_their_production_rows():
    """decision 31's table and the leaky-step table are written by one benchmark run
    (benchmarks/gr_convergence.py --write-docs): the production scheme at 0.5 h is one run."""
    conv, steps = table("model.md", "gr-convergence"), table("model.md", "leaky-step")
    for n in (1, 2, 3):
        assert conv[f"boo_gf{n} production = reference n=5"][:-1] == steps[f"boo_gf{n} 0.5 h"][:-1]


def test_leaky_step_prose_matches_its_table():
    """Decision 19 against the leaky-step table (benchmarks/gr_convergence.py --write-docs)."""
    dev = {k: percent(v[-1]) for k, v in table("model.md", "leaky-step").items() if v[-1] != "-"}
    assert "1 h, the step until the convergence study, is just inside 1 % for GF1" in page(
        "model.md"
    )
    assert 0.8 < dev["boo_gf1 1 h"] < 1.0
    assert "4 h is off by a few per cent" in page("model.md")
    assert 1.5 < dev["boo_gf1 4 h"] < 5.0
    (bound,) = quoted("model.md", r"0\.5 h is within about (\S+) % for all three laws")
    assert max(dev[f"boo_gf{n} 0.5 h"] for n in (1, 2, 3)) <= float(bound) + 0.05


def test_coupling_prose_matches_the_convergence_table():
    """Decision 31 against the gr-convergence table."""
    rows = table("model.md", "gr-convergence")
    dev = {k: percent(v[-1]) for k, v in rows.items() if v[-1] != "-"}
    assert "Per-void (= n = 1) misses by about 4 % for GF2 and GF3" in page("model.md")
    for law in ("gf2", "gf3"):
        assert dev[f"boo_{law} per-void (decision 18)"] == pytest.approx(4.0, abs=0.5)
    assert max(dev[f"boo_gf{n} production = reference n=5"] for n in (1, 2, 3)) < 1.0
    # the 1/n extrapolation of GF2's restoration day from n = 5 and n = 20
    (off,) = quoted("model.md", r"GF2's restoration day with n = 5 is about (\S+) % off")
    n5 = float(rows["boo_gf2 production = reference n=5"][6])
    n20 = float(rows["boo_gf2 reference n=20"][6])
    limit = (20 * n20 - 5 * n5) / 15
    assert_rounds_to(100 * (n5 / limit - 1), off, slack=0.1)


def test_coupling_step_prose_matches_its_table():
    """docs/cosimulation.md against decision 23's table (benchmarks/coupling_step.py
    --write-docs): at 10 ms every metric within 0.1 % but the residual, within 0.2 %."""
    assert (
        "at 10 ms the void is the internal urethra's to within 0.1 % (0.2 % in the residual;"
        in page("cosimulation.md")
    )
    row = [abs(percent(c)) for c in table("model.md", "coupling-step")["10 ms"]]
    *metrics, residual = row
    assert max(metrics) < 0.1 and residual < 0.2


def test_time_unit_prose_matches_its_table():
    """Decision 20: the rows T = 28 and 30 d give the 4-week state within about 1-2 % of the
    fitted unit (columns R_F, void, residual, duration, mass)."""
    rows = table("model.md", "time-unit")
    assert "within about 1-2 % of the fitted unit" in page("model.md")
    fitted = [float(x) for x in rows["33.41"][2:7] if x]
    for t in ("28", "30"):
        for ours, ref in zip([float(x) for x in rows[t][2:7]], fitted, strict=True):
            assert abs(ours / ref - 1) < 0.025, (t, ours, ref)


def test_flow_falls_of_decision_32_match_the_run_output():
    """The peak- and mean-flow falls quoted in decision 32 are those `cmmg run
    scenarios/boo_gf1.toml` prints (the output block of docs/results.md, rerun by
    test_docs_outputs.py), and the 4-week Q_max/Q_mean follows from them and the sham void."""
    peak, mean = quoted(
        "results.md",
        r"4 weeks peak flow fall \(1\) (\S+) (?:inside |OUTSIDE )?"
        r"4 weeks mean flow fall \(1\) (\S+)",
    )
    ratio4, peak_pct, mean_pct = quoted(
        "model.md",
        r"and (\S+) at 4 weeks, so the peak-flow fall \((\d+) %\) is smaller than the "
        r"mean-flow fall \((\d+) %\)",
    )
    assert_rounds_to(100 * float(peak), peak_pct)
    assert_rounds_to(100 * float(mean), mean_pct)
    sham = void()
    derived = sham.Q_max / sham.Q_mean * (1 - float(peak)) / (1 - float(mean))
    assert_rounds_to(derived, ratio4, slack=0.001)  # the block's four digits


def test_table_6_alpha_boo_prose_matches_the_reproduction_variants():
    """Decision 21 and docs/results.md: 4-week voids with Table 6's alpha_BOO, as the variant
    rows of docs/reproduction.md (written by `cmmg reproduce --out docs`) give them."""
    durations = {
        r[-1]: float(r[5].split()[0])
        for r in markdown_rows("reproduction.md")
        if len(r) == 9 and r[1] == "void duration" and r[0] == "Table 2 BOO 4 wk"
    }
    assert "with which our 4-week void lasts over 100 s" in page("results.md")
    assert "GF1's 4-week void lasts over 100 s, while GF3's lasts under 10 s" in page("model.md")
    assert durations["boo_gf1_table6_alpha"] > 100.0
    assert durations["boo_gf3_table6_alpha"] < 10.0


def test_c_host_size():
    """docs/c_host.md and docs/engines.md give the C host's size."""
    lines = len((ROOT / "tests/c_host/cmmg_c_host.c").read_text().splitlines())
    assert "is a C99 file of under 300 lines" in page("c_host.md")
    assert "An FMI 2.0 host in C99 of under 300 lines" in page("engines.md")
    assert lines < 300


def test_episode_counts_restate_the_work_count_block():
    """performance.md's prose on the G&R run restates benchmarks/work_counts.py's output block
    (itself checked by test_docs_outputs): episodes = probes + voids - kept, thrown away =
    probes - kept."""
    voids, probes, kept = map(
        int, quoted("performance.md", r"(\d+) voids; (\d+) probe episodes, (\d+) kept")
    )
    episodes, thrown = map(
        int,
        quoted(
            "performance.md",
            r"\*\*The G&R run\*\*: (\d+) void episodes in pure Python\. (\d+) of them are",
        ),
    )
    assert (episodes, thrown) == (probes + voids - kept, probes - kept)
