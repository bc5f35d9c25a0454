"""The ``cmmg`` command line."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _build(args) -> int:
    from fmu_build.__main__ import main as build_main

    return build_main(["--out", args.out])


def _calibrate_alpha(args) -> int:
    from .calibration import calibrate_alpha, sham_void
    from .parameters import get

    values = get(args.parameters).values()
    alpha = calibrate_alpha(values, args.duration)
    void = sham_void({**values, "alpha": alpha})
    print(
        f"alpha = {alpha:.6g} Pa.s/m3 = {alpha / 1e6:.6g} Pa/(ml/s) gives a "
        f"{void.duration:.4f} s void of {void.volume * 1e6:.4f} ml "
        f"(target {args.duration} s; Table 6: 19800 Pa/(ml/s))"
    )
    return 0


def _sham(args) -> int:
    from fmu_build import build_fmu

    from .sham_run import run_sham, target_table, write_report

    fmu = build_fmu(args.out)
    run = run_sham(fmu, days=args.days)
    write_report(run, Path(args.out) / "sham")
    print(f"{len(run.voids)} voids in {args.days} days; last void against Table 2:")
    for row in target_table(run.voids[-1]):
        mark = "inside" if row["inside_sd"] else "OUTSIDE"
        print(
            f"  {row['quantity']:<18} model {row['model']:9.4g}   experiment "
            f"{row['experiment_mean']:g} +- {row['experiment_sd']:g}   {mark}"
        )
    print(f"results in {Path(args.out) / 'sham'}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="cmmg", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("build", help="build CMMGBladder.fmu into a directory")
    p.add_argument("--out", default="out", help="output directory (default: out)")
    p.set_defaults(func=_build)

    p = sub.add_parser("sham", help="build the FMU and run sham cycles through fmpy")
    p.add_argument("--out", default="out", help="output directory (default: out)")
    p.add_argument("--days", type=float, default=3.0, help="simulated days (default: 3)")
    p.set_defaults(func=_sham)

    p = sub.add_parser("calibrate-alpha", help="fit alpha to a void duration (Appendix B)")
    p.add_argument("--duration", type=float, default=12.0, help="void duration in s (12)")
    p.add_argument("--parameters", default="sham", help="parameter set (default: sham)")
    p.set_defaults(func=_calibrate_alpha)

    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
