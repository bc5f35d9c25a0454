"""The spherical membrane bladder of Eq. 23, with wall thickness and mass (Eqs. 26-27).

Pressure is p = 2 H_0 / (R_0 lam^3) * (sigma_nc + sum_L r_L sigma_c,L) + p_act, where
p_act is Eq. 25. Decision (documented in docs/model.md): the active term enters as Eq. 25,
i.e. without the r_DL factor that Eq. 23 prints in front of sigma_m^act. Appendix B calibrates
k_m^act with Eq. 25, so k_m^act is a wall-averaged modulus; multiplying by r_DL as well would
silently lower the active pressure by that fraction.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

from .constitutive import active_stress, ensemble_stress, neo_hookean_stress, triangle_pieces
from .kernel_loader import KERNEL

LAYER_NAMES = ("LP", "DL", "AD")


def volume_from_radius(radius: float) -> float:
    """Volume of a sphere in m3 from its radius in m."""
    return 4.0 / 3.0 * math.pi * radius**3


def radius_from_volume(volume: float) -> float:
    """Radius of a sphere in m from its volume in m3 (R = (3V/4pi)^(1/3), Appendix B)."""
    return (3.0 * max(volume, 0.0) / (4.0 * math.pi)) ** (1.0 / 3.0)


@dataclass(frozen=True)
class Layer:
    """One collagen-bearing wall layer (LP, DL or AD).

    ``lambda_Rc`` = (min, mode, max) recruitment stretches of the triangular distribution
    (Eq. 1, relative to the unloaded state kappa_0); ``k_c`` fibre stiffness in Pa (Eq. 10);
    ``r`` thickness fraction of the layer (Eq. 23).
    """

    lambda_Rc: tuple[float, float, float]
    k_c: float
    r: float
    pieces: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "pieces", triangle_pieces(*self.lambda_Rc))

    def stress(self, lam: float, m_c: float) -> float:
        """Collagen Cauchy stress of this layer in Pa at tissue stretch ``lam``."""
        return ensemble_stress(lam, self.lambda_Rc[0], self.pieces, m_c * self.k_c)


@dataclass(frozen=True)
class Bladder:
    """Everything that fixes the bladder's pressure-volume relation at one G&R instant.

    Units: lengths in m, stresses in Pa, stretches and mass densities dimensionless.
    """

    R_0: float
    H_0: float
    k_nc: float
    layers: dict[str, Layer]
    k_act: float
    lambda_m_min: float
    lambda_m_max: float
    lambda_m_h: float
    lambda_Rm: float
    m_smc: float = 1.0
    m_c: float = 1.0
    k_nc_factor: float = 1.0
    membrane_folding: bool = True
    _geometry: float = field(init=False, repr=False, compare=False)
    _collagen: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_geometry", 2.0 * self.H_0 / self.R_0)
        # per layer what its stress needs, computed once: pressure is the integrator's hot path
        collagen = tuple(
            (layer.r, layer.lambda_Rc[0], layer.pieces, self.m_c * layer.k_c)
            for layer in self.layers.values()
        )
        object.__setattr__(self, "_collagen", collagen)

    def with_(self, **changes) -> Bladder:
        """A copy with some fields changed (e.g. remodelled recruitment stretches)."""
        return replace(self, **changes)

    @property
    def V_0(self) -> float:
        """Unloaded volume in m3."""
        return volume_from_radius(self.R_0)

    def stretch(self, volume: float) -> float:
        """Tissue stretch lam = R / R_0 of a bladder of ``volume`` m3."""
        return radius_from_volume(volume) / self.R_0

    def volume(self, lam: float) -> float:
        """Volume in m3 at tissue stretch ``lam``."""
        return volume_from_radius(lam * self.R_0)

    def passive_stress(self, lam: float) -> float:
        """Thickness-weighted passive Cauchy stress in Pa (bracket of Eq. 23 without SMC)."""
        sigma = neo_hookean_stress(lam, self.k_nc, self.k_nc_factor, self.membrane_folding)
        for r, a, pieces, scale in self._collagen:
            if lam > a:  # a layer's fibres carry nothing until the first is recruited
                sigma += r * ensemble_stress(lam, a, pieces, scale)
        return sigma

    def passive_pressure(self, lam: float) -> float:
        """Passive transmural pressure in Pa at tissue stretch ``lam`` (Eq. 23, S = 0)."""
        if lam <= 0.0:
            return 0.0
        return self._geometry / lam**3 * self.passive_stress(lam)

    def active_pressure(self, lam: float, stimulus: float) -> float:
        """Active pressure p_act in Pa (Eq. 25) at tissue stretch ``lam`` and stimulus S."""
        if stimulus <= 0.0 or lam <= 0.0:
            return 0.0
        return self._geometry / lam**3 * self._active_stress(lam, stimulus)

    def pressure(self, lam: float, stimulus: float = 0.0) -> float:
        """Total transmural pressure in Pa (Eqs. 23 and 25): passive_pressure + active_pressure,
        written out because it is the integrator's right-hand side."""
        if lam <= 0.0:
            return 0.0
        geometry = self._geometry / lam**3
        passive = geometry * self.passive_stress(lam)
        if stimulus <= 0.0:
            return passive
        return passive + geometry * self._active_stress(lam, stimulus)

    def pressure_function(self) -> Callable[[float, float], float]:
        """``P(lam, S)`` = ``pressure(lam, S)`` in Pa, the same arithmetic with every
        constant bound once: the segment kernel's ``PressureLaw`` (physics/kernel.py, compiled
        where it is built), for the integrator's right-hand side and its events (hundreds of
        calls a void). It writes out again the bodies of ``neo_hookean_stress``,
        ``ensemble_stress`` and ``g_m``, as C arithmetic where compiled;
        tests/test_constitutive.py checks the two paths agree to the last bit on every
        branch, so an edit to one law that is not made there fails."""
        return KERNEL.PressureLaw(
            self.R_0, self._geometry, self.k_nc, self.k_nc_factor, self.membrane_folding,
            self._collagen, self.m_smc, self.k_act, self.lambda_Rm, self.lambda_m_min,
            self.lambda_m_max,
        )  # fmt: skip

    def _active_stress(self, lam: float, stimulus: float) -> float:
        """SMC stress in Pa (Eq. 11) at tissue stretch ``lam`` and stimulus S."""
        return active_stress(
            lam / self.lambda_Rm,
            stimulus,
            self.m_smc,
            self.k_act,
            self.lambda_m_min,
            self.lambda_m_max,
        )

    def trigger_volume(self) -> float:
        """Volume in m3 at which the SMC stretch reaches lambda_m,h (the void trigger)."""
        return self.volume(self.lambda_Rm * self.lambda_m_h)


def wall_thickness(H_0: float, lam: float, growth: float = 1.0) -> float:
    """Loaded wall thickness in m, h = v_hat H_0 / lam^2 (Eq. 26, incompressible)."""
    return growth * H_0 / lam**2


def volumetric_growth(
    m_smc: float, m_c: float = 1.0, m_e: float = 1.0, fractions: tuple = (0.01, 0.29, 0.70)
) -> float:
    """Normalised volumetric growth v_hat = f_e m_e + f_c m_c + f_m m_m (Eq. 27).

    ``fractions`` = initial volume fractions of elastin, collagen and SMC (Nagatomi et al.
    2005; Toosi et al. 2008, as cited by the paper).
    """
    f_e, f_c, f_m = fractions
    return f_e * m_e + f_c * m_c + f_m * m_smc


def bladder_mass(growth: float, sham_mass: float) -> float:
    """Bladder mass in kg: the sham mass times the volumetric growth v_hat of Eq. 27.

    decision 15: mass is wall volume times tissue density and only SMC grows, so at a
    fixed density the mass scales with v_hat from the measured sham mass (Table 2: 0.11 g).
    """
    return sham_mass * growth
