"""Build script of ``DiurnalInflow.fmu`` (``python -m fmu_build --slave diurnal_inflow``)."""

from cmmg_fmu.fmu.urethra_slaves import DIURNAL_VARIABLES as VARIABLES
from cmmg_fmu.fmu.urethra_slaves import DiurnalInflow

__all__ = ["VARIABLES", "DiurnalInflow"]
