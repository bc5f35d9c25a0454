"""Calibration steps of Appendix B that need the void dynamics (root-finding with scipy)."""

from __future__ import annotations

from collections.abc import Mapping

from scipy.optimize import brentq

from .parameters import bladder_from_values, inputs_from_values, settings_from_values
from .physics.micturition import Micturition, VoidMetrics


def sham_void(values: Mapping[str, float], n_voids: int = 2) -> VoidMetrics:
    """Metrics of the ``n_voids``-th void of a bladder started at V_start (in-process physics)."""
    cycle = Micturition(
        bladder_from_values(values),
        inputs_from_values(values),
        settings_from_values(values),
        V_start=values["V_start"],
    )
    step = 3600.0
    while cycle.state.cycle_count < n_voids:
        cycle.advance(cycle.state.t + step)
    return VoidMetrics(**cycle.state.last)


def calibrate_alpha(
    values: Mapping[str, float], duration: float, bracket: tuple[float, float] = (1e9, 1e12)
) -> float:
    """alpha in Pa.s/m3 whose void lasts ``duration`` s (Appendix B: 'matching the experimental
    voiding duration'), by brentq through the real void dynamics."""

    def miss(alpha: float) -> float:
        return sham_void({**values, "alpha": alpha}).duration - duration

    return brentq(miss, *bracket, xtol=1.0, rtol=1e-10)
