"""The ``cmmg`` command line: one module per command group, each parsing its arguments and
calling the library below it."""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import signal
import sys
import threading
import warnings

from ..cosim.fmu_cache import FMUCacheError
from ..cosim.interrupts import Interrupted

#: The command-group modules, in the order of ``cmmg --help``.
COMMAND_GROUPS = ("build", "explore", "calibrate", "run", "reproduce", "sweep", "ssp")


def parser() -> argparse.ArgumentParser:
    """The ``cmmg`` argument parser with every sub-command.

    The command groups are imported here, not when this module is: ``main`` has set its
    signal handlers by then. Imported with this module they were a tenth of a second of
    start-up in which SIGTERM killed the process without a word and SIGINT printed a
    traceback (benchmarks/interrupts.py)."""
    top = argparse.ArgumentParser(
        prog="cmmg", description="The CMMG bladder FMU and its G&R master."
    )
    sub = top.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_GROUPS:
        importlib.import_module(f".{name}", __name__).register(sub)
    return top


class _Stop:
    """SIGINT and SIGTERM as ``Interrupted``, raised once: a second signal while the command
    cleans up (closes the FMU, removes temporary files) is not allowed to cut that short."""

    def __init__(self):
        self.signum: int | None = None

    def __call__(self, signum: int, frame) -> None:
        if self.signum is None:
            self.signum = signum
            # Dask's scheduler and workers log the tasks and connections that stopping cancels;
            # the one line of main() says what matters.
            logging.getLogger("distributed").setLevel(logging.CRITICAL + 1)
            raise Interrupted(signum)


def _one_line_warning(message, category, filename, lineno, line=None) -> str:
    """A warning as the command's other messages are: one line (Python's default adds the
    source line that raised it)."""
    return f"cmmg: {category.__name__}: {message}\n"


def main(argv: list[str] | None = None) -> int:
    """Run one ``cmmg`` command; returns its exit code (128 + signal number if stopped)."""
    stop = _Stop()
    previous = {}
    if threading.current_thread() is threading.main_thread():  # signal's own restriction
        previous = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
    args = None
    formatwarning, warnings.formatwarning = warnings.formatwarning, _one_line_warning
    try:
        args = parser().parse_args(argv)
        return args.func(args)
    except BrokenPipeError:  # stdout closed early (``cmmg scenarios | head``): quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except FMUCacheError as err:  # a cached FMU that is not this user's own
        print(f"cmmg {args.command if args else 'cmmg'}: {err}", file=sys.stderr)
        return 1
    except OSError as err:  # a file or directory the command cannot read or write
        where = f": {err.filename}" if err.filename else ""
        command = args.command if args else "cmmg"
        print(f"cmmg {command}: {err.strerror or err}{where}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as err:
        signum = getattr(err, "signum", stop.signum or signal.SIGINT)
        name = signal.Signals(signum).name
        if args is None:  # while the commands were still loading
            words = [a for a in (sys.argv[1:] if argv is None else argv) if not a.startswith("-")]
            command = f"cmmg {words[0]}" if words else "cmmg"
            print(
                f"{command}: stopped by {name}; nothing was written (it was still starting)",
                file=sys.stderr,
            )
            return 128 + signum
        kept = getattr(args, "interrupted", None)
        what = kept(args) if kept else "nothing was written"
        print(f"cmmg {args.command}: stopped by {name}; {what}", file=sys.stderr)
        return 128 + signum
    finally:
        warnings.formatwarning = formatwarning
        # The program itself (``cmmg``, no argv given) has done its work and only exits now: a
        # signal that lands during that exit is ignored, or it would end the process silently
        # (rc -15, found by benchmarks/interrupts.py). A caller of main(argv) gets its own back.
        for s, handler in previous.items():
            signal.signal(s, signal.SIG_IGN if argv is None else handler)
