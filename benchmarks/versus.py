"""The current code against an earlier commit, in one run: interleaved pairs, medians.

python benchmarks/versus.py [--base 42a50a0] [--now HEAD] [--pairs 3] [--scenario boo_gf1]
                            [--json OUT]

The earlier commit (and, with ``--now``, the current one: the working tree is then free to
change during the run) is exported with ``git archive`` into a temporary directory, and every
measurement runs in a fresh interpreter with PYTHONPATH at one of the two trees (each with
its own FMU cache, filled by one untimed run first). For each pair, both trees run each
case in turn, so that both see the same load. Cases:

  cli        ``cmmg run`` of the scenario with ``[output] figures = false``, end to end (the
             interpreter's start, imports, the cached FMU, the run, the result files):
             wall time and the child's CPU time (user + sys)
  in-process ``master.run(..., host="in-process")``, timed inside the child (no imports)
  fmu        ``master.run`` through the cached FMU, timed inside the child
  FMI calls  ``benchmarks/fmi_calls.py``, once per tree (counts do not vary)

It prints the medians and ratios (now / base) and the load average before and after.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from cli_run import without_figures  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

#: A child that times one master run (CPU and wall) and prints them as JSON.
MASTER_RUN = """
import json, sys, time
from cmmg_fmu import scenario
from cmmg_fmu.cosim import fmu_cache
from cmmg_fmu.gr import master
sc = scenario.load(sys.argv[1])
fmu = fmu_cache.fmu() if sys.argv[2] == "fmu" else None
cpu, wall = time.process_time(), time.perf_counter()
master.run(sc, fmu, host=sys.argv[2])
print(json.dumps([time.perf_counter() - wall, time.process_time() - cpu]))
"""


def export(rev: str, into: Path) -> Path:
    """The tree of commit ``rev`` in ``into`` (``git archive``: the repository is not changed)."""
    archive = into / "base.tar"
    with archive.open("wb") as out:
        subprocess.run(["git", "-C", str(ROOT), "archive", rev], stdout=out, check=True)
    tree = into / f"tree_{len(list(into.iterdir()))}_{rev}"
    with tarfile.open(archive) as tar:
        tar.extractall(tree, filter="data")
    archive.unlink()
    return tree


def child(args: list[str], env: dict) -> tuple[float, float, str]:
    """Wall time, CPU time (user + sys) and stdout of one child process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    # in the tree: ``-c`` and ``-m`` put the working directory before PYTHONPATH on sys.path
    done = subprocess.run(
        [sys.executable, *args], capture_output=True, text=True, env=env, cwd=env["PYTHONPATH"]
    )
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed:\n{done.stderr[-3000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, done.stdout


def cases(scenario: Path, nofig: Path, out: Path) -> dict:
    """name -> function(env) -> (wall s, CPU s)."""

    def cli(env):
        wall, cpu, _ = child(["-m", "cmmg_fmu.cli", "run", str(nofig), "--out", str(out),
                              "--force"], env)  # fmt: skip
        return wall, cpu

    def master(kind):
        def run(env):
            return tuple(json.loads(child(["-c", MASTER_RUN, str(scenario), kind], env)[2]))

        return run

    return {"cli": cli, "in-process": master("in-process"), "fmu": master("fmu")}


def fmi_calls(scenario: str, env: dict) -> dict:
    script = str(ROOT / "benchmarks" / "fmi_calls.py")
    return json.loads(child([script, "--scenario", scenario, "--json"], env)[2])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default="42a50a0", help="the commit to compare with")
    parser.add_argument("--now", help="a commit to measure instead of the working tree")
    parser.add_argument("--pairs", type=int, default=3)
    parser.add_argument("--scenario", default="boo_gf1", help="a shipped scenario's name")
    parser.add_argument("--json", type=Path, help="also write the measurements here")
    args = parser.parse_args()
    scenario = ROOT / "scenarios" / f"{args.scenario}.toml"
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="cmmg_versus_") as tmp:
        tmp = Path(tmp)
        now = export(args.now, tmp) if args.now else ROOT
        trees = {"base": export(args.base, tmp), "now": now}
        envs = {
            name: os.environ | {"PYTHONPATH": str(tree), "CMMG_FMU_CACHE": str(tmp / name)}
            for name, tree in trees.items()
        }
        nofig = without_figures(scenario)
        try:
            measure = cases(scenario, nofig, tmp / "out")
            for env in envs.values():  # fill the FMU caches, warm the disk cache
                measure["cli"](env)
            runs = {(n, c): [] for n in trees for c in measure}
            for _ in range(args.pairs):
                for case, fn in measure.items():
                    for name, env in envs.items():
                        runs[name, case].append(fn(env))
            calls = {name: fmi_calls(args.scenario, env) for name, env in envs.items()}
        finally:
            nofig.unlink()
    load_after = os.getloadavg()
    report(args, runs, calls, load_before, load_after)


def report(args, runs: dict, calls: dict, load_before, load_after) -> None:
    med = {k: [statistics.median(x) for x in zip(*v, strict=True)] for k, v in runs.items()}
    print(f"{args.scenario}: {args.now or 'the working tree'} against {args.base}, "
          f"{args.pairs} interleaved pairs, "
          f"medians; {os.cpu_count()} CPUs")  # fmt: skip
    print(f"  {'case':28} {'base wall':>10} {'base CPU':>9} {'now wall':>9} {'now CPU':>8} "
          f"{'CPU now/base':>12}")  # fmt: skip
    titles = {
        "cli": "cmmg run, figures off",
        "in-process": "master run, in-process",
        "fmu": "master run, through the FMU",
    }
    for case, title in titles.items():
        (bw, bc), (nw, nc) = med["base", case], med["now", case]
        print(f"  {title:28} {bw:9.2f}s {bc:8.2f}s {nw:8.2f}s {nc:7.2f}s {nc / bc:12.2f}")
    step = {name: sum(v for k, v in c.items() if k != "fmi2DoStep") for name, c in calls.items()}
    print(f"  FMI calls but doStep, through the FMU: base {step['base']}, now {step['now']} "
          f"({step['base'] / step['now']:.2f}x fewer); doStep {calls['base']['fmi2DoStep']} "
          f"and {calls['now']['fmi2DoStep']}")  # fmt: skip
    for name in ("base", "now"):
        print(f"    {name}: " + ", ".join(f"{k} {v}" for k, v in sorted(calls[name].items())))
    print("  load average (1, 5, 15 min) before: " + ", ".join(f"{x:.2f}" for x in load_before)
          + "; after: " + ", ".join(f"{x:.2f}" for x in load_after))  # fmt: skip
    if args.json:
        data = {"runs": {f"{n}/{c}": v for (n, c), v in runs.items()}, "calls": calls}
        args.json.write_text(json.dumps(data, indent=1))


if __name__ == "__main__":
    main()
