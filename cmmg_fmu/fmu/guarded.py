"""The base of our slaves: no exception reaches pythonfmu, where any exception is fatal for
the instance. A refused call logs at error status, which the status shim
(fmu_build/shim/fmi2_status_shim.c) returns to the host as fmi2Error.

Every entry point pythonfmu calls is wrapped here (``__init_subclass__``), so that whatever a
subclass defines, a BaseException (SystemExit, KeyboardInterrupt, MemoryError) becomes a
logged error, not fmi2Fatal. Ctrl-C in a host that is plain Python (fmpy alone) raises
KeyboardInterrupt in the main thread wherever Python code runs, i.e. inside the slave: during
the calls that take long (``_HOLDS_SIGINT``) the slave only records SIGINT and hands it on when
the call has finished, through the shim (``INTERRUPT_CATEGORY``), which raises it again in the
host after pythonfmu has returned.
"""

from __future__ import annotations

import _signal  # signal.signal's C functions, without its enum conversions
import functools
import hashlib
import json
import signal
import threading
from collections.abc import Callable

from .pythonfmu_api import Fmi2Slave, Fmi2Status

#: The log category by which the slave asks the status shim to raise SIGINT in the host once
#: the call has returned (the shim's inner_logger looks for it).
INTERRUPT_CATEGORY = "cmmgInterrupt"

#: Entry points of pythonfmu's binary and what each returns when it fails.
_ENTRY_POINTS: dict[str, Callable] = {
    "setup_experiment": lambda *args: None,
    "enter_initialization_mode": lambda *args: None,
    "exit_initialization_mode": lambda *args: None,
    "do_step": lambda *args: True,
    "terminate": lambda *args: None,
    "get_real": lambda vrs: [0.0] * len(vrs),
    "get_integer": lambda vrs: [0] * len(vrs),
    "get_boolean": lambda vrs: [False] * len(vrs),
    "get_string": lambda vrs: [""] * len(vrs),
    "set_real": lambda *args: None,
    "set_integer": lambda *args: None,
    "set_boolean": lambda *args: None,
    "set_string": lambda *args: None,
    "_get_fmu_state": lambda: {"invalid": "the state could not be saved"},
    "_set_fmu_state": lambda state: None,
}

#: The calls that can take long enough for a Ctrl-C to land in them (a doStep may run for
#: days of model time; initialisation and restoring build a cycle); the short accessors only
#: catch it, since swapping the handler would cost more than they do.
_HOLDS_SIGINT = frozenset({"do_step", "exit_initialization_mode", "_set_fmu_state"})
_SIGINT = int(signal.SIGINT)


#: The first line of a serialized state, before the SHA-256 of the JSON that follows it.
STATE_HEADER = b"cmmg-state sha256="


def seal(body: bytes) -> bytes:
    """A serialized state: ``body`` (the state's JSON) under a line with its SHA-256, so that
    a state edited or damaged outside the FMU is refused, not restored with a changed digit
    (a one-digit edit of a volume is a valid state of another bladder)."""
    return STATE_HEADER + hashlib.sha256(body).hexdigest().encode("ascii") + b"\n" + body


def unseal(data: bytes) -> bytes:
    """The JSON of a serialized state whose checksum matches; ValueError saying why not."""
    header, newline, body = bytes(data).partition(b"\n")
    if not (header.startswith(STATE_HEADER) and newline):
        raise ValueError("it does not start with this FMU's checksum line")
    if header[len(STATE_HEADER) :] != hashlib.sha256(body).hexdigest().encode("ascii"):
        raise ValueError("its SHA-256 does not match its content (changed or damaged)")
    return body


def _entry_point(name: str, method: Callable) -> Callable:
    fallback = _ENTRY_POINTS[name]

    def guarded(self, *args):
        try:
            return method(self, *args)
        except BaseException as err:  # noqa: BLE001 - pythonfmu makes any exception fatal
            if isinstance(err, KeyboardInterrupt):
                self._hand_on_interrupt()
            self._error(f"{name} failed: {type(err).__name__}: {err}")
            return fallback(*args)

    if name in _HOLDS_SIGINT:

        def entry(self, *args):
            held = self._hold_sigint()
            try:
                return guarded(self, *args)
            finally:
                if held is not None:
                    self._release_sigint(held)

    else:
        entry = guarded
    functools.update_wrapper(entry, method)
    entry._guarded = True
    return entry


class GuardedSlave(Fmi2Slave):
    """pythonfmu's value accessors and state decoding, with a host's mistakes (an unknown
    value reference, a wrong type, bytes that are no state of ours) made errors."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        # pythonfmu's binary passes its logger; a slave made in-process has no shim behind it.
        self._behind_shim = "logger" in kwargs

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        for name in _ENTRY_POINTS:
            method = cls.__dict__.get(name)
            if method is not None and not getattr(method, "_guarded", False):
                setattr(cls, name, _entry_point(name, method))

    def _error(self, message: str) -> None:
        self.log(message, Fmi2Status.error)

    def _hold_sigint(self) -> tuple[object, list[int]] | None:
        """Record SIGINT instead of raising it until ``_release_sigint``; None where Python
        would raise nothing (another thread, SIG_IGN or SIG_DFL). The C module's functions
        are called: ``signal.signal`` converts to and from enums on every call, which cost
        a tenth of a G&R run held around every doStep."""
        if threading.current_thread() is not threading.main_thread():
            return None  # Python runs signal handlers in the main thread only
        previous = _signal.getsignal(_SIGINT)
        if not callable(previous):
            return None
        caught: list[int] = []
        _signal.signal(_SIGINT, lambda signum, frame: caught.append(signum))
        return previous, caught

    def _release_sigint(self, held: tuple[object, list[int]]) -> None:
        """The handler of before ``_hold_sigint`` back; a SIGINT recorded is handed on."""
        previous, caught = held
        _signal.signal(_SIGINT, previous)
        if caught:
            self._hand_on_interrupt()

    def _hand_on_interrupt(self) -> None:
        """Have SIGINT delivered to the host after this call: by the shim once pythonfmu has
        returned, or, in-process, right away (this call's work is done or refused)."""
        if self._behind_shim:
            self.log(
                "SIGINT during the call; raised again in the host after it",
                Fmi2Status.ok,
                INTERRUPT_CATEGORY,
            )
        else:
            signal.raise_signal(signal.SIGINT)

    def _guarded(self, method, vrs, *args):
        try:
            return method(vrs, *args)
        except (KeyError, TypeError, ValueError) as err:
            self._error(f"{method.__name__} refused for value references {list(vrs)}: {err}")
            return None

    def get_real(self, vrs):
        return self._guarded(super().get_real, vrs) or [0.0] * len(vrs)

    def get_integer(self, vrs):
        return self._guarded(super().get_integer, vrs) or [0] * len(vrs)

    def get_boolean(self, vrs):
        return self._guarded(super().get_boolean, vrs) or [False] * len(vrs)

    def get_string(self, vrs):
        return self._guarded(super().get_string, vrs) or [""] * len(vrs)

    def set_real(self, vrs, values):
        self._guarded(super().set_real, vrs, values)

    def set_integer(self, vrs, values):
        self._guarded(super().set_integer, vrs, values)

    def set_boolean(self, vrs, values):
        self._guarded(super().set_boolean, vrs, values)

    def set_string(self, vrs, values):
        self._guarded(super().set_string, vrs, values)

    @staticmethod
    def _fmu_state_to_bytes(state: dict) -> bytes:
        return seal(json.dumps(state).encode("utf-8"))

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> dict:
        """The decoded state, or ``{"invalid": why}`` for ``_set_fmu_state`` to refuse."""
        try:
            return json.loads(unseal(state).decode("utf-8"))
        except (UnicodeDecodeError, ValueError, RecursionError) as err:
            return {"invalid": f"not a serialized state of this FMU ({err})"}


for _name in ("get_real", "get_integer", "get_boolean", "get_string",
              "set_real", "set_integer", "set_boolean", "set_string"):  # fmt: skip
    setattr(GuardedSlave, _name, _entry_point(_name, GuardedSlave.__dict__[_name]))
