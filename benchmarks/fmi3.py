"""The FMI 3.0 bladder against the FMI 2.0 one, two sham days, and what early return saves a
host that takes day-long steps (docs/engines.md, docs/fmi.md).

Each run is a fresh interpreter without cmmg_fmu (tests/engine_runs.py); its wall time is
that process's, from start to exit.

    PYTHONPATH=. python benchmarks/fmi3.py [--fmu-dir DIR]

Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ENGINE_RUNS = ROOT / "tests" / "engine_runs.py"
DAY = 86400.0
RUNS = (  # label, command, FMU, step [s], mode
    ("FMI 2.0, fixed 10 s steps", "fmpy-steps", "CMMGBladder.fmu", 10.0, None),
    ("FMI 3.0, fixed 10 s steps", "fmpy3-steps", "CMMGBladder3.fmu", 10.0, "fixed"),
    ("FMI 3.0, day steps, early return", "fmpy3-steps", "CMMGBladder3.fmu", DAY, "early"),
    ("FMI 3.0, day steps, no early return", "fmpy3-steps", "CMMGBladder3.fmu", DAY, "fixed"),
)


def _run(command: str, fmu: Path, h: float, mode: str | None) -> tuple[dict, float]:
    args = [sys.executable, str(ENGINE_RUNS), command, str(fmu), repr(h), repr(2 * DAY)]
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    started = time.perf_counter()
    out = subprocess.run(
        args + ([mode] if mode else []), env=env, capture_output=True, text=True, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1]), time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmu-dir", help="holds CMMGBladder.fmu and CMMGBladder3.fmu")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(args.fmu_dir or tmp)
        if not args.fmu_dir:
            from fmu_build import build_fmu
            from fmu_build.fmi3 import build_fmu3

            build_fmu(directory)
            build_fmu3(directory)
        rows = [(label, *_run(c, directory / f, h, m)) for label, c, f, h, m in RUNS]
    reference = rows[0][1]["last"]
    print(
        "| host | doSteps | early returns | voids seen at [s] | last void: volume [ml] | "
        "duration [s] | t_end [s] | last void = FMI 2.0's | wall [s] |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for label, run, wall in rows:
        last = run["last"]
        steps = run.get("steps", round(2 * DAY / 10.0))
        seen = ", ".join(f"{t:.3f}" for t in run.get("seen", [])) or "-"
        print(
            f"| {label} | {steps} | {run.get('early_returns', '-')} | {seen} | "
            f"{last['last_void.volume'] * 1e6:.5f} | {last['last_void.duration']:.4f} | "
            f"{last['last_void.t_end']:.3f} | {'bit for bit' if last == reference else 'no'} "
            f"| {wall:.1f} |"
        )


if __name__ == "__main__":
    main()
