"""Mutation score per package (issue 17): mutmut 3 over a scratch copy of the tree.

    python tools/mutation_score.py                  # every package of [tool.cmmg_mutation]
    python tools/mutation_score.py physics slaves   # some of them
    python tools/mutation_score.py physics --max-children 1 --work /tmp/cmmg_mutation

For each package of pyproject.toml's ``[tool.cmmg_mutation]`` the script copies the tree into
``WORK/<package>``, writes there a pyproject.toml whose ``[tool.mutmut]`` table is ours plus
that package's ``only_mutate`` and test selection, runs ``mutmut run`` in it and reads the
verdicts back from mutmut's ``mutants/**/*.meta`` files. A second run reuses mutmut's cache
(``--fresh`` starts over). The score is (killed + timeout) / (every mutant that ran or had no
test); mutants that mutmut skipped or could not check are listed apart.

Why a scratch copy: mutmut 3 mutates a copy of the sources in ``./mutants`` and needs its
settings in the working directory's pyproject.toml; one copy per package keeps each
package's test selection (its fast tests) in its own cache. mutmut runs the tests in its own
process, with a trampoline per function that switches the mutant on: only code that runs in
that process counts. A slave's code runs there when a test drives the slave class itself
(``cmmg_fmu.cosim.inprocess``) or an FMU whose slave imports the already imported ``cmmg_fmu``;
an FMU run by a fresh process (or a ``python -m cmmg_fmu.cli`` subprocess) runs a copy that
mutmut neither tracks nor switches, so such tests kill nothing here.

Not in CI: a package takes minutes to an hour on two cores.
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import math
import os
import random
import re
import shutil
import subprocess
import sys
import tomllib
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_IGNORED = shutil.ignore_patterns(
    ".git", "mutants", "__pycache__", "*.pyc", ".pytest_cache", ".ruff_cache"
)


def IGNORE(directory: str, names: list[str]) -> set[str]:
    """What the scratch copy leaves out: caches, and the top-level results/ and out/ (not the
    package's results/ layer)."""
    top = Path(directory).resolve() == ROOT
    return _IGNORED(directory, names) | ({"results", "out"} & set(names) if top else set())


KILLED = ("killed", "timeout")
COUNTED = (*KILLED, "survived", "no tests", "suspicious", "segfault")


def _toml_value(value) -> str:
    """A TOML value for the strings, lists of strings, numbers and booleans of our table."""
    if isinstance(value, bool):
        return "true" if value else "false"
    return json.dumps(value)  # JSON strings, numbers and arrays of them are valid TOML


def mutmut_table(common: dict, package: dict) -> str:
    """The ``[tool.mutmut]`` table of one package's scratch copy."""
    table = dict(common)
    table["only_mutate"] = package["only_mutate"]
    table["pytest_add_cli_args_test_selection"] = package["tests"]
    lines = ["[tool.mutmut]"] + [f"{k} = {_toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def prepare(work: Path, name: str, common: dict, package: dict, fresh: bool) -> Path:
    """Copy the tree into ``work/name`` (keeping mutmut's cache unless ``fresh``)."""
    scratch = work / name
    if fresh and scratch.exists():
        shutil.rmtree(scratch)
    # mutmut copies a source file into mutants/ only if it is not there yet: drop the copy
    # of any source that changed since, so that its mutants are generated again
    mutants = scratch / "mutants"
    for source in (ROOT / "cmmg_fmu").rglob("*.py"):
        copy = mutants / source.relative_to(ROOT)
        old = scratch / source.relative_to(ROOT)
        if copy.exists() and (not old.exists() or old.read_bytes() != source.read_bytes()):
            copy.unlink()
            copy.with_name(copy.name + ".meta").unlink(missing_ok=True)
    shutil.copytree(ROOT, scratch, ignore=IGNORE, dirs_exist_ok=True)
    text = (ROOT / "pyproject.toml").read_text()
    text = re.sub(
        r"^\[tool\.mutmut\]\n.*?(?=^\[)", mutmut_table(common, package), text, flags=re.S | re.M
    )
    (scratch / "pyproject.toml").write_text(text)
    return scratch


GENERATE = """
from mutmut.__main__ import copy_src_dir, create_mutants, store_lines_covered_by_tests
from mutmut.configuration import config, get_mutants_dir
from mutmut.mutation.trampoline import set_mutant_under_test
from mutmut.utils.file_utils import copy_also_copy_files, setup_source_paths
import os
set_mutant_under_test("mutant_generation")
config()
os.makedirs(get_mutants_dir(), exist_ok=True)
copy_src_dir(); copy_also_copy_files(); setup_source_paths(); store_lines_covered_by_tests()
create_mutants(1)
"""


def _env(scratch: Path) -> dict:
    env = dict(os.environ)
    # the mutated copy only: the worktree on PYTHONPATH would let tests import the original
    env["PYTHONPATH"] = str(scratch / "mutants")
    # the mutants are edits of the Python source: a compiled kernel beside kernel.py would run
    # instead of a mutated kernel.py (docs/model.md, decision 47)
    env["CMMG_PURE_PYTHON"] = "1"
    return env


def sample_names(scratch: Path, package: dict, size: int, seed: int) -> list[str]:
    """Generate the package's mutants (no test run) and draw ``size`` of them at random."""
    subprocess.run([sys.executable, "-c", GENERATE], cwd=scratch, env=_env(scratch), check=True)
    names = sorted(verdicts(scratch, package))
    if size >= len(names):
        return names
    return sorted(random.Random(seed).sample(names, size))


def run_mutmut(scratch: Path, package: dict, max_children: int, names: list[str]) -> int:
    argv = [sys.executable, "-m", "mutmut", "run", "--max-children", str(max_children)]
    argv += names or [package.get("mutants", "*")]
    return subprocess.call(argv, cwd=scratch, env=_env(scratch))


def verdicts(scratch: Path, package: dict, names: list[str] | None = None) -> dict[str, str]:
    """Mutant name -> mutmut's status, for the package's mutants (or those of ``names``)."""
    from mutmut.stats import status_by_exit_code

    pattern = package.get("mutants", "*")
    wanted = None if names is None else set(names)
    out = {}
    for meta in sorted((scratch / "mutants").rglob("*.py.meta")):
        codes = json.loads(meta.read_text()).get("exit_code_by_key", {})
        for key, code in codes.items():
            if fnmatch.fnmatch(key, pattern) and (wanted is None or key in wanted):
                out[key] = status_by_exit_code[code]
    return out


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson interval of a proportion k / n (the score of a random sample)."""
    if n == 0:
        return math.nan, math.nan
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def last_verdicts(work: Path, name: str, names: list[str] | None) -> dict[str, str]:
    """The verdicts of the last run of a package (``WORK/<package>.json``)."""
    last = json.loads((work / f"{name}.json").read_text())
    if "verdicts" in last:
        return last["verdicts"]
    not_killed = last["not_killed"]  # a file of an older version of this script
    if isinstance(not_killed, list):
        not_killed = dict.fromkeys(not_killed, "survived")
    return {n: not_killed.get(n, "killed") for n in names or not_killed}


def score(statuses: dict[str, str]) -> tuple[float | None, Counter]:
    counts = Counter(statuses.values())
    counted = sum(counts[s] for s in COUNTED)
    killed = sum(counts[s] for s in KILLED)
    return (killed / counted if counted else None), counts


def main(argv: list[str] | None = None) -> int:
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]
    packages = config["cmmg_mutation"]
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("packages", nargs="*", help=f"some of {', '.join(packages)} (all)")
    parser.add_argument("--work", default="/tmp/cmmg_mutation", help="scratch directory")
    parser.add_argument("--max-children", type=int, default=1, help="mutmut workers (1)")
    parser.add_argument("--fresh", action="store_true", help="forget mutmut's cached verdicts")
    parser.add_argument("--report-only", action="store_true", help="read verdicts, run nothing")
    parser.add_argument(
        "--sample",
        type=int,
        default=0,
        help="test a random sample of this many mutants per package (0: all); the score is "
        "then an estimate, printed with its 95 %% interval",
    )
    parser.add_argument("--seed", type=int, default=17, help="seed of the sample (17)")
    parser.add_argument(
        "--survivors",
        action="store_true",
        help="test again only the mutants of the last sample (or run) not killed, e.g. after "
        "adding tests; the score is over the whole sample",
    )
    args = parser.parse_args(argv)
    unknown = [p for p in args.packages if p not in packages]
    if unknown:
        parser.error(f"unknown package(s) {unknown}; known: {', '.join(packages)}")
    work = Path(args.work)
    summary = {}
    for name in args.packages or list(packages):
        package = packages[name]
        names_file = work / f"{name}.sample.json"
        if args.report_only:
            scratch = work / name
            names = json.loads(names_file.read_text()) if names_file.exists() else None
        else:
            scratch = prepare(work, name, config["mutmut"], package, args.fresh)
            names = None
            if args.survivors:
                names = json.loads(names_file.read_text()) if names_file.exists() else None
                previous = last_verdicts(work, name, names)
                again = sorted(k for k, v in previous.items() if v not in KILLED)
                if again:
                    run_mutmut(scratch, package, args.max_children, again)
            elif args.sample:
                names = sample_names(scratch, package, args.sample, args.seed)
                names_file.write_text(json.dumps(names))
            if not args.survivors:
                if not args.sample:
                    names_file.unlink(missing_ok=True)
                run_mutmut(scratch, package, args.max_children, names or [])
        statuses = verdicts(scratch, package, names)
        if args.survivors:
            # changed tests make mutmut forget its verdicts; a kill stays a kill (tests were
            # added, none removed), so the earlier kills are kept and the rest re-tested
            statuses = previous | {k: v for k, v in statuses.items() if k in again}
        value, counts = score(statuses)
        survivors = sorted(k for k, s in statuses.items() if s not in KILLED)
        counted = sum(counts[s] for s in COUNTED)
        summary[name] = {
            "score": value,
            "interval_95": wilson(sum(counts[s] for s in KILLED), counted) if names else None,
            "sampled": bool(names),
            "counts": dict(counts),
            "not_killed": {k: statuses[k] for k in survivors},
            "verdicts": statuses,
        }
        (work / f"{name}.json").write_text(json.dumps(summary[name], indent=1))
    print(f"\n{'package':<10} {'mutants':>7} {'killed':>6} {'survived':>8} {'no test':>7}  score")
    for name, s in summary.items():
        c = Counter(s["counts"])
        text = "-" if s["score"] is None else f"{100 * s['score']:.1f} %"
        if s["interval_95"]:
            low, high = s["interval_95"]
            text += f" (sample; 95 % interval {100 * low:.0f}-{100 * high:.0f} %)"
        print(
            f"{name:<10} {sum(c.values()):7d} {c['killed'] + c['timeout']:6d} "
            f"{c['survived']:8d} {c['no tests']:7d}  {text}"
        )
    print(f"survivors: {work}/PACKAGE.json; see one: cd {work}/PACKAGE && mutmut show NAME")
    return 0


if __name__ == "__main__":
    sys.exit(main())
