"""The FMI calls of a G&R run through the FMU, counted by function.

python benchmarks/fmi_calls.py [--scenario boo_gf1] [--json]

Counts the calls of the FMI functions (``fmi2GetReal``, ...) that the master makes through
fmpy's ``FMU2Slave``: every call that crosses the FMI boundary, each 10-12 us through
pythonfmu. Counts do not depend on the machine or its load. Works on any version of the code
that runs through fmpy's FMU2Slave (run it with PYTHONPATH at another checkout to compare).
"""

from __future__ import annotations

import argparse
import functools
import json
from collections import Counter
from pathlib import Path

from fmpy.fmi2 import FMU2Slave

from cmmg_fmu import scenario
from cmmg_fmu.cosim import fmu_cache
from cmmg_fmu.gr import master

ROOT = Path(__file__).resolve().parents[1]
#: the calls of a run's set-up and end, counted but not part of its per-step traffic
LIFE_CYCLE = (
    "fmi2Instantiate", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2FreeInstance", "fmi2Reset",
)  # fmt: skip


def count(name: str) -> Counter:
    """FMU2Slave calls of one run of the shipped scenario ``name``, by method name."""
    calls: Counter = Counter()
    wrapped = {}
    for method in (m for m in dir(FMU2Slave) if m.startswith("fmi2")):
        original = getattr(FMU2Slave, method)
        if not callable(original):
            continue

        def counted(*args, _name=method, _original=original, **kwargs):
            calls[_name] += 1
            return _original(*args, **kwargs)

        wrapped[method] = original
        setattr(FMU2Slave, method, functools.wraps(original)(counted))
    try:
        sc = scenario.load(ROOT / "scenarios" / f"{name}.toml")
        master.run(sc, fmu_cache.fmus_for_scenario(sc))
    finally:
        for method, original in wrapped.items():
            setattr(FMU2Slave, method, original)
    return calls


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="boo_gf1", help="a shipped scenario's name")
    parser.add_argument("--json", action="store_true", help="print the counts as JSON")
    args = parser.parse_args()
    calls = count(args.scenario)
    per_step = {k: v for k, v in calls.items() if k not in LIFE_CYCLE}
    if args.json:
        print(json.dumps(per_step, sort_keys=True))
        return
    print(f"{args.scenario} through the FMU: FMI calls per run")
    for method, n in sorted(per_step.items(), key=lambda kv: -kv[1]):
        print(f"  {method:22} {n:7d}")
    not_step = sum(n for k, n in per_step.items() if k != "fmi2DoStep")
    print(f"  {'all but doStep':22} {not_step:7d}")


if __name__ == "__main__":
    main()
