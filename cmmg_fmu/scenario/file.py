"""Scenario files (TOML): what to simulate, validated key by key.

Unknown keys and bad values are refused with the file, the key and what is allowed. Nothing in
a file is executed; paths would resolve relative to the file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from ..parameters import get as get_parameter_set
from ..parameters import read_toml
from ..parameters.checks import ParameterError, check_parameters, check_value
from ..physics.growth import GROWTH_LAWS
from .coupling import CouplingError, parse_inflow, parse_urethra
from .schema import REQUIRED, check_table, non_negative, number, positive


class ScenarioError(ValueError):
    """A scenario file that cannot be run; the message names the file and the key."""


#: Longest protocol phase (days): ten years; a run's time must stay far from where float
#: seconds lose the resolution of a void (and a run must end).
MAX_DAYS = 3650.0
#: Highest G&R rate per time unit (Eqs. 19-22 integrate with steps of a void or an hour).
MAX_RATE = 1e3


def bounded(low: float, high: float):
    """A check: a finite number in [low, high]."""
    return lambda x: number(x) and low <= x <= high


#: The G&R coupling schemes (cmmg_fmu/gr/coupling.py, docs/model.md decision 31).
COUPLINGS = ("reference", "per-void")


def _steps(x) -> bool:
    """A list of [day, P_c, alpha] with increasing days > 0, P_c >= 0, alpha > 0."""
    if not isinstance(x, list) or not all(isinstance(s, list) and len(s) == 3 for s in x):
        return False
    if not all(positive(d) and d <= MAX_DAYS and non_negative(p) and positive(a) for d, p, a in x):
        return False
    return all(x[i][0] < x[i + 1][0] for i in range(len(x) - 1))


# table -> key -> (check, what is allowed, default or REQUIRED)
SCHEMA: dict[str, dict[str, tuple]] = {
    "": {
        "name": (lambda x: isinstance(x, str) and x != "", "a non-empty string", REQUIRED),
        "description": (lambda x: isinstance(x, str), "a string", ""),
        "parameter_set": (
            lambda x: isinstance(x, str),
            "a parameter set name, e.g. 'sham'",
            "sham",
        ),
    },
    "protocol": {
        "sham_days": (bounded(0.0, MAX_DAYS), f"a number of days in [0, {MAX_DAYS:g}]", 7.0),
        "days": (
            lambda x: positive(x) and x <= MAX_DAYS,
            f"a number of days in (0, {MAX_DAYS:g}]",
            56.0,
        ),
    },
    "obstruction": {
        "P_c": (non_negative, "a cut-off pressure in Pa >= 0", REQUIRED),
        "alpha": (positive, "a urethral resistance in Pa.s/m3 > 0", REQUIRED),
        "steps": (
            _steps,
            "a list of [day, P_c, alpha] with days > 0 after tau = 0 in increasing order, "
            "P_c >= 0 Pa and alpha > 0 Pa.s/m3: the urethra changes to these on those days "
            "(an obstruction that develops)",
            [],
        ),
        "release_day": (
            positive,
            "days after tau = 0 at which P_c and alpha return to the "
            "parameter set's (de-obstruction), > 0",
            0.0,
        ),
    },
    "growth": {
        "law": (lambda x: x in GROWTH_LAWS, f"one of {', '.join(GROWTH_LAWS)}", "GF1"),
        "alpha_c": (bounded(0.0, MAX_RATE), f"a rate in [0, {MAX_RATE:g}] per time unit", REQUIRED),
        "alpha_m": (bounded(0.0, MAX_RATE), f"a rate in [0, {MAX_RATE:g}] per time unit", REQUIRED),
        "beta_m": (bounded(0.0, MAX_RATE), f"a rate in [0, {MAX_RATE:g}] per time unit", REQUIRED),
        "time_unit_days": (
            bounded(1e-3, 1e4),
            "days per time unit of the rates, in [0.001, 10000] (the paper gives none: "
            "decision 20; the shipped scenarios use the fitted 33.41)",
            REQUIRED,
        ),
        "coupling": (
            lambda x: x in COUPLINGS,
            f"the G&R coupling scheme, one of {', '.join(COUPLINGS)} (decisions 18, 31)",
            "reference",
        ),
        "coupling_evaluations": (
            lambda x: isinstance(x, int) and not isinstance(x, bool) and 1 <= x <= 1000,
            "an integer in [1, 1000]: driver evaluations per inter-void interval of the "
            "reference coupling (decision 31)",
            5,
        ),
        "m_smc_max": (
            lambda x: number(x) and 1.0 < x <= 1e3,
            "the bound of the SMC mass density relative to sham, a number > 1 "
            "(omit it for the paper's unbounded growth)",
            math.inf,
        ),
    },
    "output": {
        "leaky_step_hours": (
            bounded(0.01, 24.0 * 28.0),
            "hours in [0.01, 672] (the G&R step while leaking)",
            0.5,  # decision 19: within 0.5 % of a 6 min step on every 4-week row
        ),
        "trace_days": (
            lambda x: (
                isinstance(x, list)
                and len(x) <= 100
                and all(number(d) and abs(d) <= MAX_DAYS for d in x)
            ),
            "a list of days after tau = 0 (negative: a sham void before the obstruction)",
            [0.0, 7.0, 14.0, 28.0, 55.0],  # 55: a void of the last day (none after day 56)
        ),
        "figures": (lambda x: isinstance(x, bool), "true or false", True),
    },
}
#: [parameters] holds overrides of the parameter set's values (SI units).
#: [urethra] and [inflow] are validated by cmmg_fmu.scenario.coupling.
TABLES = ("protocol", "obstruction", "growth", "output", "parameters", "urethra", "inflow")


@dataclass
class Scenario:
    """A validated scenario. Units: days, Pa, Pa.s/m3; rates per ``time_unit_days``."""

    name: str
    description: str
    parameters: str
    sham_days: float
    days: float
    growth_law: str
    alpha_c: float
    alpha_m: float
    beta_m: float
    time_unit_days: float
    leaky_step_hours: float
    trace_days: list[float]
    figures: bool
    obstruction: dict[str, float] | None = None
    release_day: float | None = None  # de-obstruction, days after tau = 0
    #: later urethra changes [(day after tau = 0, P_c, alpha)]: an obstruction that develops
    obstruction_steps: list[tuple[float, float, float]] = field(default_factory=list)
    m_smc_max: float | None = None  # bound of SMC growth (1, relative to sham); None: unbounded
    overrides: dict[str, float] = field(default_factory=dict)
    source: str = ""
    urethra: dict | None = None  # None: the internal urethra (coupling.parse_urethra)
    inflow: dict | None = None  # None: the parameter set's constant Q_in
    coupling: str = "reference"  # G&R coupling scheme (decision 31)
    coupling_evaluations: int = 5  # driver evaluations per interval of "reference"

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def load(path: str | Path) -> Scenario:
    """Read and validate a scenario file."""
    shipped = " (give a path, or the name of a shipped scenario: cmmg scenarios lists them)"
    return from_dict(read_toml(path, ScenarioError, "scenario file", shipped), str(path))


def from_dict(data: dict, source: str = "<scenario>") -> Scenario:
    """Validate a scenario given as a dict (the parsed TOML)."""
    allowed_top = set(SCHEMA[""]) | set(TABLES)
    for key in data:
        if key not in allowed_top:
            raise ScenarioError(
                f"{source}: unknown key {key!r}; allowed: {', '.join(sorted(allowed_top))}"
            )
    values: dict = {}
    for table, keys in SCHEMA.items():
        if table == "obstruction" and table not in data:
            continue
        section = data if table == "" else data.get(table, {})
        ignore = TABLES if table == "" else ()
        checked = check_table(section, keys, source, ScenarioError, table, ignore)
        values |= {(f"{table}.{k}" if table else k): v for k, v in checked.items()}
    overrides = data.get("parameters", {})
    if not isinstance(overrides, dict):
        raise ScenarioError(f"{source}: [parameters] must be a table of parameter values")
    parameter_set = values["parameter_set"]
    if parameter_set.endswith(".toml"):  # a parameter file, relative to the scenario file
        parameter_set = str(Path(source).parent / parameter_set)
    _check_parameter_set(parameter_set, overrides, source)
    if "obstruction" in data:
        _check_obstruction(values, source)
    try:
        urethra = parse_urethra(data.get("urethra", {}), source, "obstruction" in data)
        inflow = parse_inflow(data["inflow"], source) if "inflow" in data else None
    except CouplingError as err:
        raise ScenarioError(str(err)) from None
    _check_inflow(parameter_set, overrides, inflow, source)
    return Scenario(
        name=values["name"],
        description=values["description"],
        parameters=parameter_set,
        sham_days=float(values["protocol.sham_days"]),
        days=float(values["protocol.days"]),
        growth_law=values["growth.law"],
        alpha_c=float(values["growth.alpha_c"]),
        alpha_m=float(values["growth.alpha_m"]),
        beta_m=float(values["growth.beta_m"]),
        time_unit_days=float(values["growth.time_unit_days"]),
        m_smc_max=None if math.isinf(values["growth.m_smc_max"]) else values["growth.m_smc_max"],
        leaky_step_hours=float(values["output.leaky_step_hours"]),
        trace_days=[float(d) for d in values["output.trace_days"]],
        figures=values["output.figures"],
        obstruction=(
            {"P_c": float(values["obstruction.P_c"]), "alpha": float(values["obstruction.alpha"])}
            if "obstruction" in data
            else None
        ),
        release_day=float(values.get("obstruction.release_day", 0.0)) or None,
        obstruction_steps=[
            (float(d), float(p), float(a)) for d, p, a in values.get("obstruction.steps", [])
        ],
        overrides={k: v if isinstance(v, bool) else float(v) for k, v in overrides.items()},
        source=source,
        urethra=urethra,
        inflow=inflow,
        coupling=values["growth.coupling"],
        coupling_evaluations=int(values["growth.coupling_evaluations"]),
    )


def _check_parameter_set(name: str, overrides: dict, source: str) -> None:
    """[parameters] through the FMU's own check (one code path): each value's type and range,
    then the consistency of the whole set as the FMU will see it."""
    try:
        pset = get_parameter_set(name)
    except KeyError as err:
        raise ScenarioError(f"{source}: parameter_set = {name!r}: {err.args[0]}") from None
    for key, value in overrides.items():
        if key not in pset:
            raise ScenarioError(
                f"{source}: unknown key 'parameters.{key}'; allowed: the "
                f"parameters of set {name!r} ({', '.join(sorted(pset))})"
            )
        try:
            check_value(key, value)
        except ParameterError as err:
            raise ScenarioError(f"{source}: parameters.{err}") from None
    try:
        check_parameters(pset.values() | overrides)
    except ParameterError as err:
        raise ScenarioError(f"{source}: [parameters] with set {name!r}: {err}") from None


def _check_obstruction(values: dict, source: str) -> None:
    """The obstruction's P_c and alpha are the FMU's inputs: the same ranges apply."""
    for key in ("P_c", "alpha"):
        try:
            check_value(key, values[f"obstruction.{key}"])
        except ParameterError as err:
            raise ScenarioError(f"{source}: obstruction.{err}") from None
    # The steps too, at load: not when the run reaches them, days into it.
    for i, (day, P_c, alpha) in enumerate(values.get("obstruction.steps", [])):
        for key, value in (("P_c", P_c), ("alpha", alpha)):
            try:
                check_value(key, value)
            except ParameterError as err:
                raise ScenarioError(
                    f"{source}: obstruction.steps[{i}] (day {day:g}): {err}"
                ) from None


def _check_inflow(pset_name: str, overrides: dict, inflow, source: str) -> None:
    """A run whose bladder never fills can produce no void: refused, not run to 0 rows."""
    if inflow is not None:
        return
    q = overrides.get("Q_in", get_parameter_set(pset_name).value("Q_in"))
    if q == 0.0:
        raise ScenarioError(
            f"{source}: Q_in = 0 (no [inflow] table): the bladder never fills, so the run "
            "can produce no void; give a Q_in > 0 in [parameters] or an [inflow] table"
        )


def listing(directory: str | Path = "scenarios") -> dict[str, str]:
    """Name -> description of the scenario files in ``directory``."""
    out = {}
    for p in sorted(Path(directory).glob("*.toml")):
        try:
            out[p.name] = load(p).description
        except ScenarioError as err:
            out[p.name] = f"(invalid: {err})"
    return out
