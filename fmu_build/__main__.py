"""``python -m fmu_build --out DIR`` builds ``DIR/CMMGBladder.fmu`` (``--slave all``: every FMU)."""

from __future__ import annotations

import argparse
import logging
import sys

from .build import SLAVES, BuildError, build_fmu
from .model_description import ModelDescriptionError


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m fmu_build", description=__doc__)
    parser.add_argument("--out", default="out", help="output directory (default: out)")
    parser.add_argument(
        "--slave",
        default="bladder",
        help=f"'all', a slave name ({', '.join(SLAVES)}: cmmg_fmu/fmu/<name>_slave.py) "
        "or a path to a slave script",
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    slaves = list(SLAVES) if args.slave == "all" else [args.slave]
    try:
        for slave in slaves:
            build_fmu(args.out, slave)
    except (BuildError, ModelDescriptionError) as err:
        print(f"fmu_build: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
