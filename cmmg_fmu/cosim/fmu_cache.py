"""One place for the built FMUs, reused while what goes into them is unchanged.

An FMU is built from the package subset it ships (``fmu_build.PACKAGE_SUBSET``: the slaves,
the physics and the parameters), the build code and status shim in ``fmu_build/``, and the
pythonfmu, Cython, C compiler and Python it is built with. The cache directory of a build is
named by a SHA-256 digest of exactly these, so an edit to any of them selects a new directory
and the next command builds afresh, while an unchanged tree reuses the FMUs (building one
takes about a second, most of it the C compiler; the segment kernel's compile, about 15 s,
is kept apart in ``kernel/`` and reused while its own inputs stay unchanged:
fmu_build/kernel.py). The cache is ``$CMMG_FMU_CACHE``, else
``$XDG_CACHE_HOME/cmmg-fmu``, else ``~/.cache/cmmg-fmu``.
"""

from __future__ import annotations

import ast
import contextlib
import hashlib
import importlib.util
import os
import platform
import shutil
import stat
import subprocess
import sys
from importlib import metadata
from pathlib import Path

#: FMU file names of the built-in slaves (as ``fmu_build.SLAVES``, without importing
#: pythonfmu just to look a name up).
FMU_NAMES = {
    "bladder": "CMMGBladder.fmu",
    "linear_urethra": "LinearUrethra.fmu",
    "purr_urethra": "PURRUrethra.fmu",
    "griffiths_urethra": "GriffithsUrethra.fmu",
    "diurnal_inflow": "DiurnalInflow.fmu",
}

_PACKAGE = Path(__file__).resolve().parents[1]  # cmmg_fmu/


def cache_root() -> Path:
    """The directory that holds one sub-directory per build input digest."""
    if os.environ.get("CMMG_FMU_CACHE"):
        return Path(os.environ["CMMG_FMU_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "cmmg-fmu"


def _package_subset(build_py: Path) -> tuple[str, ...]:
    """``PACKAGE_SUBSET`` of fmu_build/build.py, read from its source: importing the builder
    imports pythonfmu, a noticeable part of a cached ``cmmg run``."""
    for node in ast.parse(build_py.read_text()).body:
        if isinstance(node, ast.Assign | ast.AnnAssign):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            if any(getattr(t, "id", None) == "PACKAGE_SUBSET" for t in targets):
                return tuple(ast.literal_eval(node.value))
    raise RuntimeError(f"{build_py} defines no PACKAGE_SUBSET")


def _sources() -> list[Path]:
    """Every file whose content goes into an FMU or decides how it is built."""
    spec = importlib.util.find_spec("fmu_build")
    if spec is None or spec.origin is None:
        raise RuntimeError("the fmu_build package (which builds the FMUs) is not installed")
    builder_dir = Path(spec.origin).resolve().parent
    files = [p for p in builder_dir.rglob("*") if p.suffix in (".py", ".c") and p.is_file()]
    for entry in _package_subset(builder_dir / "build.py"):
        path = _PACKAGE / entry
        files += [p for p in path.rglob("*.py")] if path.is_dir() else [path]
    return sorted(p for p in files if "__pycache__" not in p.parts)


def _compiler() -> str:
    """The C compiler that builds the shim and the segment kernel, with its version (its
    first ``--version`` line: fmu_build/kernel.py's compiler_identity, without importing
    fmu_build, which imports pythonfmu)."""
    compiler = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc") or "none"
    try:
        out = subprocess.run([compiler, "--version"], capture_output=True, text=True).stdout
    except OSError:
        return compiler
    return f"{compiler}: {out.splitlines()[0] if out else ''}"


def digest() -> str:
    """SHA-256 over the FMU's inputs (file paths and contents) and the tool versions."""
    h = hashlib.sha256()
    for tool in ("pythonfmu", "fmpy", "cython"):
        try:
            h.update(f"{tool}={metadata.version(tool)}\n".encode())
        except metadata.PackageNotFoundError:
            h.update(f"{tool}=none\n".encode())
    h.update(f"{sys.version}\n{platform.machine()}\n{_compiler()}\n".encode())
    for path in _sources():
        rel = path.relative_to(_PACKAGE.parent) if path.is_relative_to(_PACKAGE.parent) else path
        h.update(f"{rel.as_posix()}\n".encode())
        h.update(hashlib.sha256(path.read_bytes()).digest())
    return h.hexdigest()


def cache_dir() -> Path:
    """The directory of the FMUs built from the current inputs."""
    return cache_root() / digest()[:16]


class FMUCacheError(RuntimeError):
    """A cached FMU this program will not run (not its own); the message says what to do."""


def _hash_path(fmu_path: Path) -> Path:
    """The SHA-256 of the FMU's bytes, recorded when this program built it."""
    return fmu_path.with_name(fmu_path.name + ".sha256")


def _file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as file:
        for block in iter(lambda: file.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _check_owned(path: Path) -> None:
    """Refuse a cache file or directory that another user owns or could write: an FMU is
    code, and one planted in a shared cache would run as the next user to run a command."""
    st = path.lstat()
    if st.st_uid != os.getuid():
        raise FMUCacheError(
            f"{path} in the FMU cache belongs to uid {st.st_uid}, not to you; cmmg runs only "
            "FMUs it built for you: set CMMG_FMU_CACHE to a directory of your own"
        )
    if st.st_mode & 0o022:
        raise FMUCacheError(
            f"{path} in the FMU cache is writable by others (mode {stat.S_IMODE(st.st_mode):o}); "
            "set CMMG_FMU_CACHE to a directory of your own, or chmod go-w it"
        )


def _why_rebuild(path: Path) -> str | None:
    """Why the cached FMU ``path`` (which exists) must be built again, or None if it is the
    one this program built there; FMUCacheError if it is not ours to replace."""
    _check_owned(path.parent)
    if path.is_symlink() or not path.is_file():
        return "it is not a regular file"
    _check_owned(path)
    recorded = _hash_path(path)
    if not recorded.is_file() or recorded.is_symlink():
        return "no hash was recorded when it was built"
    _check_owned(recorded)
    if recorded.read_text(encoding="ascii", errors="replace").strip() != _file_sha256(path):
        return "its content is not what was built (cut short or changed)"
    return None


def fmu(slave: str = "bladder", rebuild: bool = False) -> Path:
    """Path of the built-in ``slave``'s FMU in the cache, built there if it is missing (or if
    ``rebuild``), and also if it is not byte for byte the FMU this program built there (the
    SHA-256 recorded at the build). Built atomically, so concurrent commands at worst build
    it twice."""
    if slave not in FMU_NAMES:
        raise ValueError(f"slave {slave!r} is not one of the built-in FMUs: {', '.join(FMU_NAMES)}")
    directory = cache_dir()
    path = directory / FMU_NAMES[slave]
    why = "rebuild asked for" if rebuild else None
    if not rebuild and (path.exists() or path.is_symlink()):
        why = _why_rebuild(path)
        if why is None:
            return path
        print(f"cmmg: building {path.name} again: {why}", file=sys.stderr)
    directory.mkdir(mode=0o755, parents=True, exist_ok=True)  # writable by its owner only
    _check_owned(directory)
    from fmu_build import build_fmu

    # its "built ..." line is a note, not the command's output (which docs quote)
    with contextlib.redirect_stdout(sys.stderr):
        built = build_fmu(directory, slave)
    assert built == path, f"fmu_build named the FMU {built.name}, not {path.name}"
    _record_hash(path)
    return path


def _record_hash(path: Path) -> None:
    """Write the FMU's SHA-256 beside it, atomically (a reader sees the old hash or the new)."""
    recorded = _hash_path(path)
    tmp = recorded.with_name(f".{recorded.name}.{os.getpid()}.tmp")
    flags = os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NOFOLLOW
    with os.fdopen(os.open(tmp, flags, 0o644), "w", encoding="ascii") as file:
        file.write(_file_sha256(path) + "\n")
    os.replace(tmp, recorded)


def fmus_for_scenario(scenario, rebuild: bool = False) -> Path:
    """The bladder FMU and, beside it, the built-in urethra and inflow FMUs ``scenario``
    names; returns the bladder's path (the master looks for the others in its directory)."""
    from .builtin import INFLOW_MODELS, URETHRA_MODELS

    bladder = fmu("bladder", rebuild)
    for name in ((scenario.urethra or {}).get("model"), (scenario.inflow or {}).get("fmu")):
        entry = (URETHRA_MODELS | INFLOW_MODELS).get(name)
        if entry is not None:
            fmu(entry[0], rebuild)
    return bladder
