"""The CMMG model's equations in SI units. Imports nothing else of cmmg_fmu."""

from .constitutive import (
    active_stress,
    collagen_energy,
    collagen_stress,
    g_m,
    neo_hookean_stress,
    stimulus_decay,
    stimulus_ramp,
)
from .membrane import Bladder, Layer, radius_from_volume, volume_from_radius
from .micturition import CycleState, InputsError, Micturition, VoidMetrics
from .urethra import leak_pressure, linear_urethra_flow

__all__ = [
    "Bladder",
    "CycleState",
    "InputsError",
    "Layer",
    "Micturition",
    "VoidMetrics",
    "active_stress",
    "collagen_energy",
    "collagen_stress",
    "g_m",
    "leak_pressure",
    "linear_urethra_flow",
    "neo_hookean_stress",
    "radius_from_volume",
    "stimulus_decay",
    "stimulus_ramp",
    "volume_from_radius",
]
