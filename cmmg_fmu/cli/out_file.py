"""``--out FILE`` of the commands that write one file: never an existing file without
``--force``, never one of the command's own inputs."""

from __future__ import annotations

import sys
from pathlib import Path


def refused(command: str, out: str | Path, force: bool, inputs: tuple = ()) -> bool:
    """True, after one line on stderr, if ``out`` must not be written: a directory, one of
    ``inputs`` (even with --force), or an existing file without ``force``."""
    path = Path(out)
    why = None
    if path.is_dir():
        why = f"--out {path} is a directory; give the name of a file"
    elif any(path.exists() and Path(i).exists() and path.samefile(i) for i in inputs if i):
        why = f"--out {path} is one of this command's inputs; write the result elsewhere"
    elif (path.exists() or path.is_symlink()) and not force:
        why = f"{path} exists; pass --force to replace it"
    if why is not None:
        print(f"cmmg {command}: {why}", file=sys.stderr)
    return why is not None


def add_force(parser) -> None:
    parser.add_argument("--force", action="store_true", help="replace an existing --out file")
