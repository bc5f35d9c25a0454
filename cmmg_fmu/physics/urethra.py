"""The paper's linear urethra (Eq. 13) and the leakage steady state (Eq. 14)."""

from __future__ import annotations

from .kernel_loader import KERNEL

# Eq. 13 is written once, in the segment kernel, which integrates it (physics/kernel.py):
# linear_urethra_flow(P, P_c, alpha), and open_urethra_flow, its flowing branch.
linear_urethra_flow = KERNEL.linear_urethra_flow
open_urethra_flow = KERNEL.open_urethra_flow


def leak_pressure(Q_in: float, P_c: float, alpha: float) -> float:
    """Passive pressure in Pa at which leak outflow equals the inflow, alpha Q_in + P_c (Eq. 14)."""
    return alpha * Q_in + P_c
