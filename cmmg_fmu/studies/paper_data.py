"""The experimental numbers of Cheng et al. (2022) that the reproduction report tests against,
and the evidence for how to read their "+-" (decision 63).

Tables 3 and 4 list every sample (n = 4 per group) beside the printed mean +- x, so what x is
can be computed: it is the standard error of the mean (SEM), not the standard deviation (SD);
the P values of Section 3.2.1 are those of one-sided Welch t-tests on SEMs (to two digits),
ten times those on SDs. Table 2 (n = 12 per
group) lists no samples; we read its +- as SEM too (same paper, same laboratory, same
notation), so its SD is sqrt(12) = 3.46 times the printed value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from statistics import mean, stdev

#: Table 2: (mean, printed +-) for sham and 4-week BOO, n = 12 rats per group.
TABLE2_N = 12
TABLE2 = {
    "void_volume_ml": ((0.84, 0.03), (0.82, 0.12)),
    "residual_volume_ml": ((0.02, 0.008), (1.2, 0.23)),
    "void_duration_s": ((12.0, 0.4), (45.0, 5.0)),
    "P_fill_max_Pa": ((300.0, 80.0), (280.0, 70.0)),
    "P_max_Pa": ((3900.0, 220.0), (8900.0, 640.0)),
    "mass_g": ((0.11, 0.005), (0.35, 0.041)),
}

#: Tables 3 and 4: the four samples and the printed (mean, +-) of each group.
SAMPLES = {
    "D_0 (mm), Table 3": {
        "sham": ((4.31, 5.05, 4.76, 4.84), (4.74, 0.16)),
        "BOO": ((7.92, 8.40, 9.38, 10.08), (8.95, 0.49)),
    },
    "Y_0 (mm), Table 3": {
        "sham": ((11.10, 10.32, 9.64, 9.36), (10.10, 0.39)),
        "BOO": ((19.14, 17.39, 13.75, 15.35), (16.41, 1.18)),
    },
    "H_0 (mm), Table 3": {
        "sham": ((0.72, 0.71, 0.85, 0.82), (0.78, 0.04)),
        "BOO": ((1.61, 1.53, 1.98, 1.10), (1.56, 0.18)),
    },
    "lambda_R^min LP, Table 4": {
        "sham": ((1.06, 1.21, 1.21, 1.19), (1.17, 0.04)),
        "BOO": ((1.26, 1.30, 1.25, 1.16), (1.27, 0.02)),
    },
    "lambda_R^min DL, Table 4": {
        "sham": ((1.07, 1.12, 1.05, 1.06), (1.08, 0.02)),
        "BOO": ((1.14, 1.14, 1.15, 1.08), (1.13, 0.02)),
    },
    "lambda_F (voiding stretch), Table 4": {
        "sham": ((1.06, 1.04, 1.07, 1.02), (1.05, 0.01)),
        "BOO": ((1.07, 1.03, 1.17, 1.06), (1.05, 0.01)),
    },
}
SAMPLES_N = 4

#: Section 3.2.1's P values for the BOO-sham differences of Table 3.
TABLE3_P = {"D_0 (mm), Table 3": 0.0009, "Y_0 (mm), Table 3": 0.0045, "H_0 (mm), Table 3": 0.01}

#: Table A.7: fitted recruitment stretches (min, mode, max) of the BOO samples B1-B4.
A7_BOO = {
    "LP": ((1.26, 1.30, 1.36), (1.30, 1.35, 1.41), (1.25, 1.47, 1.50), (1.25, 1.35, 1.36)),
    "DL": ((1.14, 1.23, 1.24), (1.14, 1.29, 1.36), (1.15, 1.17, 1.37), (1.08, 1.10, 1.18)),
}

#: Table A.8: deposition stretches (min, mode, max) of the BOO samples as printed (B1-B3; the
#: row of B4 is rebuilt by Section 3.3's rule in ``boo_deposition``).
A8_BOO = {
    "LP": ((0.79, 0.82, 0.85), (0.73, 0.76, 0.80), (0.78, 0.79, 0.94)),
    "DL": ((0.86, 0.87, 0.94), (0.76, 0.80, 0.91), (0.85, 1.00, 1.02)),
}

#: Table 5: mean deposition stretches (min, mode, max) of the BOO bladders.
TABLE5_BOO = {"LP": (0.77, 0.80, 0.86), "DL": (0.84, 0.90, 0.96)}


@dataclass(frozen=True)
class Spread:
    """What the printed +- of one group of Tables 3-4 is: its samples' SD and SEM."""

    quantity: str
    group: str
    printed: float
    sd: float
    sem: float


def spreads() -> list[Spread]:
    """SD and SEM of every group of Tables 3-4 beside its printed +-."""
    out = []
    for quantity, groups in SAMPLES.items():
        for group, (values, (_, printed)) in groups.items():
            sd = stdev(values)
            out.append(Spread(quantity, group, printed, sd, sd / math.sqrt(len(values))))
    return out


def p_values(quantity: str, as_sem: bool) -> float:
    """One-sided Welch t-test P of Table 3's BOO > sham, reading the printed +- as SEM or SD."""
    from scipy.stats import ttest_ind_from_stats

    (m0, e0), (m1, e1) = (SAMPLES[quantity][g][1] for g in ("sham", "BOO"))
    scale = math.sqrt(SAMPLES_N) if as_sem else 1.0
    return float(
        ttest_ind_from_stats(
            m1,
            e1 * scale,
            SAMPLES_N,
            m0,
            e0 * scale,
            SAMPLES_N,
            equal_var=False,
            alternative="greater",
        ).pvalue
    )


def boo_deposition(layer: str) -> list[tuple[float, float, float]]:
    """Deposition stretches (min, mode, max) of B1-B4 by Section 3.3's rule,
    lambda_c,h = lambda_F / lambda_Rc (Table A.7's recruitment, Table 4's lambda_F)."""
    lam_F = SAMPLES["lambda_F (voiding stretch), Table 4"]["BOO"][0]
    return [
        (lam / r_max, lam / r_mode, lam / r_min)
        for lam, (r_min, r_mode, r_max) in zip(lam_F, A7_BOO[layer], strict=True)
    ]


def ratio_band(quantity: str, sd: bool) -> tuple[float, float, float]:
    """BOO / sham ratio of a Table 3 mean, with its band from the two errors (first order):
    the printed SEMs, or with ``sd`` the SDs (SEM x sqrt(n))."""
    (m0, e0), (m1, e1) = (SAMPLES[quantity][g][1] for g in ("sham", "BOO"))
    scale = math.sqrt(SAMPLES_N) if sd else 1.0
    r = m1 / m0
    half = r * scale * math.hypot(e0 / m0, e1 / m1)
    return r, r - half, r + half


def sample_mean(quantity: str, group: str) -> float:
    """Mean of the listed samples (Tables 3-4)."""
    return mean(SAMPLES[quantity][group][0])
