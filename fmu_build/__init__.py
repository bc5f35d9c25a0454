"""Build ``CMMGBladder.fmu`` from the pythonfmu slave: ``python -m fmu_build --out DIR``."""

from .build import SLAVES, BuildError, build_fmu
from .model_description import ModelDescriptionError, rewrite_model_description

__all__ = [
    "SLAVES",
    "BuildError",
    "ModelDescriptionError",
    "build_fmu",
    "rewrite_model_description",
]
