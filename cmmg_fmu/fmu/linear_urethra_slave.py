"""Build script of ``LinearUrethra.fmu`` (``python -m fmu_build --slave linear_urethra``)."""

from cmmg_fmu.fmu.urethra_slaves import LINEAR_VARIABLES as VARIABLES
from cmmg_fmu.fmu.urethra_slaves import LinearUrethra

__all__ = ["VARIABLES", "LinearUrethra"]
