"""Quick looks: sham cycles, the scenario listing, runs side by side."""

from __future__ import annotations

import sys
from pathlib import Path


def _sham(args) -> int:
    from ..cosim import fmu_cache
    from ..studies.sham import run_sham, target_table, write_report

    fmu = fmu_cache.fmu("bladder", args.rebuild)
    run = run_sham(fmu, days=args.days)
    write_report(run, Path(args.out) / "sham")
    if not run.voids:
        print(f"0 voids in {args.days} days: the sham bladder voids about once a day "
              "(give --days 2 or more)")  # fmt: skip
    else:
        print(f"{len(run.voids)} voids in {args.days} days; last void against Table 2:")
    for row in target_table(run.voids[-1]) if run.voids else []:
        mark = "inside" if row["inside_sd"] else "OUTSIDE"
        print(
            f"  {row['quantity']:<18} model {row['model']:9.4g}   experiment "
            f"{row['experiment_mean']:g} +- {row['experiment_sd']:g}   {mark}"
        )
    print(f"results in {Path(args.out) / 'sham'}")
    return 0


def _scenarios(args) -> int:
    from ..scenario import listing, shipped

    directory = Path(args.dir) if args.dir else shipped.directory()
    if directory is None:
        print("cmmg scenarios: this installation ships no scenario files", file=sys.stderr)
        return 2
    if not directory.is_dir():
        print(f"cmmg scenarios: --dir {args.dir}: no such directory", file=sys.stderr)
        return 2
    found = listing(directory)
    if not found:
        print(f"cmmg scenarios: no scenario files (*.toml) in {directory}", file=sys.stderr)
        return 2
    if not args.dir:
        print(f"scenario files in {directory} (run one with: cmmg run NAME):")
    width = max(map(len, found), default=0)
    for name, description in found.items():
        print(f"{name:<{width}}  {description}")
    return 0


def _compare(args) -> int:
    from ..results.figures import compare_growth_laws
    from ..results.files import ResultFileError, read_cycles

    for d in args.runs:
        if not (Path(d) / "cycles.csv").is_file():
            print(f"cmmg compare: {d} is not a result directory of cmmg run (no cycles.csv)",
                  file=sys.stderr)  # fmt: skip
            return 2
    try:
        runs = {Path(d).name: read_cycles(Path(d) / "cycles.csv") for d in args.runs}
    except ResultFileError as err:
        print(f"cmmg compare: {err}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    compare_growth_laws(runs, out / "growth_laws.png")
    print(f"figure written to {out / 'growth_laws.png'}")
    return 0


def _figures(args) -> int:
    from ..results.figures import figures_from_directory, worker_pool
    from ..results.files import ResultFileError

    try:
        with worker_pool() as pool:
            drawn = figures_from_directory(args.run, pool)
    except (FileNotFoundError, ResultFileError) as err:
        print(f"cmmg figures: {err}", file=sys.stderr)
        return 2
    print(f"{len(drawn)} figures drawn in {args.run}: {', '.join(drawn)}")
    return 0


def register(sub) -> None:
    from .run import add_rebuild

    p = sub.add_parser("sham", help="sham cycles through the FMU (fmpy), against Table 2")
    p.add_argument(
        "--out", default="results", help="output directory, as cmmg run's (default: results)"
    )
    add_rebuild(p)
    p.add_argument("--days", type=float, default=3.0, help="simulated days (default: 3)")
    p.set_defaults(func=_sham)

    p = sub.add_parser("scenarios", help="list the scenario files of a directory")
    p.add_argument("--dir", help="directory (default: the scenario files shipped with cmmg-fmu)")
    p.set_defaults(func=_scenarios)

    p = sub.add_parser("compare", help="plot runs side by side (e.g. GF1, GF2, GF3)")
    p.add_argument("runs", nargs="+", help="result directories of cmmg run")
    p.add_argument("--out", required=True, help="directory for the figure")
    p.set_defaults(func=_compare)

    p = sub.add_parser(
        "figures",
        help="draw every figure of a finished run (cmmg run draws the key ones)",
        description="Draw every figure of a finished cmmg run from its cycles.csv, "
        "traces.json and summary.json, into the same directory: the key figures cmmg run "
        "draws and the others (docs/quickstart.md lists them). Takes seconds; runs nothing.",
    )
    p.add_argument("run", help="a result directory of cmmg run")
    p.set_defaults(func=_figures)
