"""cmmg-fmu: the CMMG bladder model (Cheng et al. 2022) as an FMI 2.0 co-simulation unit.

The package is split one-way: ``physics`` (equations, imports nothing of ours) <- ``parameters``
(parameter sets with sources) <- ``fmu`` (the pythonfmu slave and its interface) <- the master
and the command line. This module stays import-light because it is shipped inside the FMU.
"""

__version__ = "0.1.0"
