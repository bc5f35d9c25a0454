"""``cmmg run``: a G&R scenario through the FMU, with checkpoints and resume."""

from __future__ import annotations

import sys
from pathlib import Path


def _out(args) -> Path:
    """The result directory: ``--out``, else results/<scenario file stem>."""
    return Path(args.out) if args.out else Path("results") / Path(args.scenario).stem


def _resume_hint(args) -> str:
    """What ``cmmg`` says after a signal stopped the run."""
    out = _out(args)
    partial = out.with_name(out.name + ".partial")
    flag = f" --out {args.out}" if args.out else ""
    if not (partial / "checkpoint.json").exists():
        return f"no checkpoint was written yet; start again with: cmmg run {args.scenario}{flag}"
    return (
        f"the last checkpoint is in {partial}; continue with: cmmg run {args.scenario}{flag} "
        "--resume"
    )


def _run(args) -> int:
    from .. import scenario
    from ..cosim.fmu_file import FMUFileError, check_fmu_file
    from ..results import files
    from ..scenario import shipped

    try:
        sc = scenario.load(shipped.resolve(args.scenario))
        if args.fmu:
            check_fmu_file(args.fmu)
    except (scenario.ScenarioError, FMUFileError) as err:
        print(f"cmmg run: {err}", file=sys.stderr)
        return 2
    out = _out(args)
    try:
        with files.result_lock(out):
            return _run_locked(args, sc, out)
    except files.ResultDirError as err:
        print(f"cmmg run: {err}", file=sys.stderr)
        return 2


def _run_locked(args, sc, out: Path) -> int:
    """``cmmg run`` while this process holds the result directory's lock."""
    import contextlib
    import shutil

    from ..cosim import fmu_cache
    from ..results import figures, files, report

    partial = out.with_name(out.name + ".partial")
    checkpoint = partial / "checkpoint.json"
    notes = files.check_writable(out, args.force)
    for note in notes:  # before anything is replaced or deleted
        print(f"  {note}")
    if args.resume and not checkpoint.exists():
        print(f"cmmg run: nothing to resume: no {checkpoint}", file=sys.stderr)
        return 2
    created = not partial.exists()
    partial.mkdir(parents=True, exist_ok=True)

    def kept() -> str:
        """Where the run can continue from, if anywhere; an empty partial is removed."""
        if checkpoint.exists():
            return f"; the last checkpoint is in {partial} (continue with --resume)"
        if created:
            shutil.rmtree(partial, ignore_errors=True)
        return ""

    total = sc.sham_days + sc.days
    # Figure workers started now import matplotlib while the run goes on, so that the key
    # figures add little after it (benchmarks/figures.py measures it).
    with contextlib.ExitStack() as stack:
        pool = stack.enter_context(figures.worker_pool()) if sc.figures else None
        try:
            fmu = Path(args.fmu) if args.fmu else fmu_cache.fmus_for_scenario(sc, args.rebuild)
            result = _simulate(sc, fmu, checkpoint, args.resume, total, kept)
            if isinstance(result, int):
                return result
            files.write_results(result, out, replace=args.force, pool=pool)
        except KeyboardInterrupt:  # cmmg's one line says how to continue; no empty .partial
            kept()
            raise
        except OSError as err:
            print(f"cmmg run: {files.write_failure(err, out)}{kept()}", file=sys.stderr)
            return 1
    shutil.rmtree(partial, ignore_errors=True)
    print(f"{len(result.rows)} rows; results in {out}")
    missed = [d for d in sc.trace_days if d not in result.traces]
    if missed:
        print(
            f"  no void to trace at or after day {', '.join(f'{d:g}' for d in missed)} "
            f"(the run ends at day {sc.days:g}); trace_days lists days before the end"
        )
    after = [r for r in result.rows if r["phase"] == "void" and r["tau_days"] > 0.0]
    if sc.obstruction is not None and not after:
        print("  voiding was never restored after the obstruction (leaky to the end)")
    table = report.target_table(result.rows, sc.obstruction is not None, result.data)
    for line in summary_lines(table, report.experiment_text):
        print(line)
    return 0


def summary_lines(table: list[dict], experiment_text) -> list[str]:
    """The target table as printed: columns as wide as their longest entry (at least the
    boo_gf1 widths), so that a long label does not shift its row."""
    table = [row for row in table if row["this_run"] is not None]
    when = max([8, *(len(r["when"]) for r in table)])
    what = max([26, *(len(r["quantity"]) for r in table)])
    exps = [experiment_text(row) for row in table]
    width = max([16, *map(len, exps)])
    lines = []
    for row, exp in zip(table, exps, strict=True):
        band = "" if row["inside_band"] is None else ("inside" if row["inside_band"] else "OUTSIDE")
        lines.append(
            f"  {row['when']:<{when}} {row['quantity']:<{what}} {row['this_run']:9.4g}  "
            f"{exp:<{width}} {band}"
        )
    return lines


def _simulate(sc, fmu: Path, checkpoint: Path, resume: bool, total: float, kept):
    """The G&R run with a progress bar; or the exit code after a one-line message if the
    checkpoint (2) or the FMU (1) refuses."""
    from fmpy.fmi1 import FMICallException
    from tqdm import tqdm

    from ..cosim.coupled import CouplingError
    from ..gr import master

    with tqdm(total=round(total, 3), unit="day", desc=sc.name) as bar:

        def progress(days: float) -> None:
            bar.update(round(min(days, total), 3) - bar.n)

        try:
            return master.run(sc, fmu, progress=progress, checkpoint=checkpoint, resume=resume)
        except ValueError as err:  # a checkpoint of another scenario, or a corrupt one
            bar.close()
            print(f"cmmg run: {err}", file=sys.stderr)
            return 2
        except FMICallException as err:  # the FMU logged why (printed above by fmpy)
            bar.close()
            print(
                f"cmmg run: the FMU refused a call ({err}); its log message says why{kept()}",
                file=sys.stderr,
            )
            return 1
        except (master.RunError, CouplingError) as err:  # e.g. a urethra that never opens
            bar.close()
            print(f"cmmg run: {err}{kept()}", file=sys.stderr)
            return 1


def add_rebuild(p) -> None:
    """The ``--rebuild`` option of every command that uses the FMU cache."""
    p.add_argument(
        "--rebuild",
        action="store_true",
        help="build the FMUs again even if the cache holds them for the current sources",
    )


def register(sub) -> None:
    p = sub.add_parser("run", help="run a G&R scenario through the FMU")
    p.add_argument(
        "scenario",
        help="scenario file (TOML), e.g. scenarios/boo_gf1.toml, or the name of a shipped one "
        "(cmmg scenarios lists them), e.g. boo_gf1",
    )
    p.add_argument("--out", help="result directory (default: results/<scenario file name>)")
    p.add_argument("--fmu", help="use this CMMGBladder.fmu instead of the cached build")
    add_rebuild(p)
    p.add_argument("--force", action="store_true", help="replace an existing result directory")
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue an interrupted run from DIR.partial/checkpoint.json",
    )
    p.set_defaults(func=_run, interrupted=_resume_hint)
