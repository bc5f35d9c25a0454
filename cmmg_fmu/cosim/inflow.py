"""Inflow Q_in from outside: a time series file or a connected inflow FMU.

Both are handed to the bladder as a piecewise-constant Q_in: the bladder's filling is then
closed form and exact between changes, and the master stops at every change.

- CSV, ``interpolation = "previous"``: each row's flow holds from its time until the next
  row's time (the breakpoints); after the last row, the last flow holds.
- CSV, ``interpolation = "linear"``: the piecewise-linear series is sampled every
  ``sample_step`` s, and each interval gets the interval's mean flow (the exact integral of
  the linear series), so the volume that flows in is the series' own.
- FMU: stepped every ``sample_step`` s; its output at the start of an interval holds over it
  (zero-order hold, what FMI co-simulation does with outputs).

CSV header: ``time,flow`` with values in s and m3/s, or units in brackets from
``time [s|min|h|d]`` and ``flow [m3/s|ml/s|ml/min|ml/h|ml/day]``.
"""

from __future__ import annotations

import bisect
import csv
import io
import math
from pathlib import Path

from ..parameters import input_files

TIME_UNITS = {"s": 1.0, "min": 60.0, "h": 3600.0, "d": 86400.0}
FLOW_UNITS = {
    "m3/s": 1.0,
    "ml/s": 1e-6,
    "ml/min": 1e-6 / 60.0,
    "ml/h": 1e-6 / 3600.0,
    "ml/day": 1e-6 / 86400.0,
}


class InflowError(ValueError):
    """A bad inflow series; the message names the file, row and value."""


#: Most breakpoints a series may have, as read or as sampled by ``interpolation = "linear"``
#: (a year of 30 s samples): beyond, a run would hold hundreds of MB of grid for an inflow.
MAX_POINTS = 1_000_000


def _unit(header: str, name: str, units: dict[str, float], path: str) -> float:
    text = header.strip()
    if "[" not in text:
        if text != name:
            raise InflowError(f"{path}: column {text!r} should be '{name}' or '{name} [unit]'")
        return 1.0
    label, unit = text.split("[", 1)
    unit = unit.rstrip("]").strip()
    if label.strip() != name or unit not in units:
        raise InflowError(
            f"{path}: column {text!r}: expected '{name} [unit]' with unit one of {', '.join(units)}"
        )
    return units[unit]


def read_csv(path: str | Path) -> tuple[list[float], list[float]]:
    """(times [s], flows [m3/s]) of a CSV inflow series, checked row by row."""
    path = str(path)
    rows = []
    try:
        text = input_files.read_bytes(path, input_files.CSV_LIMIT).decode("utf-8-sig")
        with io.StringIO(text, newline="") as f:
            for r in csv.reader(f):
                if r and not r[0].lstrip().startswith("#"):
                    rows.append(r)
                    if len(rows) > MAX_POINTS + 1:
                        raise InflowError(
                            f"{path}: more than {MAX_POINTS:,} rows; resample the series "
                            "coarser (the bladder fills in closed form between rows)"
                        )
    except input_files.InputFileError as err:
        raise InflowError(f"{path}: is {err}; a CSV inflow series must be a file") from None
    except OSError as err:
        raise InflowError(f"{path}: cannot be read ({err.strerror})") from None
    except UnicodeDecodeError as err:
        raise InflowError(
            f"{path}: not UTF-8 text (byte {err.start}); save the CSV as UTF-8"
        ) from None
    except csv.Error as err:
        raise InflowError(f"{path}: not a CSV file ({err})") from None
    if len(rows) < 2 or len(rows[0]) != 2:
        raise InflowError(f"{path}: needs a header 'time,flow' and at least one row")
    t_unit = _unit(rows[0][0], "time", TIME_UNITS, path)
    q_unit = _unit(rows[0][1], "flow", FLOW_UNITS, path)
    times, flows = [], []
    for n, row in enumerate(rows[1:], start=2):
        try:
            t, q = float(row[0]) * t_unit, float(row[1]) * q_unit
        except (ValueError, IndexError):
            raise InflowError(f"{path}: row {n} = {row!r} is not two numbers") from None
        if not (math.isfinite(t) and math.isfinite(q)) or q < 0.0:
            raise InflowError(f"{path}: row {n}: flow {row[1]!r} must be finite and >= 0")
        if times and t <= times[-1]:
            raise InflowError(f"{path}: row {n}: time {row[0]!r} does not increase")
        times.append(t)
        flows.append(q)
    return times, flows


class SeriesInflow:
    """A CSV series as a piecewise-constant inflow: ``value(t)`` and ``next_change(t)``."""

    def __init__(self, path: str | Path, interpolation: str = "previous", sample_step=600.0):
        times, flows = read_csv(path)
        if interpolation == "linear":
            times, flows = _interval_means(times, flows, sample_step)
        self.times, self.flows = times, flows

    def value(self, t: float) -> float:
        """Q_in in m3/s that holds from t on."""
        i = bisect.bisect_right(self.times, t) - 1
        return self.flows[max(i, 0)]

    def next_change(self, t: float) -> float:
        """Time in s of the next breakpoint after t (inf after the last)."""
        i = bisect.bisect_right(self.times, t)
        return self.times[i] if i < len(self.times) else math.inf

    def advance(self, t: float) -> None:
        """Nothing to do: a series is a function of time."""


def _interval_means(times, flows, step):
    """Sample a piecewise-linear series every ``step`` s with each interval's mean flow."""

    def linear(t):
        i = min(max(bisect.bisect_right(times, t) - 1, 0), len(times) - 2)
        if t >= times[-1]:
            return flows[-1]
        w = (t - times[i]) / (times[i + 1] - times[i])
        return flows[i] + w * (flows[i + 1] - flows[i])

    n = int((times[-1] - times[0]) / step) + len(times)
    if n > MAX_POINTS:
        raise InflowError(
            f"interpolation = 'linear' with sample_step = {step:g} s over "
            f"{(times[-1] - times[0]) / 86400.0:g} days would need {n:,} points (at most "
            f"{MAX_POINTS:,}); use a larger sample_step or interpolation = 'previous'"
        )
    grid = sorted(
        set(times) | {times[0] + k * step for k in range(int((times[-1] - times[0]) / step))}
    )
    means = [0.5 * (linear(a) + linear(b)) for a, b in zip(grid, grid[1:], strict=False)]
    return grid, means + [flows[-1]]
