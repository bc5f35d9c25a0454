"""What the figures add to the main job: `cmmg run scenarios/boo_gf1.toml` with its default
figures against the same run with ``figures = false``, interleaved, wall and CPU time (user +
sys of the command and every process it started), and `cmmg figures DIR` (every figure).

python benchmarks/figures.py [--repeat 3] [--tree DIR]

``--tree`` runs the `cmmg` of another source tree (e.g. ``git archive HEAD`` unpacked), so
that before and after are measured with one script. The FMU cache is filled first (not
timed). Prints medians and the load average before and after.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def timed(args: list[str], env: dict, cwd: Path, check: bool = True) -> tuple[float, float]:
    """(wall, CPU) seconds of one ``cmmg ARGS`` in a fresh process. ``check=False`` for a
    tree whose `cmmg figures` draws every figure and then fails on its last line."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "cmmg_fmu.cli", *args], capture_output=True, text=True, env=env,
        cwd=cwd,
    )  # fmt: skip
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if check and done.returncode != 0:
        raise SystemExit(f"cmmg {' '.join(args)} failed:\n{done.stderr[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def without_figures(scenario: Path, directory: Path) -> Path:
    """A copy of the scenario file with ``figures = false``."""
    text = scenario.read_text()
    if "\n[output]\n" in text:
        text = text.replace("\n[output]\n", "\n[output]\nfigures = false\n", 1)
    else:
        text += "\n[output]\nfigures = false\n"
    copy = directory / f"{scenario.stem}_nofig.toml"
    copy.write_text(text)
    return copy


def median_line(label: str, samples: list[tuple[float, float]]) -> str:
    wall = statistics.median(s[0] for s in samples)
    cpu = statistics.median(s[1] for s in samples)
    return f"  {label:<34} wall {wall:6.2f} s   CPU {cpu:6.2f} s"


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--tree", default=str(ROOT), help="source tree whose cmmg is timed")
    args = parser.parse_args()
    tree = Path(args.tree).resolve()
    scenario = tree / "scenarios" / "boo_gf1.toml"
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="cmmg_bench_fig_") as tmp:
        tmp = Path(tmp)
        env = os.environ | {"PYTHONPATH": str(tree), "CMMG_FMU_CACHE": str(tmp / "cache")}
        nofig = without_figures(scenario, tmp)
        out = ["--out", str(tmp / "run"), "--force"]
        timed(["run", str(nofig), *out], env, tmp)  # fills the cache
        with_fig, bare, redraw = [], [], []
        for _ in range(args.repeat):
            with_fig.append(timed(["run", str(scenario), *out], env, tmp))
            bare.append(timed(["run", str(nofig), *out], env, tmp))
            redraw.append(timed(["figures", str(tmp / "run")], env, tmp, check=False))
    load_after = os.getloadavg()
    print(f"{tree} (medians of {args.repeat}, interleaved; {os.cpu_count()} CPUs)")
    print(median_line("cmmg run boo_gf1, default figures", with_fig))
    print(median_line("cmmg run boo_gf1, figures = false", bare))
    added = [(a[0] - b[0], a[1] - b[1]) for a, b in zip(with_fig, bare, strict=True)]
    print(median_line("  added by the figures", added))
    print(median_line("cmmg figures DIR (every figure)", redraw))
    print("  load average (1, 5, 15 min) before: " + ", ".join(f"{x:.2f}" for x in load_before)
          + "; after: " + ", ".join(f"{x:.2f}" for x in load_after))  # fmt: skip


if __name__ == "__main__":
    main()
