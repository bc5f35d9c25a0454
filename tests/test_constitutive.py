"""Analytic checks of each constitutive law against an independent computation."""

from __future__ import annotations

import math

import pytest
from scipy.integrate import quad

from cmmg_fmu.parameters import bladder_from_values, get
from cmmg_fmu.physics import (
    active_stress,
    collagen_energy,
    collagen_stress,
    g_m,
    neo_hookean_stress,
    stimulus_decay,
    stimulus_ramp,
)
from cmmg_fmu.physics.appendix_b import active_modulus, recruitment_from_deposition

# DL recruitment of the sham bladder (Eq. 18 with lambda_F = 1.94)
A, C, B = recruitment_from_deposition(1.94, (0.84, 0.90, 0.97))
K_C = 0.79e6


def rho(x: float) -> float:
    """Eq. 1 written out independently of the implementation."""
    if x <= A or x >= B:
        return 0.0
    if x <= C:
        return 2 * (x - A) / ((B - A) * (C - A))
    return 2 * (B - x) / ((B - A) * (B - C))


def energy_by_quadrature(lam: float) -> float:
    """Eq. 9 with Eq. 10 by numerical quadrature over the recruitment stretch."""

    def integrand(x):
        lc = lam / x
        return 0.5 * K_C * (lc - 1.0) ** 2 * rho(x) if lc >= 1.0 else 0.0

    return quad(
        integrand, A, min(lam, B), points=[C] if A < C < lam else None, epsabs=0, epsrel=1e-12
    )[0]


@pytest.mark.parametrize("lam", [A + 0.01, (A + C) / 2, C, C + 0.05, B - 0.01, B + 0.2, 3.0])
def test_collagen_energy_matches_quadrature_of_eq9(lam):
    # abs: the closed form subtracts O(k_c) terms; 1 uPa is far below any pressure of interest
    assert collagen_energy(lam, A, C, B, K_C) == pytest.approx(
        energy_by_quadrature(lam), rel=1e-9, abs=1e-6
    )


@pytest.mark.parametrize("lam", [A + 0.02, (A + C) / 2, C + 0.05, B - 0.01, B + 0.2, 3.0])
def test_collagen_stress_is_lambda_times_energy_derivative(lam):
    h = 1e-6
    d_energy = (energy_by_quadrature(lam + h) - energy_by_quadrature(lam - h)) / (2 * h)
    assert collagen_stress(lam, A, C, B, K_C) == pytest.approx(lam * d_energy, rel=1e-6)


@pytest.mark.parametrize("knot", [A, C, B])
def test_collagen_stress_is_c1_at_the_distribution_knots(knot):
    h = 1e-7

    def slope(x):
        return (collagen_stress(x + h, A, C, B, K_C) - collagen_stress(x - h, A, C, B, K_C)) / (
            2 * h
        )

    left, right = slope(knot - 1e-5), slope(knot + 1e-5)
    assert abs(right - left) <= 1e-3 * max(abs(slope(B + 0.1)), 1.0)


def test_collagen_slack_below_recruitment_and_linear_fibre_beyond():
    assert collagen_stress(A, A, C, B, K_C) == 0.0
    # Fully recruited: the stress is the mean over the triangle of k lam_c (lam_c - 1).
    lam = 3.0
    mean = quad(lambda x: K_C * (lam / x) * (lam / x - 1) * rho(x), A, B, points=[C])[0]
    assert collagen_stress(lam, A, C, B, K_C) == pytest.approx(mean, rel=1e-10)


def test_neo_hookean_folds_below_unloaded_size():
    assert neo_hookean_stress(0.6, 1170.0, folding=True) == 0.0
    assert neo_hookean_stress(0.6, 1170.0, folding=False) < 0.0
    assert neo_hookean_stress(1.0, 1170.0) == 0.0


def test_membrane_pressure_obeys_laplace_law():
    """p = 2 T / r for a thin sphere, with tension T = sigma h and h = H0 / lam^2."""
    bladder = bladder_from_values(get("sham").values())
    for lam in (1.2, 1.94, 2.3):
        sigma = bladder.passive_stress(lam)
        tension = sigma * bladder.H_0 / lam**2
        assert bladder.passive_pressure(lam) == pytest.approx(
            2 * tension / (bladder.R_0 * lam), rel=1e-12
        )


def test_sham_filling_pressure_reproduces_table2_with_the_chosen_k_nc_reading():
    """MODEL_NOTES 2: sigma_nc = k_nc lam^2 (1 - lam^-6) gives ~300 Pa at lambda_F."""
    bladder = bladder_from_values(get("sham").values())
    assert bladder.passive_pressure(1.94) == pytest.approx(300.0, abs=80.0)
    literal = bladder.with_(k_nc_factor=4.0)
    assert literal.passive_pressure(1.94) == pytest.approx(4 * bladder.passive_pressure(1.94))


def test_active_shape_eq24_and_pressure_eq25():
    assert g_m(0.25, 0.25, 2.5) == 0.0 and g_m(2.5, 0.25, 2.5) == 0.0
    lam_m = 1.5
    assert g_m(lam_m, 0.25, 2.5) == pytest.approx((lam_m**4 + lam_m**2) * 1.25 * 1.0)
    bladder = bladder_from_values(get("sham").values())
    lam = bladder.lambda_Rm * lam_m
    # Eq. 25 written out: 2 H0 k / (R0 lam_Rm^3) S m (lam_m + 1/lam_m)(lam_m - min)(max - lam_m)
    eq25 = (
        2
        * bladder.H_0
        * bladder.k_act
        / (bladder.R_0 * bladder.lambda_Rm**3)
        * (lam_m + 1 / lam_m)
        * (lam_m - 0.25)
        * (2.5 - lam_m)
    )
    assert bladder.active_pressure(lam, 1.0) == pytest.approx(eq25, rel=1e-12)
    assert active_stress(lam_m, 0.5, 2.0, 1.0, 0.25, 2.5) == pytest.approx(g_m(lam_m, 0.25, 2.5))


def test_table6_k_act_follows_appendix_b_with_table6_geometry():
    """Appendix B's rule with R_0 = 3.0 mm, R_F = 5.9 mm reproduces Table 6's 5770 Pa."""
    lam_F = 5.9 / 3.0
    k = active_modulus(3600.0, 0.78e-3, 3.0e-3, lam_F / 1.5, 1.5, 0.25, 2.5)
    assert k == pytest.approx(5770.0, rel=5e-3)


def test_stimulus_eq12():
    assert stimulus_ramp(1.0, 1.0) == pytest.approx(0.5)
    assert stimulus_ramp(0.0, 1.0) == 0.0
    assert stimulus_decay(1.0, 0.8, 1.0) == pytest.approx(0.4)
    assert math.isclose(stimulus_decay(0.0, 0.8, 1.0), 0.8)


def _bladder_variants():
    """The sham bladder and variants that take every branch of the pressure law: no folding,
    Appendix B's literal prefactor, grown SMC, and a layer whose fibres all straighten at one
    stretch (a == mode == max: the closed form without pieces)."""
    from dataclasses import replace

    from cmmg_fmu.physics.membrane import Layer

    sham = bladder_from_values(get("sham").values())
    lp = sham.layers["LP"]
    single = replace(sham, layers=sham.layers | {"LP": Layer((2.0, 2.0, 2.0), lp.k_c, lp.r)})
    return [
        sham,
        sham.with_(membrane_folding=False),
        sham.with_(k_nc_factor=4.0, m_smc=2.5, lambda_Rm=1.6),
        single,
    ]


@pytest.mark.parametrize("bladder", _bladder_variants(), ids=["sham", "unfolded", "grown", "one-x"])
def test_the_integrators_pressure_function_is_the_pressure_law_to_the_last_bit(bladder):
    """pressure_function (the right-hand side's bound-constant copy) against the readable
    pressure: equal floats, not approximately, over stretches on both sides of 1, of each
    layer's first recruitment and of the active range, and stimuli off, partial and full.
    Any edit to one of the two that is not made to the other shows here."""
    fast = bladder.pressure_function()
    knots = [0.0, -0.1, 0.5, 0.999, 1.0, 1.001]
    knots += [x for layer in bladder.layers.values() for x in layer.lambda_Rc]
    knots += [bladder.lambda_Rm * m for m in (bladder.lambda_m_min, bladder.lambda_m_max)]
    lams = sorted({k * f for k in knots for f in (1.0 - 1e-9, 1.0, 1.0 + 1e-9)})
    lams += [0.7 + 0.037 * i for i in range(120)]
    for lam in lams:
        for S in (0.0, -0.2, 1e-3, 0.6, 1.0):
            assert fast(lam, S) == bladder.pressure(lam, S), (lam, S)
