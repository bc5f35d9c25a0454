"""``python -m fmu_build --out DIR`` builds ``DIR/CMMGBladder.fmu``."""

from __future__ import annotations

import argparse
import logging
import sys

from .build import BuildError, build_fmu
from .model_description import ModelDescriptionError


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m fmu_build", description=__doc__)
    parser.add_argument("--out", default="out", help="output directory (default: out)")
    parser.add_argument(
        "--slave",
        default="bladder",
        help="slave name (cmmg_fmu/fmu/<name>_slave.py) or path to a slave script",
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    try:
        build_fmu(args.out, args.slave)
    except (BuildError, ModelDescriptionError) as err:
        print(f"fmu_build: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
