"""The reproduction report's data and rules that need no G&R run: the evidence that the paper's
+- is a SEM (decision 63), Section 3.3's deposition rule against Table A.8, the row kinds
(decision 65) and the headline's count. The rows themselves are regenerated from real runs by
tests/test_master.py::test_reproduction_report_is_current."""

from __future__ import annotations

import math

import pytest

from cmmg_fmu.studies import paper_data, reproduction
from cmmg_fmu.studies.reproduction import Measured, Row, Spec


@pytest.mark.parametrize(
    "quantity", ["D_0 (mm), Table 3", "Y_0 (mm), Table 3", "H_0 (mm), Table 3"]
)
def test_table_3_prints_the_sem_of_its_samples(quantity):
    """Every group of Table 3: the printed +- is the SEM of the four listed samples (to the
    printed digits), half their SD; and its listed mean is the samples' mean."""
    for s in paper_data.spreads():
        if s.quantity == quantity:
            assert s.printed == pytest.approx(s.sem, abs=0.006), s
            assert s.sd == pytest.approx(2.0 * s.sem, rel=1e-12)
            assert abs(s.printed - s.sd) > 0.03, s
    for group in ("sham", "BOO"):
        printed_mean = paper_data.SAMPLES[quantity][group][1][0]
        assert paper_data.sample_mean(quantity, group) == pytest.approx(printed_mean, abs=0.006)


@pytest.mark.parametrize("quantity", sorted(paper_data.TABLE3_P))
def test_section_3_2_1_p_values_are_those_of_sems(quantity):
    """Section 3.2.1's P values are one-sided Welch t-tests with the printed +- as SEM (to the
    two printed digits); read as SD they would be about ten times smaller."""
    printed = paper_data.TABLE3_P[quantity]
    assert paper_data.p_values(quantity, as_sem=True) == pytest.approx(printed, rel=0.02)
    assert paper_data.p_values(quantity, as_sem=False) < printed / 5.0


@pytest.mark.parametrize("layer", ["LP", "DL"])
def test_section_3_3_rule_rebuilds_table_a8(layer):
    """lambda_c,h = lambda_F / lambda_Rc (Sec. 3.3) from Table A.7 and Table 4 gives Table A.8's
    BOO rows within 0.008, the rounding of its two-digit inputs (lambda_F / lambda_Rc with
    both to +-0.005 is uncertain by up to 0.0085 at these values); the rule by which the
    report gives B4's row."""
    rebuilt = paper_data.boo_deposition(layer)
    for printed, ours in zip(paper_data.A8_BOO[layer], rebuilt, strict=False):
        assert ours == pytest.approx(printed, abs=0.008)


def test_every_row_has_a_kind_a_source_and_no_twin():
    """Each spec is one of the four kinds, a fitted row names its parameter, every row says
    where the paper states it, and no (where, quantity) pair appears twice."""
    keys = [(s.where, s.statement) for s in reproduction.SPECS]
    assert len(keys) == len(set(keys))
    for s in reproduction.SPECS:
        assert s.kind in reproduction.KINDS
        assert s.where and s.band
        assert s.kind != "fitted" or s.fitted
    with pytest.raises(ValueError, match="names its parameter"):
        Spec("Table 2", "x", "fitted", "1", "0 to 2", lambda r: 1.0, 0.0, 2.0)
    with pytest.raises(ValueError, match="kind 'guess'"):
        Spec("Table 2", "x", "guess", "1", "0 to 2", lambda r: 1.0, 0.0, 2.0)


def _row(kind: str, inside: bool, inside_sd: bool | None = None) -> Row:
    return Row("w", "s", kind, "p", "b", "m", inside, "sc", inside_sd)


def test_the_headline_counts_predictions_only():
    """Fitted, input and structural rows are listed apart; a prediction whose SD verdict
    differs counts in the SD figure only."""
    rows = [
        _row("prediction", True),
        _row("prediction", False, inside_sd=True),
        _row("prediction", False),
        _row("fitted", True),
        _row("fitted", False),
        _row("input", True),
    ]
    text = reproduction.summary(rows)
    assert text.startswith("1 of 3 main predictions inside their bands (2 of 3 with the SD bands)")
    assert "1 of 2 fitted, 1 of 1 input." in text


def test_a_band_row_judges_its_value_and_its_sd_band():
    """A numeric spec is inside exactly on its band, the SD band gives its own verdict, and a
    miss says by how much, against the nearer edge of the band."""
    spec = Spec("Table 2 BOO 4 wk", "mass", "prediction", "0.35", "b", lambda r: 0.45,
                0.309, 0.391, "g", 0.35, sd=(0.208, 0.492))  # fmt: skip
    row = reproduction.evaluate(spec, {"boo_gf1": []})
    assert (row.inside, row.inside_sd) == (False, True)
    assert row.model == "0.45 g (+15 % from the band)"  # 0.45 / 0.391 - 1
    nan = Spec("x", "y", "prediction", "p", "b", lambda r: Measured(math.nan), 0.0, 1.0)
    assert reproduction.evaluate(nan, {"boo_gf1": []}).inside is None
