"""The growth and remodelling master: drives CMMGBladder.fmu void by void through fmpy.

One FMU instance runs the micturition cycle in real time t (s). After each completed void the
master reads the void's metrics and the stretches at its onset (kappa_F), integrates the G&R
laws over the time since the last update (tau = t / time unit), and sets the new recruitment
stretches, lambda_Rm and m_smc on the FMU's tunable parameters before the next fill. While the
bladder cannot void (after a failed contraction, and while leaking) it advances G&R on its own
steps from the current state, which is then kappa_F (decision 12).

The master never steps past an event of the cycle: it steps at most to the FMU's
``t_next_event``, so a void's G&R update happens exactly at the end of its flow, and the
result does not depend on how the master chunks time.
"""

from __future__ import annotations

import base64
import hashlib
import json
import math
import os
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from fmpy.fmi1 import FMICallException

from ..cosim.coupled import make_host
from ..cosim.host import FMUHost
from ..parameters import get as get_parameter_set
from ..parameters.sham import DEPOSITION
from ..physics.growth import (
    Drivers,
    GrowthLaw,
    GRState,
    Homeostasis,
    evolve,
    fibre_stretches,
    state_from_values,
    with_state,
)
from ..physics.membrane import LAYER_NAMES, bladder_mass, volumetric_growth, wall_thickness
from ..physics.micturition import FILLING, LEAKING
from ..physics.urodynamics import clinical_row
from ..scenario import Scenario

DAY = 86400.0
ML = 1e-6
SHAM_MASS = 0.11e-3  # kg, Table 2 sham mean
VOID_KEYS = (
    "volume", "residual", "duration", "Q_max", "Q_mean", "P_max", "P_fill_max",
    "lambda_F", "lambda_V", "lambda_m_F", "lambda_m_V", "t_trigger", "t_end",
    "time_to_Q_max", "P_det_Q_max", "voiding_efficiency", "BOOI", "BCI",
)  # fmt: skip
VOID_CLASSES = ("BOOI", "BCI")  # Integer outputs last_void_class.* of the last void
TRACE_KEYS = ("P", "Q", "V", "S")
FINE_STEP = 0.05  # s, host step of traced voids
MIN_CHUNK = 60.0  # s


@dataclass
class RunResult:
    """Rows (one per void and per leaky G&R step), traced voids, and the values used."""

    scenario: Scenario
    values: dict
    rows: list[dict] = field(default_factory=list)
    traces: dict[float, list[dict]] = field(default_factory=dict)
    reference: Homeostasis | None = None
    #: what the parameter set was calibrated from (ParameterSet.meta; empty for sham)
    data: dict = field(default_factory=dict)


def growth_law(scenario: Scenario, values: dict) -> GrowthLaw:
    """The G&R law of a scenario, with the parameter set's set points."""
    return GrowthLaw(
        alpha_c=scenario.alpha_c,
        alpha_m=scenario.alpha_m,
        beta_m=scenario.beta_m,
        deposition=DEPOSITION,
        lambda_m_h=values["lambda_m_h"],
        law=scenario.growth_law,
        time_unit=scenario.time_unit_days * DAY,
        m_smc_max=scenario.m_smc_max or math.inf,
    )


def run(
    scenario: Scenario,
    fmu: str | Path | FMUHost | None,
    progress: Callable[[float], None] | None = None,
    checkpoint: str | Path | None = None,
    resume: bool = False,
    host: str = "fmu",
) -> RunResult:
    """Run a scenario through the FMU; ``progress(days_done)`` is called as time advances.

    ``fmu`` is the FMU's path (the run instantiates it and frees it at the end) or an instance
    that the caller owns, which is reset (fmi2Reset) and reused: a sweep runs many samples on
    one instance per worker.

    With ``checkpoint`` the run saves its whole state (FMU state included) to that JSON file
    every ``CHECKPOINT_DAYS`` simulated days (after the first, at most once in
    ``CHECKPOINT_SECONDS`` of wall time); with ``resume`` it continues from it, and the
    result is identical to an uninterrupted run. ``host="in-process"`` drives the FMU's slave
    class directly, without FMI (``fmu`` is then not used): the same rows, the reference
    for the FMI overhead (benchmarks/suite.py).
    """
    values = get_parameter_set(scenario.parameters).values() | scenario.overrides
    owned = not isinstance(fmu, FMUHost)
    host = _open_host(host, fmu, scenario) if owned else fmu
    if not owned:
        host.reset()
    try:
        from .coupling import run_class  # the coupling schemes subclass _Run

        r = run_class(scenario.coupling)(scenario, values, host, progress)
        r.checkpoint = Path(checkpoint) if checkpoint else None
        if resume:
            r.load_checkpoint()
        else:
            host.start(values)
        result = r.go()
    finally:
        if owned:
            host.close()
    for message in physics_warnings(result):
        warnings.warn(message, PhysicsWarning, stacklevel=2)
    return result


class PhysicsWarning(UserWarning):
    """A run that ends OK whose physics points to a mistake in its inputs (often a unit)."""


#: 1, a filled volume this many times the first void's (ten times its radius) is past any
#: bladder (decision 56)
GROWN_VOLUME_FACTOR = 1000.0


def physics_warnings(result: RunResult) -> list[str]:
    """What a finished run's rows say is unphysiological: no void and no leak at all (the
    bladder never filled to its urethra's opening), or a bladder whose filled volume (R_F
    cubed) grew past GROWN_VOLUME_FACTOR times that of its first void (decision 56). An
    obstructed run that only leaks has filled: its rows are the leaky steps."""
    days = result.scenario.sham_days + result.scenario.days
    if not result.rows:
        return [
            f"{result.scenario.name}: no void and no leak in {days:g} days; check the units "
            "of Q_in, the inflow and the urethra (the sham bladder voids about once a day)"
        ]
    voids = [r for r in result.rows if r["phase"] == "void"]
    if not voids:
        return []
    R_F = [r["R_F_mm"] for r in result.rows if math.isfinite(r["R_F_mm"])]
    growth = (max(R_F) / voids[0]["R_F_mm"]) ** 3
    if growth > GROWN_VOLUME_FACTOR:
        return [
            f"{result.scenario.name}: the filled volume grew {growth:.3g} times that of the "
            f"first void (more than {GROWN_VOLUME_FACTOR:g}, past any bladder); "
            "check the units of the inputs"
        ]
    return []


def _open_host(kind: str, fmu: str | Path | None, scenario: Scenario):
    if kind == "fmu":
        if fmu is None:
            raise ValueError("host='fmu' needs the path of CMMGBladder.fmu")
        return make_host(scenario, fmu, instance_name=scenario.name)
    if kind == "in-process":
        if scenario.urethra is not None or scenario.inflow is not None:
            raise ValueError(
                "host='in-process' runs the bladder with its internal urethra only; "
                f"scenario {scenario.name!r} has an [urethra] or [inflow] table"
            )
        from ..cosim.inprocess import InProcessHost  # imports pythonfmu only when asked for

        return InProcessHost(instance_name=scenario.name)
    raise ValueError(f"host = {kind!r} must be 'fmu' or 'in-process'")


#: The master's own state that a checkpoint holds (besides the FMU's, the rows and traces).
_CHECKPOINTED = (
    "t_update",
    "chunk",
    "last_trigger",
    "obstructed",
    "changes_done",
    "pending_traces",
    "_trace",
    "next_checkpoint",
)
CHECKPOINT_DAYS = 2.0
#: ... and at most once in this many seconds of wall time after the first: the work a kill
#: loses is bounded in wall time, and a checkpoint's FMU state is not free to take.
CHECKPOINT_SECONDS = 5.0


def log_path(checkpoint: Path, kind: str) -> Path:
    """The file of a checkpoint's ``kind`` ("rows" or "traces"), one JSON line per item,
    appended at every checkpoint with only the items new since the last one: a run's rows
    and traces are encoded once, not at every checkpoint (the checkpoint names each file by
    count, length and SHA-256; a tail written after it, by a save that was killed, is not
    the checkpoint's)."""
    return checkpoint.with_name(f"{checkpoint.stem}.{kind}.jsonl")


def rows_path(checkpoint: Path) -> Path:
    """The rows file of a checkpoint (``log_path``)."""
    return log_path(checkpoint, "rows")


class _AppendLog:
    """One append-only file of a checkpoint, as the last checkpoint left it."""

    def __init__(self, kind: str):
        self.kind, self.count, self.length = kind, 0, 0
        self.hash = hashlib.sha256()

    def append(self, checkpoint: Path, items: list) -> dict:
        """Append ``items[self.count:]`` after cutting off what a killed save may have
        appended beyond the last checkpoint; the entry the checkpoint names the file by."""
        new = b"".join(json.dumps(x).encode("utf-8") + b"\n" for x in items[self.count :])
        flags = os.O_WRONLY | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0)
        with os.fdopen(os.open(log_path(checkpoint, self.kind), flags, 0o644), "wb") as file:
            file.truncate(self.length)
            file.seek(self.length)
            file.write(new)
        self.hash.update(new)
        self.count, self.length = len(items), self.length + len(new)
        return {"count": self.count, "bytes": self.length, "sha256": self.hash.hexdigest()}

    def read(self, checkpoint: Path, saved, way_out: str) -> list:
        """The items the checkpoint names by ``saved``, their SHA-256 checked (CheckpointError
        naming the file otherwise); this log then continues after them."""
        path = log_path(checkpoint, self.kind)
        if not (
            isinstance(saved, dict)
            and set(saved) == {"count", "bytes", "sha256"}
            and all(isinstance(saved[k], int) and saved[k] >= 0 for k in ("count", "bytes"))
        ):
            raise CheckpointError(
                f"{checkpoint}: {self.kind}_file = {saved!r} is not a count, length and hash"
            )
        try:
            with path.open("rb") as file:
                text = file.read(saved["bytes"])
        except OSError as err:
            raise CheckpointError(f"{path}: cannot be read ({err}); {way_out}") from None
        digest = hashlib.sha256(text)
        if len(text) != saved["bytes"] or digest.hexdigest() != saved["sha256"]:
            raise CheckpointError(
                f"{path}: its first {saved['bytes']} bytes are not those the checkpoint "
                f"recorded (the file was changed, cut short or damaged); not resumed; {way_out}"
            )
        try:
            items = [json.loads(line) for line in text.decode("utf-8").splitlines()]
        except (UnicodeDecodeError, ValueError, RecursionError) as err:
            raise CheckpointError(
                f"{path}: not JSON lines ({err}); not resumed; {way_out}"
            ) from None
        if len(items) != saved["count"]:
            raise CheckpointError(f"{path}: {len(items)} lines, not {saved['count']}")
        self.count, self.length, self.hash = saved["count"], saved["bytes"], digest
        return items


class CheckpointError(ValueError):
    """A checkpoint that cannot be resumed from; the message names the file and the way out."""


class RunError(RuntimeError):
    """A run that cannot go on (its time stopped advancing); the message says where."""


def checkpoint_checksum(data: dict) -> str:
    """SHA-256 of a checkpoint's content (every key but ``checksum``), canonical JSON."""
    body = {k: v for k, v in data.items() if k != "checksum"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def read_checkpoint(path: Path, logs: dict | None = None) -> dict:
    """The checkpoint's JSON, its keys and checksum checked (CheckpointError naming ``path``),
    with the rows and traces of its append-only files (read into ``logs``, if given, which
    then continue after them)."""
    way_out = (
        f"delete {path.parent} to start the run afresh (without --resume)"
        if path.parent.name.endswith(".partial")
        else "start the run afresh"
    )
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as err:
        raise CheckpointError(
            f"{path}: not a readable checkpoint ({type(err).__name__}: {err}); {way_out}"
        ) from None
    keys = {"scenario", "t", "fmu_state", "gr_state", "reference", "master"}
    keys |= {f"{kind}_file" for kind in _LOGGED}
    if not isinstance(data, dict) or not keys <= set(data):
        raise CheckpointError(f"{path}: not a checkpoint of cmmg run (keys missing); {way_out}")
    if data.get("checksum") != checkpoint_checksum(data):
        raise CheckpointError(
            f"{path}: its checksum does not match its content (the file was changed or "
            f"damaged); not resumed; {way_out}"
        )
    logs = logs if logs is not None else {kind: _AppendLog(kind) for kind in _LOGGED}
    for kind in _LOGGED:
        data[kind] = logs[kind].read(path, data[f"{kind}_file"], way_out)
    return data


#: What a checkpoint keeps in append-only files (``log_path``) rather than in itself.
_LOGGED = ("rows", "traces")


def _finite(x) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def _first_difference(saved, now, where: str = "") -> str | None:
    """The first key path at which two JSON values differ, with both values; None if equal."""
    if isinstance(saved, dict) and isinstance(now, dict):
        for key in sorted(set(saved) | set(now), key=str):
            if key not in saved or key not in now:
                side = "the checkpoint" if key not in now else "this run"
                return f"{where}{key} is only in {side}"
            found = _first_difference(saved[key], now[key], f"{where}{key}.")
            if found is not None:
                return found
        return None
    if saved != now or type(saved) is not type(now):
        return f"{where.rstrip('.')} was {saved!r} and is {now!r} now"
    return None


def _check_same_run(data: dict, scenario: dict, values: dict, identity, path: Path) -> None:
    """Refuse (one line naming what changed) a checkpoint of another scenario, other
    parameter values or another build of the FMU: its rows and states were computed with
    those, and a resumed run would mix two runs in one table."""
    for key, now, what in (
        ("scenario", scenario, "the scenario"),
        ("values", values, "a parameter value (the parameter set or the scenario's overrides)"),
        ("fmu", identity, "the FMU (another build or another file)"),
    ):
        if key not in data:
            raise CheckpointError(f"{path}: it does not record {key}; not resumed")
        changed = _first_difference(data[key], json.loads(json.dumps(now)))
        if changed is not None:
            raise CheckpointError(
                f"{path}: {what} changed since the checkpoint ({changed}); not resumed; "
                "start the run afresh or undo the change"
            )


def _check_checkpoint_values(
    data: dict,
    t_end: float,
    path: Path,
    checkpointed: tuple[str, ...] = _CHECKPOINTED,
    *,
    changes: int,
) -> None:
    """Every restored number in its range (a checksum does not prove the writer was sane);
    ``changes``: the number of input changes in the scenario's schedule."""

    def bad(what: str) -> CheckpointError:
        return CheckpointError(f"{path}: {what}; not resumed")

    if not (_finite(data["t"]) and 0.0 <= data["t"] <= t_end):
        raise bad(f"t = {data['t']!r} s is not a time of this run (0 to {t_end:g} s)")
    gr = data["gr_state"]
    if not (isinstance(gr, list) and len(gr) == 11 and all(_finite(x) and x > 0 for x in gr[:10])):
        raise bad(f"gr_state = {gr!r} is not 10 stretches > 0 and m_smc")
    if not (_finite(gr[10]) and gr[10] >= 0.0):
        raise bad(f"gr_state m_smc = {gr[10]!r} must be a finite number >= 0")
    ref = data["reference"]
    if ref is not None and not (isinstance(ref, list) and len(ref) == 3 and all(map(_finite, ref))):
        raise bad(f"reference = {ref!r} is not three finite numbers")
    if not (isinstance(data["rows"], list) and all(isinstance(r, dict) for r in data["rows"])):
        raise bad("rows is not a list of rows")
    if not (isinstance(data["traces"], list) and all(len(x) == 2 for x in data["traces"])):
        raise bad("traces is not a list of [day, trace]")
    m = data["master"]
    if not (isinstance(m, dict) and set(m) == set(checkpointed)):
        raise bad(f"master holds {sorted(m) if isinstance(m, dict) else m!r}")
    for name in ("t_update", "next_checkpoint"):
        if not _finite(m[name]):
            raise bad(f"master.{name} = {m[name]!r} is not a finite number")
    if not (_finite(m["chunk"]) and m["chunk"] > 0.0):
        raise bad(f"master.chunk = {m['chunk']!r} must be a number of seconds > 0")
    done = m["changes_done"]
    if not (isinstance(done, int) and not isinstance(done, bool) and 0 <= done <= changes):
        raise bad(f"master.changes_done = {done!r} must be 0 to {changes} (the schedule's changes)")
    if not isinstance(m["pending_traces"], list) or not all(map(_finite, m["pending_traces"])):
        raise bad(f"master.pending_traces = {m['pending_traces']!r} is not a list of days")
    if not isinstance(data["fmu_state"], str):
        raise bad("fmu_state is not base64 text")


class _Run:
    checkpointed = _CHECKPOINTED

    def __init__(self, scenario: Scenario, values: dict, host: FMUHost, progress):
        self.sc, self.values, self.host = scenario, values, host
        self.progress = progress or (lambda _days: None)
        self.law = growth_law(scenario, values)
        pset = get_parameter_set(scenario.parameters)
        #: bladder mass at tau = 0 (kg): the data file's, else the sham rat's (Table 2)
        self.reference_mass = pset.meta.get("bladder_mass", SHAM_MASS)
        self.state: GRState = state_from_values(values)
        self.result = RunResult(scenario, values, data=pset.meta)
        self.t_obstruct = scenario.sham_days * DAY
        self.t_end = self.t_obstruct + scenario.days * DAY
        self.t_update = 0.0
        self.chunk = DAY
        self.last_trigger = math.nan
        self.obstructed = False
        self.changes_done = 0
        self.pending_traces = sorted(scenario.trace_days)
        self._trace: list[dict] | None = None
        self.checkpoint: Path | None = None
        self.next_checkpoint = CHECKPOINT_DAYS * DAY
        self._saved_at: float | None = None  # time.monotonic() of the last checkpoint
        self._logs = {kind: _AppendLog(kind) for kind in _LOGGED}

    # ---------------------------------------------------------------------- main loop
    def go(self) -> RunResult:
        while self.host.t < self.t_end - 1e-6:
            self._apply_due_changes()
            h = min(self.chunk, self.t_end - self.host.t, self._time_to_next_change())
            t_before = self.host.t
            self._advance(h)
            if not self.host.t > t_before:  # also NaN: a loop that would never end
                raise RunError(
                    f"time stopped advancing at t = {t_before!r} s (step {h!r} s); not run on"
                )
            self.progress(self.host.t / DAY)
            if self.checkpoint and self.host.t >= self.next_checkpoint and self._checkpoint_due():
                self.save_checkpoint()
        return self.result

    # ---------------------------------------------------------------------- checkpoints
    def _checkpoint_due(self) -> bool:
        """The first checkpoint at its day, later ones CHECKPOINT_SECONDS apart or more (the
        work a kill loses is bounded in wall time; results do not depend on it, since a
        resumed run continues exactly)."""
        return self._saved_at is None or time.monotonic() - self._saved_at >= CHECKPOINT_SECONDS

    def save_checkpoint(self) -> None:
        """Write the whole run state atomically (JSON; the FMU state as base64), with a
        SHA-256 checksum of its content, through a temporary file of this process."""
        self.next_checkpoint = self.host.t + CHECKPOINT_DAYS * DAY
        self._saved_at = time.monotonic()
        data = {
            "scenario": self.sc.to_dict(),
            "values": self.values,
            "fmu": getattr(self.host, "identity", None),
            "t": self.host.t,
            "fmu_state": base64.b64encode(self.host.serialize()).decode("ascii"),
            "gr_state": self.state.as_vector(),
            "reference": None
            if self.result.reference is None
            else [
                self.result.reference.void_volume,
                self.result.reference.Q_mean,
                self.result.reference.contractile_range,
            ],
            "rows_file": self._logs["rows"].append(self.checkpoint, self.result.rows),
            "traces_file": self._logs["traces"].append(
                self.checkpoint, [[day, trace] for day, trace in self.result.traces.items()]
            ),
            "master": {name: getattr(self, name) for name in self.checkpointed},
        }
        # The checksum is taken on the content as it is, not on what a reader loads: the
        # content is JSON's own types with string keys, so both encode to the same canonical
        # text (tuples read back as lists, floats exactly). The file keeps key order.
        data["checksum"] = checkpoint_checksum(data)
        tmp = self.checkpoint.with_name(f"{self.checkpoint.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps(data))
        os.replace(tmp, self.checkpoint)

    def load_checkpoint(self) -> None:
        """Continue from the checkpoint file (refused if it is another scenario's, damaged or
        changed: its checksum and every value are checked before anything is restored)."""
        if self.checkpoint is None or not self.checkpoint.exists():
            raise FileNotFoundError(f"no checkpoint to resume from at {self.checkpoint}")
        data = read_checkpoint(self.checkpoint, self._logs)
        identity = getattr(self.host, "identity", None)
        _check_same_run(data, self.sc.to_dict(), self.values, identity, self.checkpoint)
        changes = len(self._schedule())  # all of them: nothing is restored yet
        _check_checkpoint_values(
            data, self.t_end, self.checkpoint, self.checkpointed, changes=changes
        )
        try:
            fmu_state = base64.b64decode(data["fmu_state"], validate=True)
        except ValueError:
            raise CheckpointError(f"{self.checkpoint}: fmu_state is not base64") from None
        self.host.start(self.values)
        try:
            self.host.deserialize(fmu_state, data["t"])
        except FMICallException as err:
            raise CheckpointError(
                f"{self.checkpoint}: the FMU refused its saved state ({err}); not resumed"
            ) from None
        self.state = GRState.from_vector(data["gr_state"])
        if data["reference"] is not None:
            self.result.reference = Homeostasis(*data["reference"])
        self.result.rows = data["rows"]
        self.result.traces = {day: trace for day, trace in data["traces"]}
        for name, value in data["master"].items():
            setattr(self, name, value)

    def _schedule(self) -> list[tuple[float, dict]]:
        """Input changes: the obstruction at tau = 0 and, if any, its release."""
        sc = self.sc
        if sc.obstruction is None:
            return []
        changes = [(self.t_obstruct, sc.obstruction)]
        for day, P_c, alpha in sc.obstruction_steps:  # an obstruction that develops
            changes.append((self.t_obstruct + day * DAY, {"P_c": P_c, "alpha": alpha}))
        if sc.release_day is not None:
            sham = {"P_c": self.values["P_c"], "alpha": self.values["alpha"]}
            changes.append((self.t_obstruct + sc.release_day * DAY, sham))
        changes.sort(key=lambda change: change[0])
        return changes[self.changes_done :]

    def _time_to_next_change(self) -> float:
        pending = self._schedule()
        if not pending:
            return math.inf
        return max(pending[0][0] - self.host.t, 4.0 * math.ulp(pending[0][0]))

    def _apply_due_changes(self) -> None:
        if not self.obstructed and self.host.t >= self.t_obstruct - 1e-6:
            self.obstructed = True  # the G&R set points are frozen from tau = 0 on
        for t, inputs in self._schedule():
            if self.host.t < t - 1e-6:
                break
            self.host.set(inputs)
            self.changes_done += 1

    def _advance(self, h: float) -> None:
        host = self.host
        t_next = host.get(["t_next_event"])["t_next_event"]
        # at least a few ulps, so that a step that landed just short of an event crosses it
        h = min(h, max(t_next - host.t, 4.0 * math.ulp(host.t)))
        count = host.get_int("cycle_count")
        if self._trace_due(host.t + h):
            self._traced_step(h)
        else:
            host.step(h)
        if host.get_int("cycle_count") > count:
            self._void_update()
        elif host.get_int("phase") == LEAKING or not host.get_bool("armed"):
            self._leaky_update()

    # ---------------------------------------------------------------------- G&R updates
    def _tau_days(self) -> float:
        return (self.host.t - self.t_obstruct) / DAY

    def _last_void(self) -> dict:
        """The FMU's metrics of the void that just ended, with its ICS classes."""
        v = self.host.get(f"last_void.{k}" for k in VOID_KEYS)
        void = {k: v[f"last_void.{k}"] for k in VOID_KEYS}
        return void | {
            f"{k}_class": self.host.get_int(f"last_void_class.{k}") for k in VOID_CLASSES
        }

    def _void_update(self) -> None:
        void = self._last_void()
        t_trigger = void["t_trigger"]
        if self._trace is not None:
            self._finish_trace(t_trigger)
        drivers = Drivers(
            lambda_F=void["lambda_F"],
            void_volume=void["volume"],
            Q_mean=void["Q_mean"],
            contractile_range=void["lambda_m_F"] - void["lambda_m_V"],
        )
        if self.result.reference is None or not self.obstructed:
            self.result.reference = Homeostasis(
                drivers.void_volume, drivers.Q_mean, drivers.contractile_range
            )
        self._evolve(drivers)
        if not math.isnan(self.last_trigger):
            self.chunk = max(1.5 * (t_trigger - self.last_trigger), MIN_CHUNK)
        self.last_trigger = t_trigger
        self._row("void", void)

    def _leaky_update(self) -> None:
        lam = self.host.get(["lambda"])["lambda"]
        self._evolve(Drivers(lambda_F=lam))
        self.chunk = self.sc.leaky_step_hours * 3600.0
        out = self.host.get(["V", "P", "lambda_m"])
        self._row(
            "leaky",
            {
                "lambda_F": lam,
                "residual": out["V"],
                "P_max": out["P"],
                "lambda_m_F": out["lambda_m"],
            },
        )

    def _evolve(self, drivers: Drivers) -> None:
        dtau = (self.host.t - self.t_update) / self.law.time_unit
        self.t_update = self.host.t
        if self.result.reference is None:
            return
        self.state = evolve(self.state, self.law, drivers, self.result.reference, dtau)
        tunables = with_state({}, self.state)
        self.host.set(tunables)

    def _row(self, phase: str, void: dict) -> None:
        lam_F = void["lambda_F"]
        R_0 = self.values["R_0"]
        growth = volumetric_growth(self.state.m_smc)
        row = {
            "tau_days": self._tau_days(),
            "phase": phase,
            "void_volume_ml": void.get("volume", 0.0) / ML,
            "residual_volume_ml": void.get("residual", 0.0) / ML,
            "void_duration_s": void.get("duration", 0.0),
            "Q_max_ml_s": void.get("Q_max", 0.0) / ML,
            "Q_mean_ml_s": void.get("Q_mean", 0.0) / ML,
            "P_max_Pa": void.get("P_max", 0.0),
            "P_fill_max_Pa": void.get("P_fill_max", 0.0),
            "R_F_mm": R_0 * lam_F * 1e3,
            "R_V_mm": R_0 * void.get("lambda_V", lam_F) * 1e3,
            "lambda_m_F": void.get("lambda_m_F", 0.0),
            "lambda_m_V": void.get("lambda_m_V", void.get("lambda_m_F", 0.0)),
            "m_smc": self.state.m_smc,
            "lambda_Rm": self.state.lambda_Rm,
            "thickness_mm": wall_thickness(self.values["H_0"], lam_F, growth) * 1e3,
            "mass_g": bladder_mass(growth, self.reference_mass) * 1e3,
        }
        for layer in LAYER_NAMES:
            rc = self.state.lambda_Rc[layer]
            for q, x in zip(("min", "mode", "max"), rc, strict=True):
                row[f"lambda_Rc_{layer}_{q}"] = x
            for q, x in zip(("max", "mode", "min"), fibre_stretches(lam_F, rc), strict=True):
                row[f"lambda_c_{layer}_{q}"] = x
        # clinical units (issue 16); the clock time of day of the trigger for the diary
        t = void.get("t_trigger", self.host.t) if phase == "void" else self.host.t
        row["clock_h"] = (t / 3600.0) % 24.0
        row |= clinical_row(void)
        self.result.rows.append(row)

    # ---------------------------------------------------------------------- traces
    def _trace_due(self, t_step_end: float) -> bool:
        """A trace (the fill before it included) is recorded for the first void triggered on
        or after each trace day."""
        if self._trace is not None:
            return True
        tau_end = (t_step_end - self.t_obstruct) / DAY
        if self.pending_traces and tau_end >= self.pending_traces[0]:
            self._trace = []
            return True
        return False

    def _traced_step(self, h: float) -> None:
        """Fill in 40 steps up to the next event, step finely through an episode."""
        host = self.host
        inflow = getattr(host, "inflow", None)
        if host.get_int("phase") in (FILLING, LEAKING) and h > 40.0 and inflow is not None:
            # A varying inflow moves the trigger away from t_next_event; substeps that end
            # at the next inflow change or at the trigger still land on the trigger exactly,
            # and fine steps take over once the episode has begun (issue 16: the traces of
            # diurnal-inflow scenarios had missed their voids).
            t_stop = host.t + h
            for _ in range(40):
                # a step of a few ulps lets the host sample the inflow now, so that the
                # FMU's t_next_event is the trigger at the Q_in of the coming substep
                host.step(4.0 * math.ulp(host.t))
                t_next = min(host.get(["t_next_event"])["t_next_event"], inflow.next_change(host.t))
                dt = min(h / 40.0, t_stop - host.t, t_next - host.t)
                host.step(max(dt, 4.0 * math.ulp(host.t)))
                self._trace.append(self._sample())
                if host.get_int("phase") not in (FILLING, LEAKING) or host.t >= t_stop:
                    break
        elif host.get_int("phase") in (FILLING, LEAKING) and h > 40.0:
            for _ in range(40):
                host.step(h / 40.0)
                self._trace.append(self._sample())
        else:
            host.step(min(h, FINE_STEP))
            self._trace.append(self._sample())

    def _finish_trace(self, t_trigger: float) -> None:
        day = self.pending_traces.pop(0)
        trace = [s for s in self._trace if s["time"] >= t_trigger - 2 * DAY]
        for sample in trace:
            sample["time"] -= t_trigger
        self.result.traces[day] = trace
        self._trace = None

    def _sample(self) -> dict:
        out = self.host.get(TRACE_KEYS)
        out["phase"] = self.host.get_int("phase")  # the FMU's phase code (interface.PHASES)
        out["time"] = self.host.t
        return out
