"""The paper's linear urethra (Eq. 13) and the leakage steady state (Eq. 14)."""

from __future__ import annotations


def linear_urethra_flow(pressure: float, P_c: float, alpha: float) -> float:
    """Outflow in m3/s: (P - P_c) / alpha while P > P_c, else 0 (Eq. 13).

    ``pressure`` and ``P_c`` in Pa, ``alpha`` in Pa.s/m3.
    """
    if pressure <= P_c:
        return 0.0
    return open_urethra_flow(pressure, P_c, alpha)


def open_urethra_flow(pressure: float, P_c: float, alpha: float) -> float:
    """Eq. 13's flowing branch in m3/s, (P - P_c) / alpha, on both sides of P_c: the flow law
    of a segment that ends where the flow stops (docs/model.md, decision 45)."""
    return (pressure - P_c) / alpha


def leak_pressure(Q_in: float, P_c: float, alpha: float) -> float:
    """Passive pressure in Pa at which leak outflow equals the inflow, alpha Q_in + P_c (Eq. 14)."""
    return alpha * Q_in + P_c
