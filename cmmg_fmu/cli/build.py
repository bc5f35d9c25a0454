"""Build the FMUs; compare the urethra FMUs on one void."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..cosim.fmu_cache import FMU_NAMES

#: The names scenario files use ([urethra] model, [inflow] fmu) for the FMUs they build.
ALIASES = {
    "linear": "linear_urethra",
    "purr": "purr_urethra",
    "griffiths": "griffiths_urethra",
    "diurnal": "diurnal_inflow",
}


def model_name(text: str) -> str:
    """``--model``: 'all', a slave name or a scenario file's name for it."""
    name = ALIASES.get(text, text)
    if name != "all" and name not in FMU_NAMES:
        valid = ", ".join(["all", *FMU_NAMES, *ALIASES])
        raise argparse.ArgumentTypeError(f"{text!r} is not a model; choose one of: {valid}")
    return name


def _build(args) -> int:
    from fmu_build import BuildError, ModelDescriptionError, build_fmu

    if args.fmi == "3":
        from fmu_build.fmi3 import build_fmu3 as build_fmu
    slaves = list(FMU_NAMES) if args.model == "all" else [args.model]
    try:
        for slave in slaves:
            build_fmu(args.out, slave)
    except (BuildError, ModelDescriptionError) as err:
        print(f"cmmg build: {err}", file=sys.stderr)
        return 1
    return 0


def _outlets(args) -> int:
    import json

    from ..cosim import fmu_cache
    from ..scenario.coupling import URETHRA_MODELS
    from ..studies.outlets import compare, pressure_flow_figure

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for slave in ("bladder", *(s for s, _ in URETHRA_MODELS.values())):
        fmu_cache.fmu(slave, args.rebuild)
    runs = compare(fmu_cache.cache_dir())
    pressure_flow_figure(runs, out / "pressure_flow.png")
    (out / "outlets.json").write_text(json.dumps(runs, indent=1))
    print(f"{'urethra':<10} {'setting':<13} {'volume ml':>9} {'residual ml':>11} "
          f"{'duration s':>10} {'Q_max ml/s':>10} {'P_max kPa':>9}")  # fmt: skip
    for r in runs:
        m = r["metrics"]
        print(
            f"{r['model']:<10} {r['setting']:<13} {m['volume'] / 1e-6:9.4f} "
            f"{m['residual'] / 1e-6:11.4f} {m['duration']:10.2f} {m['Q_max'] / 1e-6:10.4f} "
            f"{m['P_max'] / 1e3:9.3f}"
        )
    print(f"figure {out / 'pressure_flow.png'}, data {out / 'outlets.json'}")
    return 0


def _nothing_built(args) -> str:
    return "no FMU was left half-written (each is moved into place only when complete)"


def register(sub) -> None:
    from .run import add_rebuild

    p = sub.add_parser(
        "build",
        help="build the FMUs (bladder, urethras, inflow) into a directory",
        description="Build FMUs into a directory. Commands that need an FMU (run, sham, "
        "outlets, calibrate-gr, export-ssp) do not need this: they build into the FMU cache "
        "and reuse it while the sources are unchanged.",
    )
    p.add_argument("--out", default="out", help="output directory (default: out)")
    p.add_argument(
        "--model",
        default="all",
        type=model_name,
        help=f"all (default) or one of {', '.join(FMU_NAMES)} (or as scenario files name "
        f"them: {', '.join(ALIASES)})",
    )
    p.add_argument(
        "--fmi",
        choices=("2", "3"),
        default="2",
        help="FMI version: 2 (default; CMMGBladder.fmu) or 3 (CMMGBladder3.fmu, the same "
        "slave behind pythonfmu3, with early return at the bladder's events; docs/fmi.md)",
    )
    p.set_defaults(func=_build, interrupted=_nothing_built)

    p = sub.add_parser("outlets", help="one sham void through each urethra FMU; P-Q figure")
    p.add_argument("--out", required=True, help="output directory")
    add_rebuild(p)
    p.set_defaults(func=_outlets)
