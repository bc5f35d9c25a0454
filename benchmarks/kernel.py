"""The segment kernel, compiled against its pure-Python path (docs/model.md, decision 47).

python benchmarks/kernel.py [--repeats 3] [--scenario boo_gf1] [--base DIR]

In one run, interleaved: the in-process G&R run of a scenario (``master.run(scenario, None,
host="in-process")``), each in a fresh interpreter on the compiled kernel and with
CMMG_PURE_PYTHON=1, medians of the CPU time (user + sys) and wall time of the run alone
(imports apart); ``--base DIR`` adds the same run of another checkout (an extracted tree of
an older commit, say ``git archive 42a50a0``). Then, in this process, one ODE segment of each
kind solved on both paths (median per call), and the run's work counts
(benchmarks/work_counts.py). Prints a table; the load average before and after.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

from work_counts import count, kernel_segment_kind  # benchmarks/, this script's directory

from cmmg_fmu.parameters import bladder_from_values, get, inputs_from_values, settings_from_values
from cmmg_fmu.physics import kernel_loader
from cmmg_fmu.physics.micturition import Micturition

ROOT = Path(__file__).resolve().parents[1]

RUN = """
import json, sys, time
t0, c0 = time.perf_counter(), time.process_time()
from pathlib import Path
from cmmg_fmu import scenario
from cmmg_fmu.gr import master
sc = scenario.load(Path(sys.argv[1]) / "scenarios" / (sys.argv[2] + ".toml"))
t1, c1 = time.perf_counter(), time.process_time()
rows = master.run(sc, None, host="in-process").rows
t2, c2 = time.perf_counter(), time.process_time()
print(json.dumps({"import_cpu": c1 - c0, "cpu": c2 - c1, "wall": t2 - t1, "rows": len(rows)}))
"""


def timed_run(tree: Path, name: str, pure: bool) -> dict:
    """One in-process run in a fresh interpreter on ``tree``'s code."""
    env = {k: v for k, v in os.environ.items() if k != "CMMG_PURE_PYTHON"}
    env["PYTHONPATH"] = str(tree)
    if pure:
        env["CMMG_PURE_PYTHON"] = "1"
    out = subprocess.run(
        [sys.executable, "-W", "ignore", "-c", RUN, str(tree), name],
        env=env, cwd=tree, capture_output=True, text=True, check=True,
    )  # fmt: skip
    return json.loads(out.stdout.strip().splitlines()[-1])


def segment_times(repeats: int = 200) -> list[tuple[str, float, float]]:
    """Median us per kernel.solve of each kind of a sham void's segments, compiled and
    pure (the compiled one is the source where it is not built)."""
    compiled = kernel_loader.KERNEL
    source = kernel_loader.source_module("cmmg_fmu.physics._kernel_source_for_benchmarks")
    recorded, solve = {}, compiled.solve

    def record(segment, *args):
        recorded.setdefault(kernel_segment_kind(segment), (segment.arguments(), args))
        return solve(segment, *args)

    v = get("sham").values()
    compiled.solve = record
    try:
        c = Micturition(bladder_from_values(v), inputs_from_values(v), settings_from_values(v),
                        V_start=v["V_start"])  # fmt: skip
        c.advance(87000.0)
        c._current().settle()
    finally:
        compiled.solve = solve
    rows = []
    for kind, (arguments, args) in recorded.items():
        medians = []
        for path in (compiled, source):
            law, *rest = arguments
            seg = path.Segment(path.PressureLaw(*law), *rest)
            times = []
            for _ in range(repeats if path is compiled else max(repeats // 10, 5)):
                t = time.perf_counter()
                path.solve(seg, *args)
                times.append(time.perf_counter() - t)
            medians.append(statistics.median(times) * 1e6)
        rows.append((kind, *medians))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--scenario", default="boo_gf1")
    parser.add_argument("--base", type=Path, help="another checkout to time the same run on")
    args = parser.parse_args()
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    cases = {"compiled kernel": (ROOT, False), "pure-Python kernel": (ROOT, True)}
    if args.base:
        cases[f"base ({args.base.name})"] = (args.base.resolve(), False)
    results = {name: [] for name in cases}
    for _ in range(args.repeats):
        for name, (tree, pure) in cases.items():
            results[name].append(timed_run(tree, args.scenario, pure))
    print(f"{args.scenario}, in-process G&R run, medians of {args.repeats} (CPU = user + sys):")
    print(f"  {'':22} {'CPU s':>8} {'wall s':>8} {'imports CPU s':>14} {'rows':>5}")
    medians = {}
    for name, runs in results.items():
        m = {k: statistics.median(r[k] for r in runs) for k in ("cpu", "wall", "import_cpu")}
        medians[name] = m
        print(f"  {name:22} {m['cpu']:8.3f} {m['wall']:8.3f} {m['import_cpu']:14.3f} "
              f"{runs[0]['rows']:5d}")  # fmt: skip
    base = medians["compiled kernel"]["cpu"]
    for name, m in medians.items():
        if name != "compiled kernel":
            print(f"  {name} / compiled kernel, CPU: {m['cpu'] / base:.2f}")
    rows = segment_times()
    print(f"one sham segment per kind, median us per solve (compiled: {kernel_loader.COMPILED}):")
    print(f"  {'ODE segment':28} {'compiled':>9} {'pure':>9} {'ratio':>6}")
    for kind, c, p in rows:
        print(f"  {kind:28} {c:9.1f} {p:9.1f} {p / c:6.1f}")
    probes, segments, attempts, rejected = count(args.scenario)
    print(f"work: {sum(segments.values())} ODE segments, {sum(attempts.values())} RK45 step "
          f"attempts ({sum(rejected.values())} rejected), {probes.get('probes', 0)} probe "
          f"episodes")  # fmt: skip
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
