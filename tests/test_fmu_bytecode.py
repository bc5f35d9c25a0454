"""The FMU ships its Python compiled for the interpreter it was built with (decision 52)."""

from __future__ import annotations

import importlib.util
import marshal
import subprocess
import sys
import zipfile
from pathlib import Path

TAG = sys.implementation.cache_tag


def _sources(fmu: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(fmu) as z:
        return {n: z.read(n) for n in z.namelist() if n.endswith(".py")}


def _pyc_name(name: str) -> str:
    directory, _, file = name.rpartition("/")
    return f"{directory}/__pycache__/{file[:-3]}.{TAG}.pyc"


def test_every_module_has_a_valid_checked_pyc(bladder_fmu: Path) -> None:
    sources = _sources(bladder_fmu)
    assert len(sources) > 30  # the package subset, the vendored pythonfmu, the entry script
    with zipfile.ZipFile(bladder_fmu) as z:
        for name, source in sources.items():
            pyc = z.read(_pyc_name(name))
            # the header importlib checks (PEP 552): this interpreter's magic number, a
            # hash-based pyc checked against its source, that source's hash
            assert pyc[:4] == importlib.util.MAGIC_NUMBER, name
            assert int.from_bytes(pyc[4:8], "little") == 0b11, name
            assert pyc[8:16] == importlib.util.source_hash(source), name
            assert marshal.loads(pyc[16:]) == compile(source, name, "exec", dont_inherit=True)


def test_an_edited_source_is_what_runs(bladder_fmu: Path, tmp_path: Path) -> None:
    # a checked pyc whose source changed is compiled again, never run stale: the same rule
    # lets a Python of another version (another tag and magic number) run the sources
    with zipfile.ZipFile(bladder_fmu) as z:
        z.extractall(tmp_path)
    resources = tmp_path / "resources"
    package = next(p for p in resources.iterdir() if (p / "__init__.py").is_file()).name
    init = resources / package / "__init__.py"
    init.write_text(init.read_text() + "\nEDITED = True\n")
    script = (
        "import sys, importlib; sys.path.insert(0, sys.argv[1]); "
        "p = importlib.import_module(sys.argv[2]); "
        "m = importlib.import_module(sys.argv[2] + '.physics.membrane'); "
        "print(p.EDITED, m.__spec__.cached.startswith(sys.argv[1]))"
    )
    done = subprocess.run(
        [sys.executable, "-c", script, str(resources), package],
        capture_output=True,
        text=True,
        check=True,
        env={"PATH": "/usr/bin:/bin"},
    )
    assert done.stdout.split() == ["True", "True"]
