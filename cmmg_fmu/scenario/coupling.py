"""The ``[urethra]`` and ``[inflow]`` tables of a scenario file, validated key by key.

```toml
[urethra]
model = "purr"             # "internal" | "linear" | "purr" | "griffiths" | "path/to/any.fmu"
pressure_variable = "P"    # the urethra FMU's pressure input (Pa)
flow_variable = "Q"        # its flow output (m3/s)
parameters = { p_muo = 1450.0 }   # set on the urethra FMU at the start
obstruction = { p_muo = 8487.0 }  # set from tau = 0 (default: mapped from [obstruction])
coupling_step = 0.01       # s, Gauss-Seidel step during an episode
opening_pressure = 1500.0  # Pa, optional: else the P at which the urethra passes Q_in

[inflow]                   # one of csv or fmu
csv = "data/inflow.csv"    # columns time [s], flow [m3/s] (or units in the header)
interpolation = "previous" # "previous" (piecewise constant) or "linear"
fmu = "diurnal"            # or "path/to/Inflow.fmu"
variable = "Q_in"          # the inflow FMU's output
parameters = { amplitude = 0.5 }
sample_step = 600.0        # s, how often the inflow FMU (or a linear CSV) is sampled
```

Paths resolve relative to the scenario file. User FMUs are checked here: the file exists and
has the named variables with the right causality.
"""

from __future__ import annotations

from pathlib import Path

from ..cosim.builtin import INFLOW_MODELS, URETHRA_MODELS
from .schema import check_table, number, positive


class CouplingError(ValueError):
    """A bad [urethra] or [inflow] table; the message names the file, key and value."""


def _number_table(x) -> bool:
    return isinstance(x, dict) and all(number(v) for v in x.values())


_STR = (lambda x: isinstance(x, str) and x != "", "a non-empty string")
_NUMBERS = (_number_table, "a table of numbers (SI units), e.g. { name = 1.0 }")

URETHRA_KEYS = {
    "model": (
        lambda x: isinstance(x, str) and (x in ("internal", *URETHRA_MODELS) or x.endswith(".fmu")),
        f"one of internal, {', '.join(URETHRA_MODELS)} or a path to an .fmu file",
        "internal",
    ),
    "pressure_variable": (*_STR, "P"),
    "flow_variable": (*_STR, "Q"),
    "parameters": (*_NUMBERS, {}),
    "obstruction": (*_NUMBERS, None),
    "coupling_step": (positive, "a step in s > 0", 0.01),
    "opening_pressure": (positive, "a pressure in Pa > 0", None),
}
INFLOW_KEYS = {
    "csv": (*_STR, None),
    "interpolation": (
        lambda x: x in ("previous", "linear"),
        "'previous' (piecewise constant) or 'linear'",
        "previous",
    ),
    "fmu": (
        lambda x: isinstance(x, str) and (x in INFLOW_MODELS or x.endswith(".fmu")),
        f"{', '.join(INFLOW_MODELS)} or a path to an .fmu file",
        None,
    ),
    "variable": (*_STR, "Q_in"),
    "parameters": (*_NUMBERS, {}),
    "sample_step": (positive, "a step in s > 0", 600.0),
}


def _resolve(path: str, source: str) -> str:
    resolved = Path(path) if Path(path).is_absolute() else Path(source).parent / path
    return str(resolved)


def parse_urethra(data, source: str, obstructed: bool) -> dict | None:
    """The validated [urethra] table, or None for the internal urethra."""
    u = check_table(data, URETHRA_KEYS, source, CouplingError, "urethra")
    if u["model"] == "internal":
        extra = [k for k in data if k != "model"]
        if extra:
            raise CouplingError(
                f"{source}: urethra.{extra[0]} has no meaning with urethra.model = 'internal'"
            )
        return None
    if u["model"] in URETHRA_MODELS:
        variables = _builtin_variables(u["model"])
        u["pressure_variable"], u["flow_variable"] = "P", "Q"
    else:
        u["model"] = _resolve(u["model"], source)
        variables = _fmu_variables(u["model"], "urethra.model", source)
    _check_variable(variables, u["pressure_variable"], "input", "urethra.pressure_variable", u,
                    source)  # fmt: skip
    _check_variable(variables, u["flow_variable"], "output", "urethra.flow_variable", u, source)
    for key in ("parameters", "obstruction"):
        for name in u[key] or {}:
            _check_variable(variables, name, "parameter", f"urethra.{key}.{name}", u, source)
    if obstructed and u["obstruction"] is None and u["model"] not in URETHRA_MODELS:
        raise CouplingError(
            f"{source}: urethra.obstruction is missing: with [obstruction] and the urethra FMU "
            f"{u['model']}, say which of its parameters change at tau = 0"
        )
    return u


def parse_inflow(data, source: str) -> dict | None:
    """The validated [inflow] table (exactly one of csv or fmu)."""
    f = check_table(data, INFLOW_KEYS, source, CouplingError, "inflow")
    if (f["csv"] is None) == (f["fmu"] is None):
        raise CouplingError(f"{source}: [inflow] needs exactly one of 'csv' or 'fmu'")
    if f["csv"] is not None:
        f["csv"] = _resolve(f["csv"], source)
        from ..cosim.inflow import InflowError, SeriesInflow

        try:  # the series as the run will hold it: a grid too large is refused here
            SeriesInflow(f["csv"], f["interpolation"], f["sample_step"])
        except InflowError as err:
            where = Path(f["csv"]).resolve()
            if where == Path(data["csv"]):
                raise CouplingError(f"{source}: inflow.csv = {data['csv']!r}: {err}") from None
            # a relative path, resolved against the scenario file: say where that was
            why = str(err).removeprefix(f"{f['csv']}: ")
            raise CouplingError(
                f"{source}: inflow.csv = {data['csv']!r} (relative to the scenario file): "
                f"{where}: {why}"
            ) from None
        return f
    if f["fmu"] in INFLOW_MODELS:
        from ..fmu.urethra_slaves import DIURNAL_VARIABLES

        variables = {v.name: v.causality for v in DIURNAL_VARIABLES}
    else:
        f["fmu"] = _resolve(f["fmu"], source)
        variables = _fmu_variables(f["fmu"], "inflow.fmu", source)
    _check_variable(variables, f["variable"], "output", "inflow.variable", f, source)
    for name in f["parameters"]:
        _check_variable(variables, name, "parameter", f"inflow.parameters.{name}", f, source)
    return f


def _builtin_variables(model: str) -> dict[str, str]:
    from ..fmu import urethra_slaves

    table = {
        "linear": urethra_slaves.LINEAR_VARIABLES,
        "purr": urethra_slaves.PURR_VARIABLES,
        "griffiths": urethra_slaves.GRIFFITHS_VARIABLES,
    }[model]
    return {v.name: v.causality for v in table}


def _fmu_variables(path: str, key: str, source: str) -> dict[str, str]:
    from fmpy import read_model_description

    if not Path(path).is_file():
        raise CouplingError(f"{source}: {key} = {path!r}: no such FMU file")
    try:
        md = read_model_description(path)
    except Exception as err:  # noqa: BLE001 - fmpy raises many kinds on a broken file
        raise CouplingError(f"{source}: {key} = {path!r} is not a readable FMU: {err}") from None
    if md.coSimulation is None:
        raise CouplingError(f"{source}: {key} = {path!r} is not a co-simulation FMU")
    return {v.name: v.causality for v in md.modelVariables if v.type == "Real"}


def _check_variable(variables, name, causality, key, table, source) -> None:
    where = table.get("model") or table.get("fmu") or table.get("csv")
    if name not in variables:
        raise CouplingError(
            f"{source}: {key} = {name!r}: {where} has no Real variable of that name; it has "
            f"{', '.join(sorted(variables))}"
        )
    if variables[name] != causality:
        raise CouplingError(
            f"{source}: {key} = {name!r}: in {where} it is a {variables[name]}, not a {causality}"
        )
