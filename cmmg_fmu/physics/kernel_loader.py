"""Which ``kernel`` the cycle runs on: the compiled module where it loads, else kernel.py.

``CMMG_PURE_PYTHON=1`` forces the Python source even where the compiled module is built (a
mutation test edits kernel.py, which a built module beside it would shadow). Without it, a
missing or unloadable compiled module (not built, another CPython or platform) falls back to
the source with one warning per process. Both give the same numbers (decision 47).
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import warnings
from importlib.machinery import EXTENSION_SUFFIXES
from pathlib import Path
from types import ModuleType

#: The environment variable that forces the pure-Python path.
PURE_ENV = "CMMG_PURE_PYTHON"
#: Beside a built kernel: the SHA-256 of the kernel.py it was built from.
DIGEST_FILE = "kernel.sha256"


def source_module(name: str) -> ModuleType:
    """kernel.py itself, loaded as the module ``name`` whatever is built beside it."""
    path = Path(__file__).with_name("kernel.py")
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def _stale() -> str | None:
    """Why a compiled kernel beside kernel.py is not built from it, or None: a build writes
    the SHA-256 of the source it compiled to ``kernel.sha256`` (fmu_build/kernel.py), so an
    edit of kernel.py without a rebuild runs the edit, not the old build."""
    here = Path(__file__).parent
    if not any((here / f"kernel{suffix}").exists() for suffix in EXTENSION_SUFFIXES):
        return None
    stamp = here / DIGEST_FILE
    source = hashlib.sha256((here / "kernel.py").read_bytes()).hexdigest()
    if not stamp.is_file() or stamp.read_text().strip() != source:
        return "the built one is not built from kernel.py as it is: rebuild it"
    return None


def load() -> ModuleType:
    """The kernel module: compiled unless CMMG_PURE_PYTHON=1 or it cannot be loaded."""
    name = f"{__package__}.kernel"
    if name in sys.modules:
        return sys.modules[name]
    if os.environ.get(PURE_ENV) == "1":
        return source_module(name)
    stale = _stale()
    if stale:
        module, reason = source_module(name), stale
    else:
        try:
            from . import kernel
        except ImportError as err:  # a built module for another interpreter, say
            sys.modules.pop(name, None)
            module, reason = source_module(name), f"{type(err).__name__}: {err}"
        else:
            if kernel.COMPILED:
                return kernel
            module, reason = kernel, "it is not built"
    warnings.warn(
        f"cmmg_fmu runs the cycle on its pure-Python kernel ({reason}); the results are the "
        "same, several times slower (pip install . builds the compiled one)",
        RuntimeWarning,
        stacklevel=2,
    )
    return module


KERNEL = load()
#: True where the compiled kernel runs.
COMPILED: bool = KERNEL.COMPILED
