"""The work of a G&R run, counted rather than timed (docs/model.md, decisions 44 and 45): the
void episodes the reference coupling runs as probes and how many it keeps as the real void,
and the RK45 step attempts of each kind of ODE segment, with the rejected ones (the segment
kernel's counters, the same on its compiled and pure-Python paths).

python benchmarks/work_counts.py [--scenario boo_gf1]

Counts do not depend on the machine or its load, so two versions of the code compare
exactly where wall-clock times on a shared 2-core VM drift by 10-20 % from run to run. The
run is in-process (the FMU's slave class without FMI), which gives the FMU's rows.
"""

from __future__ import annotations

import argparse
import math
from collections import Counter
from pathlib import Path

from cmmg_fmu import scenario
from cmmg_fmu.gr import coupling, master
from cmmg_fmu.physics.kernel_loader import KERNEL
from cmmg_fmu.physics.micturition import CONTRACTION, LEAKING, RELAXATION, VOIDING, Micturition

ROOT = Path(__file__).resolve().parents[1]


def segment_kind(state) -> str:
    if state.phase == CONTRACTION:
        return "contraction"
    if state.phase == VOIDING:
        if not state.peak_found:
            return "voiding, to the flow peak"
        return "voiding, to Q_crit" if math.isnan(state.tau_crit) else "voiding, to flow stop"
    return {RELAXATION: "relaxation", LEAKING: "draining to the leak"}.get(state.phase, "other")


def kernel_segment_kind(segment) -> str:
    """``segment_kind`` read from the kernel's segment (a relaxation is integrated later
    than it is built: decision 46)."""
    kinds = segment.event_kinds()
    if segment.flow == KERNEL.NO_FLOW:
        return "contraction"
    if segment.flow == KERNEL.OPEN_FLOW:
        if KERNEL.PEAK in kinds:
            return "voiding, to the flow peak"
        return "voiding, to Q_crit" if KERNEL.Q_CRIT in kinds else "voiding, to flow stop"
    if KERNEL.LEAK_SETTLED in kinds:
        return "draining to the leak"
    return "relaxation" if not kinds else "other"


def count(name: str) -> tuple[dict, Counter, Counter, Counter]:
    """Probe counts, and per segment kind: segments, step attempts, rejected attempts (the
    kernel's counters)."""
    segments, attempts, rejected = Counter(), Counter(), Counter()
    probes = {}
    build, solve, go = Micturition._ode_segment, KERNEL.solve, coupling.ReferenceRun.go

    def counted_segment(self):
        segments[segment_kind(self.state)] += 1
        return build(self)

    def counted_solve(segment, *args):
        sol = solve(segment, *args)
        kind = kernel_segment_kind(segment)
        attempts[kind] += sol.attempts
        rejected[kind] += sol.rejected
        return sol

    def counted_go(self):
        result = go(self)
        probes.update(probes=self.probes, kept=self.kept)
        return result

    Micturition._ode_segment, KERNEL.solve = counted_segment, counted_solve
    coupling.ReferenceRun.go = counted_go
    try:
        sc = scenario.load(ROOT / "scenarios" / f"{name}.toml")
        result = master.run(sc, None, host="in-process")
    finally:
        Micturition._ode_segment, KERNEL.solve = build, solve
        coupling.ReferenceRun.go = go
    probes["voids"] = sum(row["phase"] == "void" for row in result.rows)
    return probes, segments, attempts, rejected


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="boo_gf1", help="a shipped scenario's name")
    name = parser.parse_args().scenario
    probes, segments, attempts, rejected = count(name)
    print(f"{name}, in-process: {probes.get('voids')} voids;", end=" ")
    if "probes" in probes:
        print(f"{probes['probes']} probe episodes, {probes['kept']} kept as the real void")
    else:
        print("no probes (per-void coupling)")
    print(f"  {'ODE segment':28} {'segments':>9} {'attempts':>9} {'rejected':>9}")
    for kind in sorted(attempts, key=lambda k: -attempts[k]):
        print(f"  {kind:28} {segments[kind]:9d} {attempts[kind]:9d} {rejected[kind]:9d}")
    total = sum(attempts.values()), sum(rejected.values())
    print(f"  {'all':28} {sum(segments.values()):9d} {total[0]:9d} {total[1]:9d}")


if __name__ == "__main__":
    main()
