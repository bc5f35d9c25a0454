"""Build script of ``GriffithsUrethra.fmu`` (``python -m fmu_build --slave griffiths_urethra``)."""

from cmmg_fmu.fmu.urethra_slaves import GRIFFITHS_VARIABLES as VARIABLES
from cmmg_fmu.fmu.urethra_slaves import GriffithsUrethra

__all__ = ["VARIABLES", "GriffithsUrethra"]
