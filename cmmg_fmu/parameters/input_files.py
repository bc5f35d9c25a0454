"""Reading an input file the user names: only a regular file, and only up to a size.

A FIFO named as a scenario blocked the program at 0 % CPU, ``/dev/zero`` was read until
MemoryError. Here the file is opened without blocking (O_NONBLOCK: a FIFO with no writer
opens at once), checked with fstat to be a regular file, and read to at most ``limit`` bytes.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

#: Bytes an input TOML file (scenario, parameter set, lab data, sweep) may have: the shipped
#: ones are under 10 kB.
TOML_LIMIT = 4 << 20
#: Bytes a CSV inflow series may have: MAX_POINTS rows of two numbers, with room.
CSV_LIMIT = 64 << 20


class InputFileError(OSError):
    """The path names something that is not a regular file, or one too large to read."""


def _kind(mode: int) -> str:
    for test, name in (
        (stat.S_ISDIR, "a directory"),
        (stat.S_ISFIFO, "a FIFO (named pipe)"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return name
    return "not a regular file"


def read_bytes(path: str | Path, limit: int) -> bytes:
    """The content of the regular file ``path``; InputFileError (its strerror says what the
    path is) for anything else or a file over ``limit`` bytes, OSError as open raises it."""
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            err = InputFileError(f"{_kind(mode)}, not a regular file")
            err.strerror = str(err)
            raise err
        os.set_blocking(fd, True)
        with os.fdopen(os.dup(fd), "rb") as file:
            data = file.read(limit + 1)
    finally:
        os.close(fd)
    if len(data) > limit:
        err = InputFileError(f"larger than {limit:,} bytes, more than an input file of this kind")
        err.strerror = str(err)
        raise err
    return data
