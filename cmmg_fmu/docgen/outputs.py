"""Command output quoted in the docs, kept equal to what the command prints today.

A page quotes a command's output in a block

    <!-- output: cmmg calibrate scenarios/data/sham_rat.toml --out results/sham_params.toml -->
    ```text
    ...what it prints...
    ```
    <!-- /output -->

``python -m cmmg_fmu.docgen.outputs docs/*.md README.md`` runs each command and rewrites its
block; tests/test_docs_outputs.py runs them again and fails on any difference. Commands run
in a fresh directory that links a checkout's ``scenarios/`` and ``examples/``, so relative
result paths (``results/...``) are printed as a user who ran them in a clone sees them. The
checkout is passed in, not found from this file: an installed package (site-packages) has
no ``scenarios/`` beside it.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
import tempfile
from pathlib import Path

BLOCK = re.compile(
    r"<!-- output: (?P<command>[^\n]+?) -->\n```text\n(?P<body>.*?)```\n<!-- /output -->", re.S
)


def blocks(text: str) -> list[tuple[str, str]]:
    """(command, quoted output) of every output block of a page."""
    return [(m["command"], m["body"]) for m in BLOCK.finditer(text)]


def output(command: str, checkout: Path) -> str:
    """What ``command`` (``cmmg ...`` or ``python ...``) prints on stdout, run in a scratch
    directory beside the scenario files of ``checkout`` (a clone of the repository), with
    that checkout's package first on the path."""
    argv = shlex.split(command)
    if argv[0] == "cmmg":
        argv = [sys.executable, "-m", "cmmg_fmu.cli", *argv[1:]]
    elif argv[0] == "python":
        argv = [sys.executable, *argv[1:]]
    with tempfile.TemporaryDirectory(prefix="cmmg_docs_") as tmp:
        for name in ("scenarios", "examples", "benchmarks"):
            os.symlink(checkout / name, Path(tmp) / name)
        done = subprocess.run(
            argv,
            cwd=tmp,
            capture_output=True,
            text=True,
            timeout=1800,
            env=os.environ | {"PYTHONPATH": str(checkout)},
        )
    if done.returncode != 0:
        raise RuntimeError(f"{command} failed (rc {done.returncode}):\n{done.stderr[-2000:]}")
    return done.stdout


def update(path: Path, checkout: Path) -> int:
    """Rewrite every output block of ``path`` with today's output; returns how many."""
    text = path.read_text()

    def fresh(m: re.Match) -> str:
        body = output(m["command"], checkout)
        return f"<!-- output: {m['command']} -->\n```text\n{body}```\n<!-- /output -->"

    new, count = BLOCK.subn(fresh, text)
    path.write_text(new)
    return count


if __name__ == "__main__":
    for name in sys.argv[1:]:
        print(f"{name}: {update(Path(name), Path.cwd())} blocks")
