"""Build script of ``PURRUrethra.fmu`` (``python -m fmu_build --slave purr_urethra``)."""

from cmmg_fmu.fmu.urethra_slaves import PURR_VARIABLES as VARIABLES
from cmmg_fmu.fmu.urethra_slaves import PURRUrethra

__all__ = ["VARIABLES", "PURRUrethra"]
