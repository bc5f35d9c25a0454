"""Every figure of every shipped scenario, drawn from a short run of it: its texts fit in the
canvas (extents from matplotlib's renderer), its legends and notes write no "0.0" for a
nonzero quantity, a rat's titles may cite the paper's figures and a human's do not, and a
homeostatic series is drawn flat and said to be constant.

Short runs: at most 2 sham days and 8 days after them (a release moved to day 5 so that it
falls inside), in-process unless the scenario couples a urethra or inflow FMU; the figures
do not depend on the host (test_inprocess.py holds the rows equal)."""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import matplotlib
import pytest

from cmmg_fmu import scenario
from cmmg_fmu.gr import master
from cmmg_fmu.results import figures, urodynamics_figures
from cmmg_fmu.results.figures import is_rat

matplotlib.use("Agg")

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted(p.stem for p in (ROOT / "scenarios").glob("*.toml"))
#: a "0.0" standing alone: a number rounded away (tick labels excluded, where 0.0 is an axis)
ROUNDED_AWAY = re.compile(r"(?<![\d.])-?0\.0(?![\d])")
#: the paper's figure numbers in a title
CITES = re.compile(r"Figs?\. \d")


def short(sc: scenario.Scenario) -> scenario.Scenario:
    days = min(sc.days, 8.0)
    release = None if sc.release_day is None else 5.0
    traces = [d for d in sc.trace_days if -min(sc.sham_days, 2.0) < d < days] or [days - 1.0]
    return replace(
        sc, sham_days=min(sc.sham_days, 2.0), days=days, release_day=release, trace_days=traces,
        obstruction_steps=[s for s in sc.obstruction_steps if s[0] < days],
    )  # fmt: skip


def texts(fig) -> list:
    """The visible, non-empty texts of a figure that are not tick labels."""
    ticks = {id(t) for ax in fig.axes for t in ax.get_xticklabels() + ax.get_yticklabels()}
    return [
        t
        for t in fig.findobj(matplotlib.text.Text)
        if t.get_visible() and t.get_text().strip() and id(t) not in ticks
    ]


def problems(fig, name: str) -> list[str]:
    """What does not fit, and numbers rounded to zero, in one drawn figure."""
    renderer = fig.canvas.get_renderer()
    canvas = fig.bbox
    found = []
    # each axes' tight box holds what it draws (tick labels in view, labels, legend)
    boxes = [(f"axes {ax.get_title() or ax.get_ylabel()!r}", ax.get_tightbbox(renderer))
             for ax in fig.axes if ax.get_visible()]  # fmt: skip
    boxes += [(repr(t.get_text()), t.get_window_extent(renderer)) for t in texts(fig)]
    for what, box in boxes:
        if (
            box.x0 < canvas.x0 - 1
            or box.x1 > canvas.x1 + 1
            or box.y0 < canvas.y0 - 1
            or (box.y1 > canvas.y1 + 1)
        ):
            found.append(f"{name}: outside the canvas: {what}")
    for t in texts(fig):
        if ROUNDED_AWAY.search(t.get_text()):
            found.append(f"{name}: rounded to zero: {t.get_text()!r}")
    return found


@pytest.fixture
def drawn(monkeypatch):
    """Every figure saved during the test: (file name, its texts, its problems)."""
    seen = []

    def save(fig, path):
        fig.canvas.draw()
        seen.append((Path(path).name, [t.get_text() for t in texts(fig)], problems(fig, path.name)))
        matplotlib.pyplot.close(fig)
        return path

    monkeypatch.setattr(figures, "_save", save)
    monkeypatch.setattr(urodynamics_figures, "_save", save)
    return seen


@pytest.mark.parametrize("name", SHIPPED)
def test_every_figure_of_a_shipped_scenario_fits_and_rounds_nothing_away(
    name, outlet_fmus, tmp_path, drawn
):
    sc = short(scenario.load(ROOT / "scenarios" / f"{name}.toml"))
    coupled = sc.urethra is not None or sc.inflow is not None  # in-process has neither
    host = "fmu" if coupled else "in-process"
    result = master.run(sc, outlet_fmus / "CMMGBladder.fmu", host=host)
    written = figures.run_figures(result, tmp_path, names=None)
    assert sorted(written) == sorted(n for n, _, _ in drawn)
    assert {"void_metrics.png", "radius.png", "smc_growth.png", "collagen.png"} <= set(written)
    assert [p for _, _, found in drawn for p in found] == []
    rat = is_rat(result)
    titles = {n: " ".join(t) for n, t, _ in drawn}
    for figure, text in titles.items():
        if not rat:  # the paper's figures are of rats
            assert not CITES.search(text), (figure, text)
    if rat:
        assert CITES.search(titles["void_metrics.png"])
    if "pressure_flow_ics.png" in titles:
        human_zones = "obstructed (BOOI > 40)" in titles["pressure_flow_ics.png"]
        assert human_zones != rat, titles["pressure_flow_ics.png"]


def test_a_homeostatic_series_is_flat_and_says_so(tmp_path, drawn):
    """An m_m that stays at 1 to 1e-5 (as sham.toml's does): its note says to how many digits
    it is constant."""
    rows = [
        {
            "tau_days": d,
            "phase": "void",
            "m_smc": 1.0 - 1e-5 * (d % 2),
            "thickness_mm": 1.0,
            "lambda_Rm": 1.29,
            "lambda_m_F": 1.5,
            "mass_g": 0.11,
        }  # fmt: skip
        for d in range(10)
    ]
    figures.smc_growth(rows, figures.Context(name="flat", obstructed=False), tmp_path / "s.png")
    ((_, text, found),) = drawn
    assert found == []
    assert "constant to 5 significant digits: 0.99999" in text  # a range of 1e-5 of 1
    assert "constant: 1" in text  # the thickness, exactly constant


def test_flat_limits_spans_a_tenth_of_the_value():
    plt = figures._plt()
    fig, ax = plt.subplots()
    ax.plot([0, 1, 2], [332.2, 332.5, 332.3])
    figures.flat_limits(ax)
    lo, hi = ax.get_ylim()
    assert hi - lo == pytest.approx(0.1 * 332.5)
    assert (lo + hi) / 2 == pytest.approx(332.35)
    plt.close(fig)


@pytest.mark.parametrize(
    ("value", "text"),
    [(0.0423, "0.0423"), (0.11147, "0.111"), (332.24, "332"), (20.4999, "20.5"), (1472.4, "1472")],
)
def test_numbers_keep_three_significant_figures(value, text):
    assert figures.number(value) == text
