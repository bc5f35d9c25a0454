"""The examples run as a user would run them."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_simulate_sham_example(bladder_fmu, tmp_path):
    done = subprocess.run(
        [
            sys.executable,
            str(ROOT / "examples" / "simulate_sham.py"),
            str(bladder_fmu),
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
    )
    # two days of diurnal inflow averaging 0.84 ml/day: the sham bladder voids twice
    assert done.stdout.splitlines()[-1].startswith("2 voids"), done.stdout + done.stderr
    assert (tmp_path / "sham_fmpy.png").stat().st_size > 10_000
