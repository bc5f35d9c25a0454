"""Why Table 6's alpha_BOO cannot give the 45 s void: the Eq. 24 flatness cap (decision 21).

By Eq. 13 the mean of P - P_c over a void is alpha Q_mean = alpha V / t, and it cannot exceed
the peak, P_max - P_c. Near lambda_m,h = 1.5 the active pressure of Eq. 25 is flat (its
stretch factor (lambda_m + 1/lambda_m)(lambda_m - lambda_m^min)(lambda_m^max - lambda_m)
falls by about 5 % from 1.5 to 1.25), so a void that ends at P = P_c^BOO can start only a
few per cent above it: P_max - P_c^BOO is capped near 0.05 P_c^BOO whatever the SMC mass.
Everything here is the in-process physics of the 4-week bladder of a G&R run (its state
frozen at the first void on or after day 28), the same equations as the FMU.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from scipy.optimize import brentq

from .. import parameters
from ..parameters import bladder_from_values
from ..physics.membrane import LAYER_NAMES
from ..physics.micturition import VoidMetrics
from .calibration import sham_void

ML = 1e-6  # m3 per ml
ALPHA_TABLE6 = 22075e6  # Pa.s/m3, Table 6's alpha_BOO
P_PAPER = 9000.0  # Pa, the paper's model at 4 weeks (Sec. 5.1: "around 9 kPa")
T_VOID = 45.0  # s, Table 2's 4-week void duration


def four_week_values(row: dict, P_c: float, alpha: float) -> dict[str, float]:
    """The sham parameter values with the G&R state of ``row`` and the obstruction's outlet,
    started empty at the row's residual volume."""
    v = parameters.get("sham").values()
    for layer in LAYER_NAMES:
        for q in ("min", "mode", "max"):
            v[f"lambda_Rc_{layer}_{q}"] = row[f"lambda_Rc_{layer}_{q}"]
    v |= {"lambda_Rm": row["lambda_Rm"], "m_smc": row["m_smc"], "P_c": P_c, "alpha": alpha}
    v["V_start"] = row["residual_volume_ml"] * ML
    return v


def active_curve(values: dict[str, float], lambdas_m: list[float]) -> list[float]:
    """P(lambda_Rm lambda_m, S = 1) - P_c in Pa at each SMC stretch (Eqs. 23, 25)."""
    b = bladder_from_values(values)
    return [b.pressure(b.lambda_Rm * lm, 1.0) - values["P_c"] for lm in lambdas_m]


def void(values: dict[str, float], **changes: float) -> VoidMetrics:
    """The second void of the frozen bladder (the first from the row's residual volume)."""
    return sham_void({**values, **changes})


def m_smc_for_peak(values: dict[str, float], alpha: float, P_max: float) -> float:
    """The SMC mass density whose void peaks at ``P_max`` Pa with urethral resistance alpha."""
    m = values["m_smc"]
    return brentq(lambda x: void(values, alpha=alpha, m_smc=x).P_max - P_max, m, 1.5 * m,
                  xtol=1e-9)  # fmt: skip


@dataclass(frozen=True)
class Cap:
    """The numbers of decision 21 for one 4-week bladder (SI, durations in s)."""

    peak_excess: float  # Pa, P_max - P_c of the model's own 4-week void
    mean_excess: float  # Pa, alpha Q_mean of that void
    shape: float  # mean / peak excess: the Eq. 24 flatness of this void
    needed_table6: float  # Pa, alpha_Table6 V / 45 s: the mean excess a 45 s void needs
    alpha_cap: float  # Pa.s/m3: the largest alpha a 45 s void allows (mean = peak)
    duration_table6: float  # s: the void with Table 6's alpha, same bladder
    m_smc_9kPa: float  # 1: SMC mass for a 9 kPa peak with Table 6's alpha
    duration_table6_9kPa: float  # s: that void
    volume_table6_9kPa: float  # m3: that void's volume


def cap(row: dict, P_c: float, alpha: float) -> Cap:
    """Decision 21's numbers for the 4-week bladder of ``row`` (outlet P_c, alpha)."""
    values = four_week_values(row, P_c, alpha)
    own = void(values)
    mean_excess = alpha * own.Q_mean
    peak = own.P_max - P_c
    table6 = void(values, alpha=ALPHA_TABLE6)
    m9 = m_smc_for_peak(values, ALPHA_TABLE6, P_PAPER)
    at9 = void(values, alpha=ALPHA_TABLE6, m_smc=m9)
    return Cap(
        peak,
        mean_excess,
        mean_excess / peak,
        ALPHA_TABLE6 * own.volume / T_VOID,
        peak * T_VOID / own.volume,
        table6.duration,
        m9,
        at9.duration,
        at9.volume,
    )


def markdown(c: Cap, P_c: float) -> str:
    a = 1e6  # Pa.s/m3 per Pa/(ml/s)
    return (
        "\n## Decision 21: the Eq. 24 flatness cap on alpha_BOO\n\n"
        "The 4-week bladder of boo_gf1 (its G&R state frozen at the first void on or after "
        "day 28), in-process physics (`cmmg_fmu/studies/flatness.py`, figure "
        "`alpha_boo_cap.png`):\n\n"
        "| quantity | value |\n| --- | --- |\n"
        f"| P_max - P_c^BOO of its void | {c.peak_excess:.0f} Pa |\n"
        f"| mean of P - P_c^BOO over the void, alpha Q_mean | {c.mean_excess:.0f} Pa |\n"
        f"| mean / peak (the flatness of Eq. 24 over this void) | {c.shape:.3f} |\n"
        f"| mean excess a 45 s void needs with Table 6's alpha_BOO | {c.needed_table6:.0f} Pa |\n"
        f"| largest alpha_BOO for a 45 s void (mean = peak) | {c.alpha_cap / a:.0f} Pa/(ml/s) |\n"
        f"| void with Table 6's alpha_BOO, same bladder | {c.duration_table6:.1f} s |\n"
        f"| the same at the paper's 9 kPa peak (m_smc {c.m_smc_9kPa:.3f}) | "
        f"{c.duration_table6_9kPa:.1f} s, {c.volume_table6_9kPa / ML:.3f} ml |\n"
        f"\nP_c^BOO = {P_c:.0f} Pa (Table 6).\n"
    )


def figure(row: dict, P_c: float, alpha: float, path: str | Path) -> None:
    """P(lambda_m, S = 1) - P_c^BOO of the 4-week bladder over the stretches of a void, with
    the mean excess a 45 s void of its volume needs with each alpha_BOO."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    values = four_week_values(row, P_c, alpha)
    own = void(values)
    grid = [1.2 + 0.005 * i for i in range(61)]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(grid, active_curve(values, grid), color="C0", label="P(lambda_m, S = 1) - P_c^BOO")
    for a, name, color in ((ALPHA_TABLE6, "Table 6", "C3"), (alpha, "ours", "C2")):
        need = a * own.volume / T_VOID
        ax.axhline(need, color=color, ls="--", label=f"alpha_BOO {name}: mean excess for 45 s")
    ax.axhline(P_PAPER - P_c, color="0.5", ls=":", label="the paper's 9 kPa peak - P_c^BOO")
    ax.axvline(own.lambda_m_V, color="0.7", lw=0.8, label="end of our 4-week void")
    ax.set_xlabel("SMC stretch lambda_m")
    ax.set_ylabel("pressure above P_c^BOO (Pa)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
