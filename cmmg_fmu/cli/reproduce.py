"""``cmmg reproduce``: every quantity the paper states, against the model (docs/reproduction.md)."""

from __future__ import annotations

import sys
from pathlib import Path


def _reproduce(args) -> int:
    from ..scenario import shipped
    from ..studies.reproduction import MAIN, VARIANTS, command

    directory = Path(args.dir) if args.dir else shipped.directory()
    if directory is None:
        print("cmmg reproduce: this installation ships no scenario files; give --dir",
              file=sys.stderr)  # fmt: skip
        return 2
    names = MAIN + (() if args.no_variants else VARIANTS)
    missing = [n for n in names if not (directory / f"{n}.toml").is_file()]
    if missing:
        print(f"cmmg reproduce: --dir {directory}: no {missing[0]}.toml", file=sys.stderr)
        return 2
    fmu = args.fmu
    if fmu is None:  # the cached build every other command uses, not a throwaway one
        from ..cosim import fmu_cache

        fmu = str(fmu_cache.fmu("bladder", args.rebuild))
    return command(args.out, fmu, str(directory), args.workers, not args.no_variants)


def register(sub) -> None:
    from .run import add_rebuild

    p = sub.add_parser(
        "reproduce",
        help="the paper's every stated quantity against the model",
        description="Run GF1-3 (and, unless --no-variants, six variants) through the FMU and "
        "write reproduction.md and reproduction.png: every quantity the paper states, against "
        "the model. Each scenario is a full 8-week G&R run through the FMU (boo_gf1: about 2.5 s "
        "of CPU, docs/performance.md), so the nine runs take about 20 s "
        "on 2 workers, GF1-3 alone a third of that.",
    )
    p.add_argument("--out", required=True, help="directory for reproduction.md and .png")
    p.add_argument("--fmu", help="use this CMMGBladder.fmu instead of the cached build")
    add_rebuild(p)
    p.add_argument(
        "--dir", help="the scenario directory (default: the scenario files shipped with cmmg-fmu)"
    )
    p.add_argument("--workers", type=int, default=2, help="processes (2)")
    p.add_argument("--no-variants", action="store_true", help="only GF1-3, not the variants")
    p.set_defaults(func=_reproduce)
