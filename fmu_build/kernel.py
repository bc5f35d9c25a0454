"""The compiled segment kernel (cmmg_fmu/physics/kernel.py) and how it is built: here for the
FMU, and by setup.py for ``pip install .``, with the same directives and flags (decision 48).

The flags keep IEEE double semantics, so that the compiled kernel gives the Python source's
numbers to the bit: no -ffast-math and no -march (no FMA, no reassociation),
``-ffp-contract=off`` (no fused multiply-add where a target has one), ``-fno-builtin-pow``
(GCC rewrites pow(x, 2.0) as x * x, which can differ in the last bit from the libm pow that
Python's ``**`` calls) and Cython's ``cpow=True`` (a double ** double stays a C pow, as
Python's float ** float is, instead of Cython's complex-aware power).

Imports only the standard library at module level: setup.py loads this file by path in an
isolated build environment.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path

log = logging.getLogger(__name__)

#: The kernel's source, relative to the package directory.
SOURCE = Path("physics") / "kernel.py"
DIRECTIVES = {"language_level": 3, "cpow": True, "embedsignature": True}
COMPILE_ARGS = ["-O2", "-ffp-contract=off", "-fno-builtin-pow", "-fno-fast-math"]
#: The module's name inside the binary, wherever it is shipped.
MODULE = "cmmg_fmu.physics.kernel"
#: Written beside the built module: the SHA-256 of the kernel.py it is built from, which
#: physics/kernel_loader.py compares with the source beside it (a stale build is not run).
DIGEST_FILE = "kernel.sha256"


def write_digest(source: Path, directory: Path) -> None:
    """Record in ``directory`` that its built kernel is built from ``source``."""
    digest = hashlib.sha256(source.read_bytes()).hexdigest()
    (directory / DIGEST_FILE).write_text(digest + "\n")


def cython_c_source(source: Path, module: str, out_dir: Path) -> Path:
    """Translate ``source`` to C as the module ``module`` (dotted) into ``out_dir``."""
    from Cython.Build import cythonize
    from setuptools import Extension

    extension = Extension(module, [str(source)])
    (built,) = cythonize(
        [extension], compiler_directives=DIRECTIVES, build_dir=str(out_dir), quiet=True,
        force=True,
    )  # fmt: skip
    return Path(built.sources[0])


def compiler_identity(compiler: str) -> str:
    """The first line of ``compiler --version`` (what the FMU cache key records)."""
    try:
        result = subprocess.run([compiler, "--version"], capture_output=True, text=True)
    except OSError as err:
        return f"{compiler}: {err}"
    return f"{compiler}: {result.stdout.splitlines()[0] if result.stdout else result.returncode}"


def _key(source: Path, compiler: str) -> str:
    """A digest of everything the built module depends on."""
    try:
        from Cython import __version__ as cython_version
    except ImportError:
        cython_version = "none"
    h = hashlib.sha256(source.read_bytes())
    for part in (DIRECTIVES, COMPILE_ARGS, cython_version, compiler_identity(compiler),
                 sysconfig.get_config_var("EXT_SUFFIX"), sys.version):  # fmt: skip
        h.update(f"\n{part}".encode())
    return h.hexdigest()[:16]


def _build(source: Path, compiler: str, target: Path) -> None:
    with tempfile.TemporaryDirectory(prefix="cmmg_kernel_") as tmp:
        c_file = cython_c_source(source, MODULE, Path(tmp))
        partial = Path(tmp) / target.name
        command = [
            compiler, "-shared", "-fPIC", *COMPILE_ARGS,
            f"-I{sysconfig.get_paths()['include']}", str(c_file), "-o", str(partial),
        ]  # fmt: skip
        result = subprocess.run(command, capture_output=True, text=True)
        if result.returncode != 0:
            raise RuntimeError(f"{' '.join(command)}\n{result.stderr.strip()}")
        target.parent.mkdir(parents=True, exist_ok=True)
        # a name of its own, then an atomic rename: concurrent builds (xdist workers, two
        # commands) each move a whole module into place
        fd, mine = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent)
        os.close(fd)
        shutil.copy2(partial, mine)
        os.replace(mine, target)


def compile_kernel(package: Path, compiler: str, cache: Path) -> Path | None:
    """Put the compiled ``package``/physics/kernel.py beside it and return its path; None,
    with a warning, where it cannot be built (no Cython, a compiler error): the package then
    runs the same source as Python (physics/kernel_loader.py).

    The module is built once per source, flags, Cython, compiler and Python into ``cache``
    (a C compile of about 15 s of CPU, which every FMU build would pay otherwise) and copied
    from there: it is built as ``cmmg_fmu.physics.kernel`` and imports under the FMU's own
    package name too (relative imports find it by file name; tests/test_kernel.py)."""
    source = package / SOURCE
    name = "kernel" + sysconfig.get_config_var("EXT_SUFFIX")
    built = cache / _key(source, compiler) / name
    try:
        if not built.exists():
            _build(source, compiler, built)
        target = source.with_name(name)
        shutil.copy2(built, target)
        write_digest(source, target.parent)
    except Exception as err:  # noqa: BLE001 (Cython's CompileError, OSError, ...): optional
        log.warning("the FMU ships the pure-Python kernel: compiling it failed (%s)", err)
        return None
    return target
