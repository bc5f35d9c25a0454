"""The physics and slave tests on the kernel's pure-Python path (``CMMG_PURE_PYTHON=1``).

The compiled kernel and its source are one implementation (docs/model.md, decision 47); the
source runs where the compiled module cannot load and under mutation testing, so the tests
that exercise the cycle pass on it as well. They run in a child pytest, since the path is
chosen once per process when the kernel is first imported.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: the test files whose code runs through the segment kernel
PHYSICS_AND_SLAVE_TESTS = (
    "test_dopri.py",
    "test_constitutive.py",
    "test_micturition.py",
    "test_laws.py",
    "test_physics_contracts.py",
    "test_external_outlet.py",
    "test_slaves_inprocess.py",
    "test_slave_contracts.py",
)


def test_physics_and_slave_tests_pass_on_the_pure_path():
    env = dict(os.environ, CMMG_PURE_PYTHON="1")
    files = [str(ROOT / "tests" / name) for name in PHYSICS_AND_SLAVE_TESTS]
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-n", "0", "-q", *files],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
    )
    tail = "\n".join(done.stdout.splitlines()[-30:])
    assert done.returncode == 0, f"pure-path run failed:\n{tail}\n{done.stderr[-2000:]}"
    assert " passed" in done.stdout.splitlines()[-1], tail
