"""Calibration of the G&R time scale and of alpha_BOO to the paper's timeline (Section 4.2).

Table 6 gives alpha_c = 3.6, alpha_m = 40, beta_m = 5 without a time unit (decision 20).
We keep those numbers and fit their unit T (days), i.e. all three rates scaled together, so
that the void volume is restored about 2 weeks after the obstruction; then alpha_BOO so that the
void lasts 45 s at 4 weeks (Appendix B: 'determined by matching the experimental voiding
duration'). Both are brentq root-finds through full G&R runs of the real FMU. P_c^BOO stays at
Table 6's 8487 Pa. Everything else at 4 weeks is a prediction, reported against Table 2.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from scipy.optimize import brentq

from ..gr import master
from ..parameters.lab_data import LabData
from ..results.report import restored_day, void_at
from ..scenario import Scenario

RESTORED_DAY = 14.0  # void volume restored at about 2 weeks (Section 4.2)
DURATION_4WK = 45.0  # s, Table 2 BOO


@dataclass
class Fit:
    """The fitted time unit and alpha_BOO, and what the run reaches with them."""

    time_unit_days: float
    alpha_BOO: float
    restored_day: float
    duration_4wk: float
    rows: list[dict]


def _run(sc: Scenario, fmu: Path, unit: float, P_c: float, alpha: float) -> list[dict]:
    """Rows of ``sc`` with the given rates' unit and obstruction (no traces, no figures)."""
    case = replace(
        sc,
        time_unit_days=unit,
        obstruction={"P_c": P_c, "alpha": alpha},
        trace_days=[],
        figures=False,
    )
    return master.run(case, fmu).rows


def fit(
    sc: Scenario,
    fmu: str | Path,
    unit_bracket: tuple[float, float] = (24.0, 48.0),
    alpha_bracket: tuple[float, float] = (3e9, 3e10),
    log=print,
) -> Fit:
    """Fit the rates' time unit, then alpha_BOO (see the module docstring)."""
    if sc.obstruction is None:
        raise ValueError(f"{sc.source}: calibration needs a scenario with an [obstruction]")
    P_c, alpha = sc.obstruction["P_c"], sc.obstruction["alpha"]

    def miss_restored(unit: float) -> float:
        day = restored_day(_run(sc, fmu, unit, P_c, alpha))
        log(f"  time unit {unit:7.3f} d: void volume restored on day {day:.2f}")
        return min(day, 1e3) - RESTORED_DAY

    unit = brentq(miss_restored, *unit_bracket, xtol=0.05)

    def miss_duration(a: float) -> float:
        duration = void_at(_run(sc, fmu, unit, P_c, a), 28.0)["void_duration_s"]
        log(f"  alpha_BOO {a / 1e6:9.1f} Pa/(ml/s): 4-week void lasts {duration:.2f} s")
        return duration - DURATION_4WK

    alpha = brentq(miss_duration, *alpha_bracket, xtol=1e7)
    rows = _run(sc, fmu, unit, P_c, alpha)
    return Fit(unit, alpha, restored_day(rows), void_at(rows, 28.0)["void_duration_s"], rows)


@dataclass
class GroupFit:
    """P_c^BOO, alpha_BOO and the time unit fitted to an obstructed group's data."""

    time_unit_days: float
    P_c: float
    alpha: float
    rows: list[dict]


def fit_group(
    sc: Scenario,
    fmu: str | Path,
    data: LabData,
    time_point_days: float = 28.0,
    rounds: int = 2,
    log=print,
) -> GroupFit:
    """Appendix B for an obstructed group, through full G&R runs.

    P_c^BOO so that the simulated residual at the time point is the measured one (the dynamic
    form of Appendix B's rule, no flow at the voided stretch), alpha_BOO so that the void lasts
    as measured, and the rates' time unit so that the void volume is restored on day 14.
    One brentq per unknown, in turn, ``rounds`` times (each changes the others' optimum a
    little).
    """
    if sc.obstruction is None:
        raise ValueError(f"{sc.source}: calibration needs a scenario with an [obstruction]")
    x = {"unit": sc.time_unit_days, "P_c": sc.obstruction["P_c"], "alpha": sc.obstruction["alpha"]}

    def rows_for(**change) -> list[dict]:
        y = {**x, **change}
        return _run(sc, fmu, y["unit"], y["P_c"], y["alpha"])

    def at_time_point(rows, key):
        return void_at(rows, time_point_days)[key]

    for k in range(rounds):
        x["unit"] = brentq(
            lambda u: min(restored_day(rows_for(unit=u)), 1e3) - RESTORED_DAY,
            0.7 * x["unit"],
            1.4 * x["unit"],
            xtol=0.05,
        )
        x["P_c"] = brentq(
            lambda p: (
                at_time_point(rows_for(P_c=p), "residual_volume_ml") * 1e-6 - data.residual_volume
            ),
            0.8 * x["P_c"],
            1.2 * x["P_c"],
            xtol=1.0,
        )
        x["alpha"] = brentq(
            lambda a: at_time_point(rows_for(alpha=a), "void_duration_s") - data.void_duration,
            0.5 * x["alpha"],
            2.0 * x["alpha"],
            xtol=1e7,
        )
        log(
            f"  round {k + 1}: time unit {x['unit']:.3f} d, P_c^BOO {x['P_c']:.1f} Pa, "
            f"alpha_BOO {x['alpha'] / 1e6:.1f} Pa/(ml/s)"
        )
    return GroupFit(x["unit"], x["P_c"], x["alpha"], rows_for())


# ---------------------------------------------------------------- Appendix B, rate by rate
# The targets by which Appendix B fits each rate on its own (decision 67, which measures them:
# benchmarks/appendix_b.py).

#: Appendix B's target for alpha_c: "the radius matches the experimental value when voiding is
#: restored", the radius of Table 2's BOO V_F = 0.82 + 1.2 ml (mm).
R_F_RESTORED_MM = 7.84
#: Appendix B's target for alpha_m: the SMC stretch restored "within 1 week" (days), read in
#: the leak, within STRETCH_TOL of lambda_m,h (every void is triggered there by construction).
STRETCH_DAY = 7.0
STRETCH_TOL = 0.01
LAMBDA_M_H = 1.5  # Table 6
STRETCH_TARGET = LAMBDA_M_H + STRETCH_TOL


def leak_stretch(rows: list[dict]) -> float:
    """lambda_m of the last leaky state on or before STRETCH_DAY (before voiding returns)."""
    voids = [r["tau_days"] for r in rows if r["phase"] == "void" and r["tau_days"] > 0.0]
    first = voids[0] if voids else float("inf")
    leaky = [
        r for r in rows if r["phase"] == "leaky" and 0.0 < r["tau_days"] <= min(first, STRETCH_DAY)
    ]
    return leaky[-1]["lambda_m_F"] if leaky else float("nan")


def restored_radius(rows: list[dict]) -> float:
    """R_F (mm) of the void on which the void volume is restored."""
    return void_at(rows, restored_day(rows), since=0.0)["R_F_mm"]
