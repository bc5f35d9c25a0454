"""Calibration: Appendix B from lab data, alpha from a void duration, the G&R time unit."""

from __future__ import annotations

import sys
from pathlib import Path

from . import out_file


def _calibrate(args) -> int:
    from ..parameters import lab_data
    from ..studies import calibration

    if out_file.refused("calibrate", args.out, args.force, (args.data,)):
        return 2
    try:
        data = lab_data.load(args.data)
        values, steps = calibration.from_lab_data(data)
    except (lab_data.DataError, calibration.CalibrationError) as err:
        print(f"cmmg calibrate: {err}", file=sys.stderr)
        return 2
    print(f"Appendix B for {data.name} ({data.source}):")
    print(f"  {'parameter':<22} {'value':>12} {'unit':<8} {'Table 6':>10} {'diff':>8}  assumption")
    for s in steps:
        t6 = "" if s.table6 is None else f"{s.table6:10.4g}"
        diff = "" if s.relative_difference is None else f"{100 * s.relative_difference:+7.1f}%"
        print(f"  {s.name:<22} {s.value:12.5g} {s.unit:<8} {t6:>10} {diff:>8}  {s.assumption}")
    print(_three_alphas(values["alpha"]))
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    calibration.write_parameter_file(values, steps, data, args.out)
    print(
        f"parameter set written to {args.out}; name it in a scenario as "
        f'parameter_set = "{args.out}"'
    )
    return 0


def _calibrate_alpha(args) -> int:
    from ..parameters import get
    from ..studies.calibration import calibrate_alpha, sham_void

    values = get(args.parameters).values()
    alpha = calibrate_alpha(values, args.duration)
    void = sham_void({**values, "alpha": alpha})
    print(
        f"alpha = {alpha:.6g} Pa.s/m3 = {alpha / 1e6:.6g} Pa/(ml/s) gives a "
        f"{void.duration:.4f} s void of {void.volume * 1e6:.4f} ml "
        f"(target {args.duration} s; Table 6: 19800 Pa/(ml/s))"
    )
    return 0


def _calibrate_gr(args) -> int:
    import json

    from .. import scenario
    from ..cosim import fmu_cache
    from ..results.report import target_table
    from ..scenario import shipped
    from ..studies import gr_calibration

    if args.rounds < 1:
        print(f"cmmg calibrate-gr: --rounds {args.rounds}: need at least 1", file=sys.stderr)
        return 2
    if out_file.refused("calibrate-gr", args.out, args.force, (args.scenario, args.data)):
        return 2
    try:
        sc = scenario.load(shipped.resolve(args.scenario))
    except scenario.ScenarioError as err:
        print(f"cmmg calibrate-gr: {err}", file=sys.stderr)
        return 2
    fmu = Path(args.fmu) if args.fmu else fmu_cache.fmus_for_scenario(sc, args.rebuild)
    try:
        if args.data:
            return _calibrate_group(sc, fmu, args)
        print(f"fitting the G&R time unit and alpha_BOO of {sc.name} (brentq, full FMU runs)")
        result = gr_calibration.fit(sc, fmu)
    except ValueError as err:  # brentq without a sign change: the target is out of reach
        print(
            f"cmmg calibrate-gr: the fit did not converge ({err}); nothing written", file=sys.stderr
        )
        return 2
    table = target_table(result.rows, True)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(
        json.dumps(
            {
                "scenario": sc.source,
                "time_unit_days": result.time_unit_days,
                "alpha_BOO_Pa_s_per_m3": result.alpha_BOO,
                "restored_day": result.restored_day,
                "duration_4wk_s": result.duration_4wk,
                "targets": table,
            },
            indent=2,
        )
    )
    print(
        f"time unit of alpha_c, alpha_m, beta_m: {result.time_unit_days:.3f} days; "
        f"alpha_BOO = {result.alpha_BOO:.5g} Pa.s/m3 = {result.alpha_BOO / 1e6:.1f} Pa/(ml/s)"
    )
    print(
        f"void volume restored on day {result.restored_day:.2f}; 4-week void "
        f"{result.duration_4wk:.2f} s; written to {args.out}"
    )
    return 0


def _calibrate_group(sc, fmu: Path, args) -> int:
    import json

    from ..parameters import lab_data
    from ..results.report import void_at
    from ..studies import gr_calibration

    data = lab_data.load(args.data)
    print(
        f"fitting P_c^BOO, alpha_BOO and the G&R time unit of {sc.name} to {data.source} "
        f"at day {args.time_point:g} (brentq in turn, full FMU runs)"
    )
    fit = gr_calibration.fit_group(
        sc, fmu, data, time_point_days=args.time_point, rounds=args.rounds
    )
    at = void_at(fit.rows, args.time_point)
    result = {
        "scenario": sc.source,
        "data": data.source,
        "time_point_days": args.time_point,
        "time_unit_days": fit.time_unit_days,
        "P_c_BOO_Pa": fit.P_c,
        "alpha_BOO_Pa_s_per_m3": fit.alpha,
        "at_time_point": at,
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=2))
    print(
        f"P_c^BOO = {fit.P_c:.1f} Pa (Table 6: 8487), alpha_BOO = {fit.alpha / 1e6:.1f} "
        f"Pa/(ml/s) (Table 6: 22075), time unit {fit.time_unit_days:.3f} days; at day "
        f"{args.time_point:g}: residual {at['residual_volume_ml']:.3f} ml, void "
        f"{at['void_duration_s']:.2f} s, volume {at['void_volume_ml']:.3f} ml; "
        f"written to {args.out}"
    )
    return 0


def _three_alphas(fitted: float) -> str:
    """Why this fit's alpha is neither Table 6's nor the shipped sham set's (docs/results.md)."""
    from ..parameters import get

    shipped = get("sham").value("alpha")
    return (
        f"alpha: {fitted:.5g} Pa.s/m3 is fitted here with this file's k_act and P_c; Table 6 "
        f"prints 1.98e+10, with which our sham void lasts 10.8 s, not 12 s; the shipped sham "
        f"set uses {shipped:.6g}, fitted by cmmg calibrate-alpha with Table 6's other values "
        "(docs/model.md, decision 9)"
    )


def register(sub) -> None:
    from .run import add_rebuild

    p = sub.add_parser(
        "calibrate",
        help="parameters from lab data by Appendix B",
        description="A parameter set from a lab data file by Appendix B: the closed forms, "
        "then k_act, P_c and alpha refined through simulated sham voids (a few seconds). "
        "Prints every parameter against Table 6 with its assumption and writes a parameter "
        "file that a scenario can name (docs/calibration.md).",
    )
    p.add_argument("data", help="a lab data file, e.g. scenarios/data/sham_rat.toml")
    p.add_argument("--out", required=True, help="parameter file to write (TOML)")
    out_file.add_force(p)
    p.set_defaults(func=_calibrate)

    p = sub.add_parser("calibrate-alpha", help="fit alpha to a void duration (Appendix B)")
    p.add_argument("--duration", type=float, default=12.0, help="void duration in s (12)")
    p.add_argument("--parameters", default="sham", help="parameter set (default: sham)")
    p.set_defaults(func=_calibrate_alpha)

    p = sub.add_parser("calibrate-gr", help="fit the G&R time unit and alpha_BOO (timeline)")
    p.add_argument("scenario", help="an obstruction scenario, e.g. scenarios/boo_gf1.toml")
    p.add_argument("--out", required=True, help="JSON file for the result")
    p.add_argument("--data", help="an obstructed group's lab data: also fit P_c^BOO to it")
    p.add_argument(
        "--time-point",
        type=float,
        default=28.0,
        help="days after the obstruction at which the data were taken (28)",
    )
    p.add_argument("--rounds", type=int, default=2, help="with --data: rounds of the fit (2)")
    p.add_argument("--fmu", help="use this CMMGBladder.fmu instead of the cached build")
    add_rebuild(p)
    out_file.add_force(p)
    p.set_defaults(func=_calibrate_gr)
