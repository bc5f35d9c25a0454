"""Pressure-flow relations of urethra models other than the paper's linear one (Eq. 13).

Each gives the flow Q [m3/s] through the outlet at the bladder pressure P [Pa]; they run as
their own FMUs (``cmmg_fmu/fmu/*_urethra_slave.py``) connected to the bladder's P and Q_out.

- PURR, Schaefer's passive urethral resistance relation (Schaefer W. 1990, "Basic principles
  and clinical application of advanced analysis of bladder voiding function", Urol Clin North
  Am 17:553-566): p = p_muo + Q^2 / C, i.e. Q = sqrt(C (p - p_muo)) above the minimal urethral
  opening pressure p_muo. C [m6/(Pa.s2)] is the conductance of the quadratic relation; an
  obstruction raises p_muo and lowers C.
- A collapsible-tube flow-controlling zone (Griffiths DJ 1971, "Hydrodynamics of male
  micturition I: theory of steady flow through elastic-walled tubes", Med Biol Eng
  9:581-588): flow through the zone cannot exceed the local wave speed u = sqrt(A / (rho
  dA/dp)). With a linear tube law A = c_A (p - p_open) [c_A in m2/Pa], u = sqrt((p - p_open)
  / rho) and Q = A u = c_A (p - p_open)^(3/2) / sqrt(rho). The bladder pressure is taken as
  the pressure at the zone (no losses upstream of it), as in Griffiths' steady analysis.
"""

from __future__ import annotations

import math

RHO_URINE = 1000.0  # kg/m3, urine ~ water (specific gravity 1.00-1.03)


def purr_flow(pressure: float, p_muo: float, C: float) -> float:
    """Flow in m3/s of Schaefer's PURR, p = p_muo + Q^2 / C (Pa; C in m6/(Pa.s2))."""
    if pressure <= p_muo:
        return 0.0
    return math.sqrt(C * (pressure - p_muo))


def griffiths_flow(pressure: float, p_open: float, c_A: float, rho: float = RHO_URINE) -> float:
    """Flow in m3/s at the wave-speed limit of a collapsible tube with A = c_A (p - p_open).

    ``pressure`` and ``p_open`` in Pa, ``c_A`` in m2/Pa, ``rho`` in kg/m3 (Griffiths 1971).
    """
    if pressure <= p_open:
        return 0.0
    return c_A * (pressure - p_open) ** 1.5 / math.sqrt(rho)


def purr_conductance(Q_ref: float, dp_ref: float) -> float:
    """C in m6/(Pa.s2) of the PURR that passes Q_ref [m3/s] at p - p_muo = dp_ref [Pa]."""
    return Q_ref**2 / dp_ref


def griffiths_compliance(Q_ref: float, dp_ref: float, rho: float = RHO_URINE) -> float:
    """c_A in m2/Pa of the tube that passes Q_ref [m3/s] at p - p_open = dp_ref [Pa]."""
    return Q_ref * math.sqrt(rho) / dp_ref**1.5
