"""Parameter sweeps on Dask and their Sobol indices."""

from __future__ import annotations

import sys


def _resume_hint(args) -> str:
    return (
        f"the finished samples are in {args.out}; continue with: cmmg sweep {args.sweep} "
        f"--out {args.out} --resume"
    )


def _sweep(args) -> int:
    from ..cosim import fmu_cache
    from ..studies import sweep, sweep_run

    if args.workers < 1:
        print(f"cmmg sweep: --workers {args.workers}: need at least 1", file=sys.stderr)
        return 2
    try:
        sw = sweep.load(args.sweep)
        fmu = args.fmu or fmu_cache.fmu("bladder")  # the urethras are built beside it
        rows = sweep_run.run_sweep(
            sw,
            args.out,
            n_workers=args.workers,
            scheduler=args.scheduler,
            resume=args.resume,
            force=args.force,
            fmu=fmu,
        )
    except (sweep.SweepError, sweep_run.SweepDirError) as err:
        print(f"cmmg sweep: {err}", file=sys.stderr)
        return 2
    except OSError as err:  # distributed's Client: no scheduler at that address
        print(
            f"cmmg sweep: cannot use the Dask scheduler {args.scheduler}: {err}; once it is "
            f"up, continue with --resume",
            file=sys.stderr,
        )
        return 2
    failed = [r for r in rows if r["status"] != "ok"]
    print(f"{len(rows) - len(failed)} of {len(rows)} samples ok; table in {args.out}/samples.csv")
    for r in failed[:5]:
        print(f"  sample {r['sample']}: {r['error']}", file=sys.stderr)
    if sw.method == "sobol":
        status = _sensitivity_report(args.out)
        if status:
            return status
    return 1 if failed else 0


def _sensitivity_report(out: str) -> int:
    from ..studies.sensitivity import SensitivityError, analyze

    try:
        indices = analyze(out)
    except SensitivityError as err:
        print(f"cmmg sensitivity: no Sobol indices: {err}", file=sys.stderr)
        return 1
    print(f"Sobol indices (95 % confidence) in {out}/sobol.csv and {out}/sobol.png:")
    for r in indices:
        print(
            f"  {r['metric']:<34} {r['parameter']:<22} S1 {r['S1']:7.3f} +- {r['S1_conf']:.3f}"
            f"   ST {r['ST']:7.3f} +- {r['ST_conf']:.3f}"
        )
    return 0


def _sensitivity(args) -> int:
    from pathlib import Path

    if not (Path(args.dir) / "sweep.json").is_file():  # a usage error, as elsewhere: 2
        print(f"cmmg sensitivity: {args.dir} is not the directory of a cmmg sweep "
              "(no sweep.json)", file=sys.stderr)  # fmt: skip
        return 2
    return _sensitivity_report(args.dir)


def register(sub) -> None:
    p = sub.add_parser("sweep", help="run a parameter sweep on Dask (grid, latin, sobol)")
    p.add_argument("sweep", help="sweep file (TOML), e.g. scenarios/sweeps/boo_sobol.toml")
    p.add_argument("--out", required=True, help="result directory (samples.csv, sweep.json)")
    p.add_argument("--workers", type=int, default=2, help="processes of the local Dask cluster (2)")
    p.add_argument(
        "--scheduler", help="use an existing Dask cluster, e.g. tcp://host:8786 (no local one)"
    )
    p.add_argument("--fmu", help="use this CMMGBladder.fmu instead of the cached build")
    p.add_argument("--force", action="store_true", help="replace an existing result directory")
    p.add_argument("--resume", action="store_true", help="run only the samples without an ok row")
    p.set_defaults(func=_sweep, interrupted=_resume_hint)

    p = sub.add_parser("sensitivity", help="Sobol indices of a sobol sweep's table")
    p.add_argument("dir", help="result directory of cmmg sweep")
    p.set_defaults(func=_sensitivity)
