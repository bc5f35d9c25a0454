"""Constitutive laws of the CMMG wall (Cheng et al. 2022, Section 2.3 and Eq. 24).

All stresses are Cauchy stresses in Pa for the equibiaxial deformation of the spherical
membrane (tissue stretch ``lam`` in both in-plane directions, 1/lam^2 through the thickness).
Scalar float arithmetic on purpose: these functions sit on the integrator's hot path.
"""

from __future__ import annotations

import math

from .kernel_loader import KERNEL

# Eq. 12 is written once, in the segment kernel, which integrates it (physics/kernel.py).
stimulus_ramp = KERNEL.stimulus_ramp
stimulus_decay = KERNEL.stimulus_decay


def neo_hookean_stress(lam: float, k_nc: float, factor: float = 1.0, folding: bool = True) -> float:
    """Matrix stress sigma_nc = factor * k_nc * lam^2 (1 - lam^-6) in Pa (Eq. 8, Appendix B).

    ``factor`` is the reading of Appendix B's prefactor (decision 2): the printed
    ``4`` gives four times Table 2's filling pressure with Table 6's k_nc; ``2`` is what Eq. 8
    gives for Psi = k (I1 - 3); ``1`` (default) reproduces Table 2's 300 Pa.
    With ``folding`` the membrane carries no compression below lam = 1 (decision 1):
    the wall folds rather than pushing on the urine, so the sham bladder can empty to 0.02 ml.
    """
    if folding and lam < 1.0:
        return 0.0
    return factor * k_nc * lam * lam * (1.0 - lam**-6)


def triangle_pieces(a: float, c: float, b: float) -> tuple[tuple[float, float, float, float], ...]:
    """Linear pieces (lo, hi, p, q) of the triangular density rho(x) = p + q x of Eq. 1."""
    width = b - a
    pieces = []
    if c > a:
        q = 2.0 / (width * (c - a))
        pieces.append((a, c, -q * a, q))
    if b > c:
        q = -2.0 / (width * (b - c))
        pieces.append((c, b, -q * b, q))
    return tuple(pieces)


def collagen_stress(
    lam: float, a: float, c: float, b: float, k_c: float, m_c: float = 1.0
) -> float:
    """Collagen fibre-ensemble stress in Pa, closed form of Eqs. 9-10 with the density of Eq. 1.

    A fibre recruited at x (< lam) carries k_c * lam_c (lam_c - 1), lam_c = lam / x (the Cauchy
    stress lam * dPsi/dlam of Eq. 10). Integrating over the triangle (a = lambda_Rc^min,
    c = mode, b = max) gives logs and rationals; the result is C1 (in fact C2) in lam.
    """
    return ensemble_stress(lam, a, triangle_pieces(a, c, b), m_c * k_c)


def ensemble_stress(lam: float, a: float, pieces: tuple, scale: float) -> float:
    """``collagen_stress`` from the triangle's ``triangle_pieces`` and scale = m_c k_c (Pa),
    which a bladder computes once rather than at every pressure evaluation."""
    if lam <= a:
        return 0.0
    if not pieces:  # a == c == b: every fibre is recruited at a
        lc = lam / a
        return scale * lc * (lc - 1.0)
    total = 0.0
    lam2 = lam * lam
    log_lam_terms = 0.0
    for lo, hi, p, q in pieces:
        if lam <= lo:
            break
        top = hi if lam > hi else lam
        # Antiderivative of (lam^2/x^2 - lam/x)(p + q x):
        #   -p lam^2/x + (q lam^2 - p lam) ln x - q lam x
        log_lam_terms += (q * lam2 - p * lam) * math.log(top / lo)
        total += -p * lam2 * (1.0 / top - 1.0 / lo) - q * lam * (top - lo)
    return scale * (total + log_lam_terms)


def collagen_energy(
    lam: float, a: float, c: float, b: float, k_c: float, m_c: float = 1.0
) -> float:
    """Strain energy of the fibre ensemble in Pa (Eq. 9), by quadrature-free closed form.

    Used by tests to check ``collagen_stress`` = lam * d(energy)/d(lam) independently.
    """
    if lam <= a:
        return 0.0
    total = 0.0
    for lo, hi, p, q in triangle_pieces(a, c, b):
        if lam <= lo:
            break
        top = hi if lam > hi else lam

        # Antiderivative of 0.5 (lam/x - 1)^2 (p + q x)
        def prim(x: float, p: float = p, q: float = q) -> float:
            return 0.5 * (
                -p * lam * lam / x
                + (q * lam * lam - 2.0 * p * lam) * math.log(x)
                + (p - 2.0 * q * lam) * x
                + 0.5 * q * x * x
            )

        total += prim(top) - prim(lo)
    return m_c * k_c * total


def g_m(lam_m: float, lam_min: float, lam_max: float) -> float:
    """Active stress-stretch shape (lam^4 + lam^2)(lam - lam_min)(lam_max - lam), Eq. 24."""
    if lam_m <= lam_min or lam_m >= lam_max:
        return 0.0
    return (lam_m**4 + lam_m**2) * (lam_m - lam_min) * (lam_max - lam_m)


def active_stress(
    lam_m: float, stimulus: float, m_smc: float, k_act: float, lam_min: float, lam_max: float
) -> float:
    """Active SMC Cauchy stress S m_m k_m^act g_m(lam_m) in Pa (Eq. 11)."""
    return stimulus * m_smc * k_act * g_m(lam_m, lam_min, lam_max)
