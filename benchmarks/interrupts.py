"""Signal real `cmmg run`s at random moments and check what a user sees.

python benchmarks/interrupts.py [--count 40] [--scenario scenarios/boo_gf1.toml]
    [--resume-every 5] [--build-every 6] [--seed 1]

Each try starts `cmmg run` (every ``--build-every``-th one with an empty FMU cache, so that
the signal can land inside the FMU build), waits a random time and sends SIGINT or SIGTERM.
A try passes if the command either finished (rc 0) or stopped with rc 128 + signal, printed
exactly one line besides the progress bar, no traceback and no FMU message, left no result
directory, and left a checkpoint that is valid JSON; every ``--resume-every``-th stopped try
is resumed and its cycles.csv and traces.json must equal those of an uninterrupted run.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BAR = re.compile(r"^\S+:\s+\d+%\|")  # a tqdm progress bar frame
BUILT = re.compile(r"^built \S+\.fmu$")


def cmmg(args: list[str], env: dict) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "cmmg_fmu.cli", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        cwd=ROOT,
    )


def message_lines(stderr: str) -> list[str]:
    """stderr without the progress bar's frames, blank lines and the ``built <path>`` line
    that a run with an empty FMU cache prints when its build is done (before any signal)."""
    lines = re.split(r"[\r\n]", stderr)
    return [
        line for line in lines if line.strip() and not BAR.match(line) and not BUILT.match(line)
    ]


def check(rc: int, sig: int, stderr: str, out: Path) -> str | None:
    """What is wrong with one signalled run, or None."""
    if rc == 0:
        return None if out.exists() else "rc 0 without results"
    if rc != 128 + sig:
        return f"rc {rc}, not {128 + sig}"
    lines = message_lines(stderr)
    if len(lines) != 1 or not lines[0].startswith("cmmg run: stopped by"):
        return f"{len(lines)} lines: {lines[:6]}"
    for word in ("Traceback", "FATAL", "fatal", "refused"):
        if word in stderr:
            return f"{word!r} in stderr"
    if out.exists():
        return "a result directory exists after the stop"
    checkpoint = out.with_name(out.name + ".partial") / "checkpoint.json"
    if checkpoint.exists():
        json.loads(checkpoint.read_text())
    return None


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--count", type=int, default=40)
    parser.add_argument("--scenario", default="scenarios/boo_gf1.toml")
    parser.add_argument("--resume-every", type=int, default=5)
    parser.add_argument("--build-every", type=int, default=6)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    rng = random.Random(args.seed)
    with tempfile.TemporaryDirectory(prefix="cmmg_interrupts_") as tmp:
        tmp = Path(tmp)
        env = os.environ | {"PYTHONPATH": str(ROOT), "CMMG_FMU_CACHE": str(tmp / "cache")}
        start = time.monotonic()
        ref = cmmg(["run", args.scenario, "--out", str(tmp / "ref")], env)
        _, err = ref.communicate()
        full = time.monotonic() - start
        assert ref.returncode == 0, err
        print(f"uninterrupted run (with FMU build): {full:.1f} s")
        tally = {"finished": 0, "stopped": 0, "resumed": 0, "failed": 0}
        for i in range(args.count):
            out = tmp / f"run{i}"
            try_env = env
            if args.build_every and i % args.build_every == 0:
                try_env = env | {"CMMG_FMU_CACHE": str(tmp / f"cache{i}")}
            sig = rng.choice((signal.SIGINT, signal.SIGTERM))
            delay = rng.uniform(0.0, full)
            proc = cmmg(["run", args.scenario, "--out", str(out)], try_env)
            time.sleep(delay)
            proc.send_signal(sig)
            _, stderr = proc.communicate(timeout=300)
            problem = check(proc.returncode, sig, stderr, out)
            name = signal.Signals(sig).name
            if problem is None and proc.returncode == 0:
                tally["finished"] += 1
            elif problem is None:
                tally["stopped"] += 1
                if args.resume_every and tally["stopped"] % args.resume_every == 0:
                    problem = resume(args.scenario, out, tmp / "ref", try_env)
                    tally["resumed"] += problem is None
            if problem:
                tally["failed"] += 1
                print(f"try {i}: {name} after {delay:.2f} s: {problem}\n{stderr[-2000:]}")
            else:
                print(f"try {i}: {name} after {delay:.2f} s: ok (rc {proc.returncode})")
        print(
            f"{args.count} signals: {tally['stopped']} stopped cleanly, {tally['finished']} "
            f"after the run had finished, {tally['resumed']} resumed to identical results, "
            f"{tally['failed']} failed"
        )
        sys.exit(1 if tally["failed"] else 0)


def resume(scenario: str, out: Path, ref: Path, env: dict) -> str | None:
    """Resume a stopped run (or start it again if no checkpoint was written yet)."""
    checkpoint = out.with_name(out.name + ".partial") / "checkpoint.json"
    extra = ["--resume"] if checkpoint.exists() else []
    proc = cmmg(["run", scenario, "--out", str(out), *extra], env)
    _, err = proc.communicate(timeout=600)
    if proc.returncode != 0:
        return f"resume: rc {proc.returncode}: {err[-500:]}"
    for name in ("cycles.csv", "traces.json"):
        if (out / name).read_bytes() != (ref / name).read_bytes():
            return f"resume: {name} differs from the uninterrupted run"
    return None


if __name__ == "__main__":
    main()
