"""``cmmg export-ssp``: the bladder + urethra system as an SSP package."""

from __future__ import annotations

import sys
from pathlib import Path

from ..scenario.coupling import URETHRA_KEYS
from . import out_file


def _parameter_value(text: str) -> bool | int | float:
    if text in ("true", "false"):
        return text == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    raise ValueError(f"not a number or true/false: {text!r}")


def _parameters(items: list[str]) -> dict[str, dict[str, bool | int | float]]:
    """COMPONENT.NAME=VALUE items -> {component: {name: value}}."""
    table: dict[str, dict[str, bool | int | float]] = {"bladder": {}, "urethra": {}}
    for item in items:
        key, sep, text = item.partition("=")
        component, dot, name = key.partition(".")
        if not sep or not dot or component not in table:
            raise ValueError(
                f"--parameter {item!r}: expected COMPONENT.NAME=VALUE with COMPONENT bladder "
                "or urethra"
            )
        table[component][name] = _parameter_value(text)
    return table


def _export_ssp(args) -> int:
    from ..cosim import fmu_cache
    from ..cosim.ssp import (
        OutletNames,
        SSPExportError,
        bladder_urethra_system,
        parameter_start_values,
        write_ssp,
    )

    names = OutletNames(
        args.bladder_pressure,
        args.bladder_outflow,
        args.bladder_switch,
        args.urethra_pressure,
        args.urethra_flow,
    )
    inputs = (args.bladder, args.urethra)
    if out_file.refused("export-ssp", args.out, args.force, inputs):
        return 2
    try:
        parameters = _parameters(args.parameter)
    except ValueError as err:
        print(f"cmmg export-ssp: {err}", file=sys.stderr)
        return 2
    bladder = Path(args.bladder) if args.bladder else fmu_cache.fmu("bladder")
    urethra_fmu = Path(args.urethra) if args.urethra else fmu_cache.fmu("linear_urethra")
    if not urethra_fmu.is_file():
        print(f"cmmg export-ssp: urethra FMU {urethra_fmu} not found", file=sys.stderr)
        return 2
    # every urethra parameter goes into the package, the given ones with their new value
    urethra = {**parameter_start_values(urethra_fmu), **parameters["urethra"]}
    components, connections = bladder_urethra_system(
        bladder, urethra_fmu, urethra, names, parameters["bladder"]
    )
    inputs = {"Q_in": ("bladder", "Q_in")} if args.inflow_input else None
    try:
        out = write_ssp(
            args.out,
            components,
            connections,
            description="Bladder (CMMG) with its outflow computed by a urethra FMU",
            system_inputs=inputs,
            start_time=args.start_time,
            stop_time=args.stop_time,
            step_size=args.step_size,
        )
    except SSPExportError as err:
        print(f"cmmg export-ssp: {err}", file=sys.stderr)
        return 2
    print(f"wrote {out}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("export-ssp", help="write the bladder + urethra system as an SSP")
    p.add_argument("--out", required=True, help="the .ssp file to write")
    out_file.add_force(p)
    p.add_argument(
        "--urethra",
        help="urethra FMU with a pressure input and a flow output (default: LinearUrethra.fmu, "
        "built)",
    )
    p.add_argument("--bladder", help="use this CMMGBladder.fmu instead of building one")
    p.add_argument(
        "--parameter",
        action="append",
        default=[],
        metavar="COMPONENT.NAME=VALUE",
        help="a parameter value, e.g. urethra.alpha=2.2e10 (repeatable)",
    )
    p.add_argument("--bladder-pressure", default="P", help="bladder pressure output (P)")
    p.add_argument("--bladder-outflow", default="Q_out", help="bladder outflow input (Q_out)")
    p.add_argument(
        "--bladder-switch", default="external_outlet", help="bladder outlet switch (true)"
    )
    p.add_argument("--urethra-pressure", default="P", help="urethra pressure input (P)")
    p.add_argument("--urethra-flow", default="Q", help="urethra flow output (Q)")
    p.add_argument(
        "--inflow-input",
        action="store_true",
        help="expose the bladder's Q_in as the system input Q_in (then feed it)",
    )
    p.add_argument(
        "--start-time", type=float, help="DefaultExperiment start time in s (the bladder's: 0)"
    )
    p.add_argument(
        "--stop-time",
        type=float,
        help="DefaultExperiment stop time in s (the bladder's default experiment: 180000)",
    )
    p.add_argument(
        "--step-size",
        type=float,
        default=URETHRA_KEYS["coupling_step"][2],
        help="fixed step in s, written as libcosim's DefaultExperiment annotation (decision 60: "
        "the coupling step of a scenario, %(default)s, not the bladder's 2 s)",
    )
    p.set_defaults(func=_export_ssp)
