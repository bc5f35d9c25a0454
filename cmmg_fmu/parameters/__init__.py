"""Parameter sets: every value with its SI unit and its source (table, equation or calibration).

A ``ParameterSet`` builds the physics objects (``Bladder``, ``Inputs``, ``CycleSettings``) and
gives the FMU its start values.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

from ..physics.membrane import LAYER_NAMES, Bladder, Layer
from ..physics.micturition import CycleSettings, Inputs
from . import input_files


@dataclass(frozen=True)
class Parameter:
    """A value in SI units, its unit, and where it comes from."""

    value: float | bool
    unit: str
    source: str


class ParameterSet(Mapping):
    """An immutable mapping name -> Parameter with constructors for the physics objects."""

    def __init__(self, name: str, parameters: dict[str, Parameter], meta: dict | None = None):
        self.name = name
        self._p = dict(parameters)
        #: what the set was calibrated from (``cmmg calibrate``'s [data] table): the data
        #: file's name, its targets with their spread, the bladder mass; empty for ``sham``
        self.meta = dict(meta or {})

    def __getitem__(self, key: str) -> Parameter:
        return self._p[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._p)

    def __len__(self) -> int:
        return len(self._p)

    def value(self, key: str) -> float:
        """The SI value of parameter ``key``."""
        return self._p[key].value

    def values(self) -> dict[str, float]:  # type: ignore[override]
        """All values as a plain dict (SI units)."""
        return {k: p.value for k, p in self._p.items()}

    def updated(self, name: str | None = None, **values: float) -> ParameterSet:
        """A copy with some values replaced (their source becomes 'set by the user')."""
        new = dict(self._p)
        for key, value in values.items():
            if key not in new:
                raise KeyError(f"unknown parameter {key!r}; known: {', '.join(sorted(new))}")
            new[key] = Parameter(value, new[key].unit, "set by the user")
        return ParameterSet(name or self.name, new, self.meta)


def bladder_from_values(v: Mapping[str, float]) -> Bladder:
    """The physics ``Bladder`` from a flat dict of parameter values (FMU variable names)."""
    layers = {
        name: Layer(
            (v[f"lambda_Rc_{name}_min"], v[f"lambda_Rc_{name}_mode"], v[f"lambda_Rc_{name}_max"]),
            v[f"k_c_{name}"],
            v[f"r_{name}"],
        )
        for name in LAYER_NAMES
    }
    return Bladder(
        R_0=v["R_0"],
        H_0=v["H_0"],
        k_nc=v["k_nc"],
        layers=layers,
        k_act=v["k_act"],
        lambda_m_min=v["lambda_m_min"],
        lambda_m_max=v["lambda_m_max"],
        lambda_m_h=v["lambda_m_h"],
        lambda_Rm=v["lambda_Rm"],
        m_smc=v["m_smc"],
        m_c=v["m_c"],
        k_nc_factor=v["k_nc_factor"],
        membrane_folding=bool(v["membrane_folding"]),
    )


def inputs_from_values(v: Mapping[str, float]) -> Inputs:
    """The physics ``Inputs`` from a flat dict of values."""
    return Inputs(Q_in=v["Q_in"], alpha=v["alpha"], P_c=v["P_c"], stimulus=v["stimulus"])


def settings_from_values(v: Mapping[str, float]) -> CycleSettings:
    """The physics ``CycleSettings`` from a flat dict of values."""
    return CycleSettings(
        k_m1=v["k_m1"],
        k_m2=v["k_m2"],
        Q_crit_fraction=v["Q_crit_fraction"],
        leak_exit_margin=v["leak_exit_margin"],
        external_stimulus=bool(v["external_stimulus"]),
        rtol=v["rtol"],
    )


def read_toml(path: str | Path, error: type[Exception], what: str, where: str = "") -> dict:
    """A TOML file as a dict; a missing, unreadable or malformed file raises ``error`` with a
    one-line message naming the file (``what`` says what kind of file it should be, ``where``
    is added to the message of a missing one). A UTF-8 byte-order mark (as some editors
    write) is allowed."""
    path = Path(path)
    try:
        text = input_files.read_bytes(path, input_files.TOML_LIMIT).decode("utf-8-sig")
        return tomllib.loads(text)
    except FileNotFoundError:
        raise error(f"{path}: no such {what}{where}") from None
    except IsADirectoryError:
        raise error(f"{path}: is a directory, not a {what}") from None
    except input_files.InputFileError as err:
        raise error(f"{path}: is {err}; a {what} must be a file") from None
    except RecursionError:  # tomllib parses nested arrays and tables recursively
        raise error(f"{path}: not a {what}: nested too deep for the TOML parser") from None
    except OSError as err:
        raise error(f"{path}: the {what} cannot be read ({err.strerror or err})") from None
    except UnicodeDecodeError as err:
        raise error(
            f"{path}: not a {what}: not UTF-8 text (byte {err.start}); TOML files are UTF-8"
        ) from None
    except tomllib.TOMLDecodeError as err:
        raise error(f"{path}: not valid TOML: {err}") from None


class ParameterFileError(KeyError):
    """A parameter set or file that cannot be used; ``args[0]`` is the one-line message."""

    def __str__(self) -> str:
        return str(self.args[0])


def get(name: str, _seen: tuple[str, ...] = ()) -> ParameterSet:
    """The parameter set called ``name`` ('sham'), or a parameter file ``*.toml`` written by
    ``cmmg calibrate``."""
    from . import sham

    sets = {"sham": sham.SHAM}
    if name.endswith(".toml"):
        return load_file(name, _seen)
    if name in SHIPPED:  # calibrated by `cmmg calibrate`, shipped as a file beside this one
        return load_file(Path(__file__).parent / SHIPPED[name], _seen)
    if name not in sets:
        known = ", ".join([*sets, *SHIPPED])
        raise ParameterFileError(f"unknown parameter set {name!r}; known: {known} or a .toml file")
    return sets[name]


#: Named sets shipped as parameter files written by ``cmmg calibrate`` (name -> file here).
SHIPPED = {
    "human_adult_male": "human_adult_male.toml",  # scenarios/data/human_adult_male.toml
    "human_adult_female": "human_adult_female.toml",  # scenarios/data/human_adult_female.toml
}


#: Keys of a parameter file.
FILE_KEYS = ("name", "base", "values", "data")


def load_file(path: str | Path, _seen: tuple[str, ...] = ()) -> ParameterSet:
    """A parameter file: a base set updated with [values] (SI), each with its comment's source.

    ``base`` is a set name or another parameter file, relative to this one. Every value gets
    the FMU's own checks (``checks.check_parameters``): its type, its range, and the
    consistency of the whole set.
    """
    from .checks import ParameterError, check_parameters, check_value

    path = Path(path)
    key = str(path.resolve())
    if key in _seen:
        raise ParameterFileError(f"{path}: its base chain comes back to itself")
    data = read_toml(path, ParameterFileError, "parameter file")
    for k in data:
        if k not in FILE_KEYS:
            raise ParameterFileError(f"{path}: unknown key {k!r}; allowed: {', '.join(FILE_KEYS)}")
    name, base_name, values = data.get("name", path.stem), data.get("base", "sham"), None
    values = data.get("values", {})
    if not isinstance(name, str) or not isinstance(base_name, str) or not base_name:
        raise ParameterFileError(f"{path}: name and base must be strings (base: a set or file)")
    if not isinstance(values, dict):
        raise ParameterFileError(f"{path}: [values] must be a table of parameter values")
    if base_name.endswith(".toml"):
        base_name = str(path.parent / base_name)
    try:
        base = get(base_name, (*_seen, key))
    except ParameterFileError as err:
        raise ParameterFileError(f"{path}: base = {data.get('base')!r}: {err}") from None
    new = dict(base._p)
    for k, value in values.items():
        if k not in new:
            raise ParameterFileError(f"{path}: unknown parameter {k!r}")
        try:
            value = check_value(k, value)
        except ParameterError as err:
            raise ParameterFileError(f"{path}: values.{err}") from None
        new[k] = Parameter(value, new[k].unit, f"calibrated ({path.name})")
    try:
        check_parameters({k: p.value for k, p in new.items()})
    except ParameterError as err:
        raise ParameterFileError(f"{path}: [values]: {err}") from None
    return ParameterSet(name, new, _checked_data(path, data.get("data")))


#: A measured bladder mass in kg: from a mouse's (~20 mg) to well above a human's (~50 g); a
#: mass typed in g or mg falls outside.
BLADDER_MASS_RANGE = (1e-6, 1.0)


def _checked_data(path: Path, data) -> dict | None:
    """The [data] table of a parameter file (what a run of the set is compared with and its
    bladder mass), checked at load: a run uses it only after it has finished."""
    if data is None:
        return None
    if not isinstance(data, dict):
        raise ParameterFileError(f"{path}: [data] must be a table")
    unknown = set(data) - {"name", "file", "bladder_mass", "targets"}
    if unknown:
        raise ParameterFileError(
            f"{path}: unknown key data.{sorted(unknown)[0]}; allowed: name, file, "
            "bladder_mass, targets"
        )
    for key in ("name", "file"):
        if key in data and not isinstance(data[key], str):
            raise ParameterFileError(f"{path}: data.{key} = {data[key]!r} must be a string")
    if "bladder_mass" in data:
        low, high = BLADDER_MASS_RANGE
        m = data["bladder_mass"]
        if not (_is_number(m) and low <= m <= high):
            raise ParameterFileError(
                f"{path}: data.bladder_mass = {m!r} must be a mass in kg in [{low:g}, {high:g}] "
                "(a mass in g or mg is 1e3 or 1e6 times too large)"
            )
    targets = data.get("targets", {})
    if not isinstance(targets, dict):
        raise ParameterFileError(f"{path}: data.targets must be a table of targets")
    for column, t in targets.items():
        _check_target(path, column, t)
    return data


def _check_target(path: Path, column: str, t) -> None:
    where = f"{path}: data.targets.{column}"
    if not (isinstance(t, dict) and isinstance(t.get("label"), str) and "mean" in t):
        raise ParameterFileError(f"{where} must be a table with a label (string) and a mean")
    if set(t) - {"label", "mean", "low", "high"}:
        raise ParameterFileError(f"{where} has keys other than label, mean, low and high")
    bounds = [t.get("low", t["mean"]), t["mean"], t.get("high", t["mean"])]
    if not all(map(_is_number, bounds)) or not bounds[0] <= bounds[1] <= bounds[2]:
        raise ParameterFileError(f"{where} needs finite numbers low <= mean <= high, got {t!r}")


def _is_number(x) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
