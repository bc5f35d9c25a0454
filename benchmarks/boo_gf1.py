"""Wall time of the full boo_gf1 G&R run through the FMU (median of repeats).

    python benchmarks/boo_gf1.py [--repeats 3]

Each run instantiates the FMU, runs the sham week and 8 weeks of obstruction with void-resolved
output (one row per void and per leaky step), and frees it; traces and figures are off.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from cmmg_fmu import master, scenario
from fmu_build import build_fmu

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--scenario", default=str(ROOT / "scenarios" / "boo_gf1.toml"))
    args = parser.parse_args()
    sc = replace(scenario.load(args.scenario), trace_days=[], figures=False)
    with tempfile.TemporaryDirectory() as tmp:
        fmu = build_fmu(Path(tmp))
        times, rows = [], 0
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            rows = len(master.run(sc, fmu).rows)
            times.append(time.perf_counter() - t0)
    print(
        f"{sc.name}: {rows} rows; median {statistics.median(times):.2f} s of {args.repeats} "
        f"runs (min {min(times):.2f} s, max {max(times):.2f} s)"
    )


if __name__ == "__main__":
    main()
