"""Build ``CMMGBladder.fmu``: pythonfmu's FMU, post-processed into a conforming FMI 2.0 FMU.

pythonfmu 0.7 alone ships an FMU that can never return fmi2Error and whose modelDescription
lacks units, ranges and the model structure. The build therefore
  1. stages the package subset the slave needs (``PACKAGE_SUBSET``) under a top-level name of
     its own, ``cmmg_fmu_<modelIdentifier>_<GUID hex>``, and a generated entry script
     ``<that name>_slave.py`` that imports the slave class from it, and lets pythonfmu build
     from there (see "Self-contained FMUs" below);
  2. replaces the modelDescription with one written from the interface table, with the GUID
     the package name was derived from;
  3. moves the copy of pythonfmu's Python part that pythonfmu ships as ``resources/pythonfmu``
     into the package, as ``<package>._pythonfmu``;
  4. renames pythonfmu's binary to ``<id>_pythonfmu.so`` and puts the status shim
     (``shim/fmi2_status_shim.c``, compiled here) in its place as ``<id>.so``;
  5. drops every platform but the one whose shim was compiled;
  6. adds each Python file's compiled module for the building interpreter (``_bytecode``);
and writes the result atomically.

Self-contained FMUs. pythonfmu's binary puts ``resources/`` first on ``sys.path`` and imports
the module named in ``resources/slavemodule.txt`` with ``PyImport_ImportModule``, so every
module an FMU imports is looked up in ``sys.modules`` first: under a shared name (``cmmg_fmu``,
``pythonfmu``) an FMU runs whatever the host or an earlier FMU imported under that name, from
a directory that may be gone. Under the per-build name nothing else can have imported it: any
number of our FMUs, of any versions, and a host that imports ``cmmg_fmu`` or another pythonfmu
coexist in one process, and each instance runs the code inside its own FMU. The package works
under any name because it imports itself relatively; nothing is rewritten at build time. Two
instances of one FMU file share its modules (same GUID, same code).
"""

from __future__ import annotations

import contextlib
import logging
import os
import platform
import py_compile
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import uuid
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Collection, Iterator
from pathlib import Path

from pythonfmu.builder import FmuBuilder

import cmmg_fmu
from cmmg_fmu.cosim.fmu_cache import cache_root

from .kernel import compile_kernel
from .model_description import rewrite_model_description

log = logging.getLogger(__name__)

SHIM_SOURCE = Path(__file__).parent / "shim" / "fmi2_status_shim.c"
#: Work directories of builds, in the temporary directory: this prefix, the builder's pid,
#: "-" and tempfile's 8 random characters.
WORK_PREFIX = "cmmg_fmu_build_"
PACKAGE_DIR = Path(cmmg_fmu.__file__).parent
#: What of ``cmmg_fmu`` the slave imports; the rest (master, CLI) stays out of the FMU.
PACKAGE_SUBSET = ("__init__.py", "physics", "parameters", "fmu")
#: Where the package looks for its own pythonfmu (cmmg_fmu/fmu/pythonfmu_api.py).
VENDORED_PYTHONFMU = "_pythonfmu"
#: pythonfmu's command-line modules import ``pythonfmu`` by absolute name; a slave never needs
#: them, so the vendored copy leaves them out (the rest of pythonfmu imports itself relatively).
PYTHONFMU_LEFT_OUT = ("__main__.py", "csvbuilder.py", "deploy.py")
PLATFORM = "linux64"  # the only platform the shim is written for (dlfcn, ELF)
#: The tag of this interpreter's compiled modules (cpython-311); None: it writes none.
CACHE_TAG = sys.implementation.cache_tag


#: Every FMU of the project: slave name -> FMU file name.
SLAVES = {
    "bladder": "CMMGBladder.fmu",
    "linear_urethra": "LinearUrethra.fmu",
    "purr_urethra": "PURRUrethra.fmu",
    "griffiths_urethra": "GriffithsUrethra.fmu",
    "diurnal_inflow": "DiurnalInflow.fmu",
}


class BuildError(RuntimeError):
    """The FMU cannot be built; the message says what is missing or wrong."""


def find_compiler() -> str:
    """Path of the C compiler: $CC if set, else cc, else gcc."""
    wanted = os.environ.get("CC")
    candidates = [wanted] if wanted else ["cc", "gcc"]
    for name in candidates:
        path = shutil.which(name)
        if path:
            return path
    source = " (from $CC)" if wanted else ""
    raise BuildError(
        f"no C compiler found (looked for {' and '.join(candidates)}{source}): the FMU needs "
        "its status shim compiled so that it can return fmi2Error, and is not built without "
        "it; install one, e.g. `apt-get install gcc`"
    )


def _check_platform() -> None:
    machine = platform.machine().lower()
    if not (sys.platform.startswith("linux") and machine in ("x86_64", "amd64")):
        raise BuildError(
            f"the status shim is built for {PLATFORM} (Linux x86_64) only, not for "
            f"{sys.platform}/{machine}"
        )


def _slave_script(slave: str) -> Path:
    """A path to a stand-alone slave script (``*.py``)."""
    script = Path(slave)
    if not script.is_file():
        raise BuildError(f"slave script {script} does not exist")
    return script


def package_name(identifier: str, guid: str) -> str:
    """The top-level module name of the package inside the FMU ``identifier`` built with
    ``guid``: ``cmmg_fmu_<identifier>_<guid hex>``."""
    return f"{PACKAGE_DIR.name}_{identifier}_{uuid.UUID(guid).hex}"


#: The generated entry module of an FMU. pythonfmu 0.7's binary (PySlaveInstance.cpp,
#: findClass) imports it, executes its text again in its namespace, takes the Fmi2Slave
#: subclass with the deepest MRO found there, and then releases one reference to the module's
#: dict that it never took (PyModule_GetDict lends it). The dict's count thus falls one short
#: per instantiation: it is freed while the module still uses it, at the second instantiation
#: if nothing else holds it ("module has no attribute"), or at the interpreter's exit
#: ("corrupted double-linked list", SIGABRT; the slave module that was the entry script up to
#: 0.1.0 had this). Each execution of the text, on import and before each instantiation,
#: therefore takes one reference that nothing gives back: one more than pythonfmu releases,
#: so the dict outlives the process's clean-up (tests/test_interop.py checks the count).
ENTRY_TEMPLATE = '''"""Entry of {fmu_name}, generated by fmu_build: its slave class, from the
package that this FMU ships."""

import ctypes

from {package}.fmu.{slave}_slave import {cls}

# pythonfmu releases a reference to this dict per instantiation that it never took; take one
# per execution of this text, for good (fmu_build.build.ENTRY_TEMPLATE).
ctypes.pythonapi.Py_IncRef(ctypes.py_object(globals()))

__all__ = ["{cls}"]
'''


def _entry_script(package: str, slave: str, cls: str, fmu_name: str) -> str:
    """The generated module that pythonfmu's binary imports (see ENTRY_TEMPLATE)."""
    return ENTRY_TEMPLATE.format(package=package, slave=slave, cls=cls, fmu_name=fmu_name)


def _stage_entry(slave: str, guid: str, stage: Path) -> tuple[Path, str]:
    """Stage the package subset under its unique name and the entry script importing the
    slave class ``SLAVES[slave]`` from it; returns (entry script, package name)."""
    cls = Path(SLAVES[slave]).stem
    package = package_name(cls, guid)
    _copy_package(stage / package)
    entry = stage / f"{package}_slave.py"
    entry.write_text(_entry_script(package, slave, cls, SLAVES[slave]))
    return entry, package


def _stage(script: Path, stage: Path) -> Path:
    """Copy a stand-alone slave script into ``stage`` under a unique module name."""
    staged = stage / f"cmmg_{script.stem}.py"
    shutil.copy2(script, staged)
    return staged


def _copy_package(package: Path) -> None:
    """Copy ``PACKAGE_SUBSET`` of cmmg_fmu to ``package`` (a new directory)."""
    package.mkdir()
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.so", "*.c")  # compile_kernel
    for item in PACKAGE_SUBSET:
        source = PACKAGE_DIR / item
        if source.is_dir():
            shutil.copytree(source, package / item, ignore=ignore)
        elif source.is_file():
            shutil.copy2(source, package / item)
        else:
            raise BuildError(f"{source} is missing; the slave needs it inside the FMU")


@contextlib.contextmanager
def _import_state_restored(stage: Path, package: str | None = None) -> Iterator[None]:
    """Undo pythonfmu's import side effects on this process.

    build_FMU leaves the staging directory on sys.path and the slave's modules in sys.modules;
    both would point at a deleted directory and shadow the FMU's own copy of the modules when
    the FMU is later loaded into this same process.
    """
    path = list(sys.path)
    modules = set(sys.modules)
    try:
        yield
    finally:
        sys.path[:] = path
        for name in set(sys.modules) - modules:
            origin = getattr(sys.modules[name], "__file__", None) or ""
            own = package is not None and (name == package or name.startswith(f"{package}."))
            if own or origin.startswith(str(stage)):
                del sys.modules[name]


def libpython() -> str:
    """The shared CPython library the FMU's code needs in a host that is not Python.

    The path of this interpreter's libpython, or, for an interpreter built without one
    (``--enable-shared`` off), the library's usual file name for the loader to find.
    """
    version = sysconfig.get_config_var("VERSION") or f"{sys.version_info[0]}.{sys.version_info[1]}"
    soname = f"libpython{version}{sys.abiflags}.so.1.0"
    if sysconfig.get_config_var("Py_ENABLE_SHARED"):
        name = sysconfig.get_config_var("INSTSONAME") or soname
        path = Path(sysconfig.get_config_var("LIBDIR") or "") / name
        if path.is_file():
            return str(path)
    return soname


def _remove_stale_work_dirs() -> None:
    """Remove the work directories of builds killed with SIGKILL (no cleanup ran): this
    user's, of exactly the pattern of WORK_PREFIX, whose pid is gone."""
    pattern = re.compile(rf"{WORK_PREFIX}(\d+)-[a-z0-9_]{{8}}")
    for path in Path(tempfile.gettempdir()).glob(f"{WORK_PREFIX}*-*"):
        match = pattern.fullmatch(path.name)
        if match is None or path.is_symlink() or not path.is_dir():
            continue
        if path.stat().st_uid == os.getuid() and not _pid_alive(int(match.group(1))):
            shutil.rmtree(path, ignore_errors=True)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # another user's process
    return True


#: How the status shims (FMI 2 here, FMI 3 in fmi3.py) are compiled: a shared library that
#: exports only the FMI functions.
SHIM_FLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-pthread", "-Wall",
              "-Wextra")  # fmt: skip


def _compile_shim(compiler: str, identifier: str, guid: str, out: Path) -> None:
    if not identifier.isidentifier() or not all(c.isalnum() or c in "-" for c in guid):
        raise BuildError(f"unexpected modelIdentifier {identifier!r} or GUID {guid!r}")
    library = libpython()
    for path in (library, sys.executable):
        if '"' in path or "\\" in path:
            raise BuildError(f"cannot embed the path {path!r} in the status shim")
    command = [
        compiler,
        *SHIM_FLAGS,
        f'-DSHIM_INNER_LIBRARY="{identifier}_pythonfmu.so"',
        f'-DSHIM_GUID="{guid}"',
        f'-DSHIM_PYTHON_VERSION="{sys.version_info[0]}.{sys.version_info[1]}"',
        f'-DSHIM_LIBPYTHON="{library}"',
        f'-DSHIM_PYTHON_EXECUTABLE="{sys.executable}"',
        "-o",
        str(out),
        str(SHIM_SOURCE),
        "-ldl",
    ]
    result = subprocess.run(command, capture_output=True, text=True, check=False)
    if result.returncode != 0:
        raise BuildError(f"compiling the status shim failed:\n{' '.join(command)}\n{result.stderr}")
    if result.stderr.strip():
        log.warning("status shim compiler output:\n%s", result.stderr.strip())


def _interface_table(module_name: str, shown: str) -> list:
    """The interface table of the slave module ``module_name``: its ``VARIABLES``."""
    module = sys.modules.get(module_name)
    table = getattr(module, "VARIABLES", None)
    if not table:
        raise BuildError(f"slave script {shown} defines no VARIABLES interface table")
    return list(table)


def _resource_name(
    name: str,
    package: str | None,
    builder: str = "pythonfmu",
    left_out: Collection[str] = PYTHONFMU_LEFT_OUT,
    vendored: str = VENDORED_PYTHONFMU,
) -> str | None:
    """Where a file of the FMU that ``builder`` (pythonfmu or pythonfmu3) made goes: the
    builder's own copy of its Python part moves into the package as ``vendored`` (``None``:
    left out); everything else stays."""
    prefix = f"resources/{builder}/"
    if package is None or not name.startswith(prefix):
        return name
    rest = name[len(prefix) :]
    if rest in left_out:
        return None
    return f"resources/{package}/{vendored}/{rest}"


def _post_process(
    raw: Path,
    target: Path,
    compiler: str,
    work: Path,
    variables: list,
    guid: str | None = None,
    package: str | None = None,
) -> None:
    """Write ``target`` from pythonfmu's FMU ``raw`` with the shim and the new description.

    ``guid`` replaces pythonfmu's GUID; with ``package``, pythonfmu's Python part moves into
    that package of the FMU."""
    with zipfile.ZipFile(raw) as source:
        description = source.read("modelDescription.xml")
        root = ET.fromstring(description)
        co_simulation = root.find("CoSimulation")
        identifier = co_simulation.get("modelIdentifier", "") if co_simulation is not None else ""
        if guid is not None:
            root.set("guid", guid)
            description = ET.tostring(root, encoding="UTF-8")
        guid = root.get("guid", "")
        binary = f"binaries/{PLATFORM}/{identifier}.so"
        inner = f"binaries/{PLATFORM}/{identifier}_pythonfmu.so"
        if binary not in source.namelist():
            raise BuildError(f"pythonfmu's FMU has no {binary}")
        shim = work / f"{identifier}.so"
        _compile_shim(compiler, identifier, guid, shim)
        new_description = rewrite_model_description(description, variables)

        with zipfile.ZipFile(target, "w", compression=zipfile.ZIP_DEFLATED) as out:
            out.writestr("modelDescription.xml", new_description)
            dropped = []
            for info in source.infolist():
                if info.filename == "modelDescription.xml" or info.is_dir():
                    continue
                if info.filename.startswith("binaries/") and not info.filename.startswith(
                    f"binaries/{PLATFORM}/"
                ):
                    dropped.append(info.filename)
                    continue
                name = _resource_name(info.filename, package)
                if name is None:
                    continue
                data = source.read(info)
                if info.filename == binary:
                    info = _renamed(info, inner)
                elif name != info.filename:
                    info = _renamed(info, name)
                out.writestr(info, data, compress_type=zipfile.ZIP_DEFLATED)
                if name.startswith("resources/") and name.endswith(".py") and CACHE_TAG:
                    out.writestr(*_bytecode(name, data, work), compress_type=zipfile.ZIP_DEFLATED)
            out.write(shim, binary)
    if dropped:
        log.info(
            "shipping %s only (the shim is compiled for it); dropped %s",
            PLATFORM,
            ", ".join(dropped),
        )


def _bytecode(name: str, source: bytes, work: Path) -> tuple[str, bytes]:
    """The compiled module of the FMU's file ``name`` (decision 52): its path in the FMU,
    ``__pycache__/<stem>.<this interpreter's tag>.pyc`` beside it, and its bytes.

    Each run extracts the FMU afresh, so without it every run compiled the FMU's Python
    again. The .pyc is checked against its source by hash, not by the modification time
    that extraction resets, so a source edited in an extracted FMU is compiled again; a
    Python of another version looks for its own tag, finds none and compiles the sources.
    Module names are not in a .pyc, so the per-build package name needs nothing."""
    directory, _, file = name.rpartition("/")
    compiled = f"{directory}/__pycache__/{file[:-3]}.{CACHE_TAG}.pyc"
    staged = work / "bytecode" / name
    staged.parent.mkdir(parents=True, exist_ok=True)
    staged.write_bytes(source)
    pyc = py_compile.compile(
        str(staged),
        cfile=str(staged.with_suffix(".pyc")),
        dfile=name,
        doraise=True,
        invalidation_mode=py_compile.PycInvalidationMode.CHECKED_HASH,
    )
    return compiled, Path(pyc).read_bytes()


def _renamed(info: zipfile.ZipInfo, name: str) -> zipfile.ZipInfo:
    # A copy keeps the file mode and date of pythonfmu's entry.
    renamed = zipfile.ZipInfo(name, date_time=info.date_time)
    renamed.external_attr = info.external_attr
    return renamed


def build_fmu(out_dir: Path | str, slave: str = "bladder") -> Path:
    """Build the FMU of ``slave`` into ``out_dir`` and return its path.

    ``slave`` is a key of ``SLAVES`` (the class of ``cmmg_fmu/fmu/<slave>_slave.py``, shipped
    with the package subset under a name unique to this build; see the module docstring) or
    a path to a stand-alone slave script, shipped alone as the module ``cmmg_<script stem>``
    (whatever it imports must be importable in the host). The slave module defines
    ``VARIABLES``, its interface table. The FMU is named after the slave class
    (``CMMGBladder.fmu``, ``LinearUrethra.fmu``, ...; see ``SLAVES``). Raises BuildError (no
    compiler, wrong platform, missing files, unknown slave) or ModelDescriptionError (slave
    and interface table disagree).
    """
    _check_platform()
    compiler = find_compiler()  # before any work: no compiler, no FMU
    if slave.endswith(".py"):
        script, guid = _slave_script(slave), None
    elif slave in SLAVES:
        script, guid = None, str(uuid.uuid4())
    else:
        raise BuildError(
            f"unknown slave {slave!r}: give one of {', '.join(SLAVES)} or a path to a *.py script"
        )
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)

    _remove_stale_work_dirs()
    with tempfile.TemporaryDirectory(prefix=f"{WORK_PREFIX}{os.getpid()}-") as tmp:
        work = Path(tmp)
        stage = work / "stage"
        stage.mkdir()
        if script is None:
            staged, package = _stage_entry(slave, guid, stage)
            compile_kernel(stage / package, compiler, cache_root() / "kernel")
            project_files = [stage / package]
            slave_module, shown = f"{package}.fmu.{slave}_slave", f"{slave}_slave.py"
        else:
            staged, package, project_files = _stage(script, stage), None, []
            slave_module, shown = staged.stem, staged.name
        with _import_state_restored(stage, package):
            try:
                raw = Path(
                    FmuBuilder.build_FMU(staged, dest=work / "raw", project_files=project_files)
                )
            except ImportError as err:
                # pythonfmu imports the staged copy, so an incomplete PACKAGE_SUBSET ends here
                raise BuildError(
                    f"the slave of {shown} cannot be imported from what the FMU would ship: "
                    f"{type(err).__name__}: {err}"
                ) from err
            variables = _interface_table(slave_module, shown)
        final = out_dir / raw.name
        # Same directory as the result, so that os.replace is an atomic rename.
        fd, partial = tempfile.mkstemp(prefix=f".{raw.name}.", suffix=".partial", dir=out_dir)
        os.close(fd)
        os.chmod(partial, 0o644)  # mkstemp's 0600 would make the FMU private to its builder
        try:
            _post_process(raw, Path(partial), compiler, work, variables, guid, package)
            os.replace(partial, final)
        except BaseException:
            Path(partial).unlink(missing_ok=True)
            raise
    print(f"built {final}")
    return final
