"""The parameterisation rules of Appendix B as functions (used by parameter sets and calibration).

Each function is one step of Appendix B; units are SI.
"""

from __future__ import annotations

from .constitutive import g_m
from .membrane import radius_from_volume


def filled_radius(void_volume: float, residual_volume: float) -> float:
    """R_F in m from V_F = V_void + V_res in m3 (Table 1, Appendix B step 1)."""
    return radius_from_volume(void_volume + residual_volume)


def recruitment_from_deposition(
    lambda_F: float, deposition: tuple[float, float, float]
) -> tuple[float, float, float]:
    """Initial (min, mode, max) recruitment stretches from the deposition stretches (Eq. 18).

    ``deposition`` = (lambda_c,h^min, mode, max). The fibre recruited first (lambda_Rc^min)
    is the most stretched at kappa_F, so lambda_Rc^min = lambda_F / lambda_c,h^max, and so on.
    """
    d_min, d_mode, d_max = deposition
    return (lambda_F / d_max, lambda_F / d_mode, lambda_F / d_min)


def smc_recruitment_stretch(lambda_F: float, lambda_m_h: float) -> float:
    """lambda_Rm = lambda_F / lambda_m,h (Appendix B)."""
    return lambda_F / lambda_m_h


def active_modulus(
    P_act_max: float,
    H_0: float,
    R_0: float,
    lambda_Rm: float,
    lambda_m_h: float,
    lambda_m_min: float,
    lambda_m_max: float,
) -> float:
    """k_m^act in Pa such that p_act(lambda_m,h) = P_act^max at S = 1, m = 1 (Eq. 25)."""
    lam = lambda_Rm * lambda_m_h
    shape = g_m(lambda_m_h, lambda_m_min, lambda_m_max)
    return P_act_max * R_0 * lam**3 / (2.0 * H_0 * shape)
