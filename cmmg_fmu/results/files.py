"""Result files of a G&R run: cycles.csv, summary.json, traces.json, traces.csv and figures,
atomically."""

from __future__ import annotations

import csv
import errno
import fcntl
import json
import math
import os
import platform
import re
import shutil
import stat
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from importlib import metadata
from pathlib import Path

from .. import __version__
from ..cosim.host import pid_alive
from ..fmu.interface import VARIABLES
from ..gr.master import TRACE_KEYS, RunResult
from .report import target_table, timeline


def versions() -> dict[str, str]:
    out = {"cmmg-fmu": __version__, "python": platform.python_version()}
    for pkg in ("pythonfmu", "fmpy", "numpy", "scipy", "matplotlib"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


class ResultDirError(RuntimeError):
    """A result directory that cannot be used now; the message says why and what to do."""


def lock_path(out_dir: str | Path) -> Path:
    """The lock file of ``out_dir``: beside it, hidden. ResultDirError if ``out_dir`` names
    no directory a result can replace (``/``, ``.``, ``..``: a result is moved into place)."""
    out_dir = Path(out_dir)
    if out_dir.name in ("", ".", ".."):
        raise ResultDirError(
            f"--out {out_dir} is not a directory a result can be moved to (the root, the "
            "current or a parent directory); give a new directory, e.g. results/run1"
        )
    return out_dir.with_name(f".{out_dir.name}.lock")


@contextmanager
def result_lock(out_dir: str | Path) -> Iterator[Path]:
    """Hold the one-writer lock of ``out_dir`` for the block (run, sweep, sham).

    An advisory ``flock`` on a hidden file beside the directory: the kernel releases it when
    the holder exits in any way (kill -9 included), so a stale lock never blocks. A second
    writer is refused at once with the holder's pid. The file is removed on release.
    """
    out_dir = Path(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    path = lock_path(out_dir)
    while True:
        fd = _open_lock(path)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "unknown"
            os.close(fd)
            raise ResultDirError(
                f"{out_dir} is being written by another process (pid {holder}, lock "
                f"{path}); wait for it to finish or use another --out"
            ) from None
        try:
            same = os.fstat(fd).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False
        if same:  # not a file that its last holder removed while we waited for it
            break
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
        remove_stale_temporaries(out_dir)
        yield path
    finally:
        try:
            os.unlink(path)
        finally:
            os.close(fd)


def _open_lock(path: Path) -> int:
    """The lock file, opened without following a symbolic link (one planted there would have
    its target truncated) and only if it is a regular file."""
    flags = os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK
    try:
        fd = os.open(path, flags, 0o644)
    except OSError as err:
        if err.errno == errno.ELOOP:
            raise ResultDirError(
                f"{path} is a symbolic link, not this program's lock file; remove it"
            ) from None
        raise
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise ResultDirError(f"{path} is not a regular file, so not this program's lock; remove it")
    return fd


def remove_stale_temporaries(out_dir: str | Path) -> list[Path]:
    """Remove the temporary result directories and checkpoint temporaries that processes
    killed with SIGKILL left beside ``out_dir``: only names of exactly this program's
    patterns (``atomic_directory``'s ``.NAME-PID-XXXXXXXX``, a directory; the checkpoint's
    ``checkpoint.json.PID.tmp``, a file; never a symbolic link) whose pid is not alive.
    Called under the directory's lock, so no live writer's files are touched."""
    out_dir = Path(out_dir)
    temporary_dir = re.compile(rf"\.{re.escape(out_dir.name)}-(\d+)-{_MKDTEMP_SUFFIX}")
    candidates = [(p, temporary_dir, True) for p in out_dir.parent.glob(f".{out_dir.name}-*-*")]
    partial = out_dir.with_name(out_dir.name + ".partial")
    if partial.is_dir() and not partial.is_symlink():
        candidates += [(p, _CHECKPOINT_TMP, False) for p in partial.glob("*.tmp")]
    removed = []
    for path, pattern, is_dir in candidates:
        match = pattern.fullmatch(path.name)
        if match is None or path.is_symlink() or path.is_dir() != is_dir:
            continue
        if not pid_alive(int(match.group(1))):
            if is_dir:
                shutil.rmtree(path, ignore_errors=True)
            else:
                path.unlink(missing_ok=True)
            removed.append(path)
    return removed


#: The random part of a name from tempfile.mkdtemp (its _RandomNameSequence: 8 characters).
_MKDTEMP_SUFFIX = "[a-z0-9_]{8}"
#: A checkpoint's temporary file (gr/master.py save_checkpoint).
_CHECKPOINT_TMP = re.compile(r"checkpoint\.json\.(\d+)\.tmp")


def _must_be_a_result(directory: Path, marker: str) -> None:
    if not (directory / marker).is_file() or (directory / marker).is_symlink():
        raise ResultDirError(
            f"{directory} has no {marker}, so it is not a result of this program; --force "
            "replaces only results: move it away yourself or use another --out"
        )


def backup_path(out_dir: str | Path) -> Path:
    """Where ``--force`` keeps the result it replaces."""
    out_dir = Path(out_dir)
    return out_dir.with_name(out_dir.name + ".previous")


def check_writable(out_dir: str | Path, replace: bool, marker: str = "summary.json") -> list[str]:
    """Refuse, before a run starts, a result directory that its end could not replace.

    Returns what replacing it will do (one line each), for the command to say before it
    does it. Raises
    ResultDirError if ``out_dir`` exists and ``replace`` is false, or if it or its backup
    is something other than a directory, or a directory without ``marker`` (the file each
    result of this program has): ``--force`` replaces results, never a user's directory.
    """
    out_dir = Path(out_dir)
    backup = backup_path(out_dir)
    notes = []
    if out_dir.exists() or out_dir.is_symlink():
        if not out_dir.is_dir() or out_dir.is_symlink():
            raise ResultDirError(f"{out_dir} exists and is not a result directory; remove it")
        if not replace:
            raise ResultDirError(
                f"{out_dir} exists; pass --force to replace it (it is kept as {backup.name})"
            )
        _must_be_a_result(out_dir, marker)
        if backup.exists() or backup.is_symlink():
            if not backup.is_dir() or backup.is_symlink():
                raise ResultDirError(
                    f"{backup} exists and is not a directory: --force keeps the replaced "
                    f"result there; remove or rename it"
                )
            _must_be_a_result(backup, marker)
            notes.append(f"--force will delete the older result {backup}")
        notes.append(f"--force will keep the replaced result as {backup}")
    return notes


@contextmanager
def atomic_directory(out_dir: str | Path, replace: bool = True) -> Iterator[Path]:
    """A temporary directory beside ``out_dir`` that replaces it only if the block succeeds.

    An interrupted run never leaves a half-written result that looks finished. An existing
    ``out_dir`` is kept as ``out_dir.previous`` (one generation: an older ``.previous`` is
    deleted; ``check_writable`` says so up front) if ``replace``, else ResultDirError.
    The temporary directory has a name unique to this process.
    """
    out_dir = Path(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    check_writable(out_dir, replace)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}-{os.getpid()}-", dir=out_dir.parent))
    try:
        yield tmp
        os.chmod(tmp, 0o777 & ~_umask())
        check_writable(out_dir, replace)
        if out_dir.exists():
            backup = backup_path(out_dir)
            if backup.exists():
                shutil.rmtree(backup)
            os.replace(out_dir, backup)
        os.replace(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_failure(err: OSError, out_dir: str | Path) -> str:
    """One line for an OSError while writing ``out_dir`` (disk full, read-only, ...)."""
    reason = {
        errno.ENOSPC: "the disk is full",
        errno.EROFS: "the file system is read-only",
        errno.EACCES: "permission denied",
        errno.EDQUOT: "the disk quota is exceeded",
    }.get(err.errno, err.strerror or str(err))
    where = f" ({err.filename})" if err.filename else ""
    return f"cannot write the results to {out_dir}: {reason}{where}"


def write_results(
    result: RunResult, out_dir: str | Path, replace: bool = True, pool=None, every_figure=False
) -> Path:
    """Write cycles.csv, summary.json, traces.json, traces.csv and the key
    figures (``every_figure``: all of them) into ``out_dir`` (the figures drawn in ``pool``,
    a ``figures.worker_pool``, if given)."""
    with atomic_directory(out_dir, replace) as tmp:
        write_csv(tmp / "cycles.csv", clinical_classes_worded(result))
        obstructed = result.scenario.obstruction is not None
        summary = {
            "scenario": result.scenario.to_dict(),
            "parameters": result.values,
            "versions": versions(),
            "targets": target_table(result.rows, obstructed, result.data),
            "timeline": timeline(result.rows, obstructed),
        }
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
        traces = {str(day): trace for day, trace in result.traces.items()}
        (tmp / "traces.json").write_text(json.dumps(traces))
        write_traces_csv(tmp / "traces.csv", result.traces)
        if result.scenario.figures:
            from .figures import KEY_FIGURES, run_figures

            run_figures(result, tmp, pool, None if every_figure else KEY_FIGURES)
    return Path(out_dir)


#: Said after a BOOI or BCI class of a rat's void in cycles.csv: the classes are criteria for men.
NOT_A_RAT_CLASS = " (ICS criteria for men)"


def clinical_classes_worded(result: RunResult) -> list[dict]:
    """The rows as cycles.csv holds them: for a rat parameter set, each BOOI and BCI class
    says that it is a human criterion (the ICS nomogram's zones are men's)."""
    from .figures import is_rat

    if not is_rat(result):
        return result.rows
    keys = ("BOOI_class", "BCI_class")
    return [r | {k: r[k] + NOT_A_RAT_CLASS for k in keys if r.get(k)} for r in result.rows]


class ResultFileError(ValueError):
    """A result file (cycles.csv, summary.json, traces.json) that is not what ``cmmg run``
    writes: truncated, garbled or edited; the message names the file and what is wrong."""


def read_cycles(path: str | Path) -> list[dict]:
    """Rows of a cycles.csv with numbers parsed. ResultFileError if it is damaged."""
    try:
        with open(path, newline="") as f:
            return [
                {k: (v if k == "phase" or k.endswith("_class") else float(v))
                 for k, v in row.items()}
                for row in csv.DictReader(f)
            ]  # fmt: skip
    except (ValueError, TypeError, AttributeError, csv.Error) as err:
        # A short row gives None for its missing fields, a long one a list under the key None.
        raise ResultFileError(f"{path}: damaged, not a cycles table of cmmg run ({err})") from None


def read_json_object(path: str | Path) -> dict:
    """The JSON object in ``path`` (summary.json, traces.json). ResultFileError if the file
    is not valid JSON text or holds something other than an object."""
    try:
        value = json.loads(Path(path).read_bytes())
    except ValueError as err:  # JSONDecodeError and UnicodeDecodeError are ValueErrors
        raise ResultFileError(f"{path}: damaged, not valid JSON ({err})") from None
    if not isinstance(value, dict):
        raise ResultFileError(f"{path}: damaged, holds a {type(value).__name__}, not an object")
    return value


def write_csv(path: Path, rows: list[dict]) -> None:
    """Rows of dicts as CSV (the keys of the first row are the columns)."""
    with path.open("w", newline="") as f:
        if not rows:
            return
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def _trace_columns() -> dict[str, str]:
    """traces.csv's header -> the key of a trace sample: ``day`` is the scenario's trace day
    (days from the obstruction), ``t`` the time from that void's trigger, the outputs with
    the FMU's own unit in brackets, and ``phase`` the FMU's phase code
    (``fmu.interface.PHASES``: 0 filling, 1 contraction, 2 voiding, 3 relaxation, 4 leaking)."""
    units = {v.name: v.unit for v in VARIABLES}
    return {
        "day [d]": "day",
        "t [s]": "time",
        **{f"{name} [{units[name]}]": name for name in TRACE_KEYS},
        "phase": "phase",
    }


def write_traces_csv(path: Path, traces: dict[float, list[dict]]) -> None:
    """The traced voids as one long table, a row per sample, days in order; all numbers, so
    that pandas, numpy and fmpy.util.read_csv read it (a value a sample lacks is nan)."""
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        columns = _trace_columns()
        writer.writerow(columns)
        for day in sorted(traces):
            for sample in traces[day]:
                values = sample | {"day": day}
                writer.writerow(_literal(values.get(key, math.nan)) for key in columns.values())


def _literal(x: float | int) -> str:
    """The shortest text that reads back to the same number (numpy scalars included)."""
    return str(int(x)) if isinstance(x, int) else repr(float(x))
