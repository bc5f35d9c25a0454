"""Dormand-Prince 5(4) with dense output and terminal events, on plain Python floats.

The method, step-size control, initial step, quartic dense output and event location of
``scipy.integrate.solve_ivp(method="RK45", dense_output=True, events=...)`` (Dormand & Prince
1980, J. Comput. Appl. Math. 6:19; dense output Shampine 1986, Math. Comp. 46:135; initial step
Hairer, Norsett & Wanner, Solving ODEs I, Sec. II.4), written for a handful of states. Why not
scipy itself: the cycle's ODE has two states, and solve_ivp's per-step numpy work (~50 us a
step, ~10 us a dense-output evaluation) was ~3/4 of a G&R run (docs/model.md, "The cycle's
integrator").
The results agree with scipy's within the tolerance, not to rounding: the error estimate is a
sum that cancels to ~1e-6 of its terms, so the order of summation (numpy's BLAS or ours) moves
step sizes at the 1e-6 level (tests/test_dopri.py). Only terminal events are supported, which
is all the cycle uses. The cycle's segments run on the same method in the segment kernel
(kernel.py), pinned to this solver bit for bit (tests/test_kernel.py); this one integrates
the G&R laws and any other Python right-hand side.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Sequence
from operator import mul

from .kernel_loader import KERNEL

_EPS = 2.220446049250313e-16  # float64 machine epsilon
SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0
_ERROR_EXPONENT = -1.0 / 5.0  # -1 / (error estimator order + 1)

# The Dormand-Prince tableau, one copy for this solver and the segment kernel.
_C, _A, _B, _E, _P_ROWS = KERNEL._C, KERNEL._A, KERNEL._B, KERNEL._E, KERNEL._P_ROWS
_P = tuple(zip(*_P_ROWS, strict=True))  # columns: coefficients of x, x^2, x^3, x^4
# Stage combinations are sum(map(mul, stages, coefficients)) (inlined: this is the hot path).

Vector = list[float]


def _rms(x: Sequence[float]) -> float:
    return math.sqrt(sum(v * v for v in x)) / len(x) ** 0.5


class _Interpolant:
    """The quartic dense output over one step [t_old, t_old + h]; ``K`` the stages, one list
    per component. Its coefficients are computed at the first evaluation: most steps of a
    segment are never evaluated."""

    __slots__ = ("t_old", "h", "y_old", "K", "Q")

    def __init__(self, t_old: float, h: float, y_old: Vector, K: list[Vector]):
        self.t_old, self.h, self.y_old, self.K, self.Q = t_old, h, y_old, K, None

    def __call__(self, t: float) -> Vector:
        if self.Q is None:
            self.Q = [tuple(sum(map(mul, k, p)) for p in _P) for k in self.K]
        x = (t - self.t_old) / self.h
        x2 = x * x
        x3 = x2 * x
        x4 = x3 * x
        h = self.h
        return [
            h * (q0 * x + q1 * x2 + q2 * x3 + q3 * x4) + y0
            for (q0, q1, q2, q3), y0 in zip(self.Q, self.y_old, strict=True)
        ]


class DenseSolution:
    """The piecewise dense output of a run; at a step boundary the earlier step is used."""

    def __init__(self, ts: list[float], interpolants: list[_Interpolant]):
        self.ts, self.interpolants = ts, interpolants

    def __call__(self, t: float) -> Vector:
        i = bisect.bisect_left(self.ts, t)
        return self.interpolants[min(max(i - 1, 0), len(self.interpolants) - 1)](t)


class Result:
    """``status`` 0 (reached t_bound), 1 (a terminal event) or -1 (failed, see ``message``);
    ``t_events`` one list of times per event; ``sol`` the dense output; ``y`` the end state."""

    def __init__(self, status, message, t_events, sol, y, nfev):
        self.status, self.message, self.t_events = status, message, t_events
        self.sol, self.y, self.nfev = sol, y, nfev


def _initial_step(fun, t0, y0, f0, t_bound, rtol, atol) -> float:
    interval = abs(t_bound - t0)
    if interval == 0.0:
        return 0.0
    scale = [atol + abs(y) * rtol for y in y0]
    d0 = _rms([y / s for y, s in zip(y0, scale, strict=True)])
    d1 = _rms([f / s for f, s in zip(f0, scale, strict=True)])
    h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
    h0 = min(h0, interval)
    if not (math.isfinite(h0) and h0 > 0.0):
        return interval  # a NaN or zero first guess: step() refuses what is not finite
    f1 = fun(t0 + h0, [y + h0 * f for y, f in zip(y0, f0, strict=True)])
    d2 = _rms([(a - b) / s for a, b, s in zip(f1, f0, scale, strict=True)]) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / 5.0)
    return min(100 * h0, h1, interval)


class _Stepper:
    """Forward-in-time RK45 steps with scipy's step-size control."""

    def __init__(self, fun, t0: float, y0: Vector, t_bound: float, rtol: float, atol: float):
        self.fun, self.t, self.y, self.t_bound = fun, t0, y0, t_bound
        self.rtol, self.atol = rtol, atol
        self.f = fun(t0, y0)
        self.h_abs = _initial_step(fun, t0, y0, self.f, t_bound, rtol, atol)
        self.nfev = 2
        self.K: list[Vector] = []

    def _try(self, h: float) -> tuple[Vector, Vector, float]:
        """One step of size h: the new state, its derivative and the error norm."""
        t, y, fun = self.t, self.y, self.fun
        K = [[f] for f in self.f]  # the stages, one list per component
        for c, a in zip(_C[1:], _A[1:], strict=True):
            f = fun(t + c * h, [yi + sum(map(mul, k, a)) * h for yi, k in zip(y, K, strict=True)])
            for k, fi in zip(K, f, strict=True):
                k.append(fi)
        y_new = [yi + h * sum(map(mul, k, _B)) for yi, k in zip(y, K, strict=True)]
        f_new = fun(t + h, y_new)
        for k, fi in zip(K, f_new, strict=True):
            k.append(fi)
        self.nfev += 6
        self.K = K
        error_norm = _rms(
            [
                sum(map(mul, k, _E)) * h / (self.atol + max(abs(a), abs(b)) * self.rtol)
                for k, a, b in zip(K, y, y_new, strict=True)
            ]
        )
        return y_new, f_new, error_norm

    def interpolant(self) -> _Interpolant:
        """The dense output over the last accepted step."""
        return _Interpolant(self.t_old, self.t - self.t_old, self.y_old, self.K)

    def step(self) -> str | None:
        """Advance one accepted step; returns an error message if the step became too small
        or a value stopped being finite (a NaN step size would otherwise loop for ever: every
        comparison with it is false)."""
        t = self.t
        if not (math.isfinite(t) and math.isfinite(self.h_abs) and all(map(math.isfinite, self.y))):
            return f"a value is not finite at t = {t!r} (state {self.y!r}, step {self.h_abs!r})"
        min_step = 10 * abs(math.nextafter(t, math.inf) - t)
        h_abs = max(self.h_abs, min_step)
        rejected = False
        while True:
            if not h_abs >= min_step:
                return "Required step size is less than spacing between numbers."
            t_new = min(t + h_abs, self.t_bound)
            h = t_new - t
            if not h > 0.0:
                return f"the step does not advance time at t = {t!r} (t + h == t)"
            h_abs = abs(h)
            y_new, f_new, error_norm = self._try(h)
            if not math.isfinite(error_norm):
                error_norm = math.inf  # rejected; the step shrinks by MIN_FACTOR
            if error_norm < 1:
                if error_norm == 0:
                    factor = MAX_FACTOR
                else:
                    factor = min(MAX_FACTOR, SAFETY * error_norm**_ERROR_EXPONENT)
                if rejected:
                    factor = min(1, factor)
                h_abs *= factor
                break
            h_abs *= max(MIN_FACTOR, SAFETY * error_norm**_ERROR_EXPONENT)
            rejected = True
        self.y_old = self.y
        self.t_old, self.t, self.y, self.h_abs, self.f = t, t_new, y_new, h_abs, f_new
        return None


def _root(event, sol: _Interpolant, t_old: float, t: float) -> float:
    """The zero of event(t, y(t)) within the step, to solve_ivp's tolerance (4 eps)."""
    return KERNEL.brentq(lambda s: event(s, sol(s)), t_old, t, xtol=4 * _EPS, rtol=4 * _EPS)


def solve(
    fun: Callable[[float, Vector], Sequence[float]],
    t_span: tuple[float, float],
    y0: Sequence[float],
    rtol: float,
    atol: float,
    events: Sequence[Callable] = (),
    dense_output: bool = True,
) -> Result:
    """Integrate dy/dt = fun(t, y) forward from t_span[0] until t_span[1] or the first zero of
    an event function (each with a ``direction`` attribute as in solve_ivp; all terminal).
    Without ``dense_output`` the result's ``sol`` is None."""
    t0, t_bound = map(float, t_span)
    if not t_bound > t0:
        raise ValueError(f"t_span = {t_span!r} must run forward (t1 > t0)")
    y0 = [float(y) for y in y0]
    if not (math.isfinite(t0) and math.isfinite(t_bound) and all(map(math.isfinite, y0))):
        return Result(-1, f"not finite: t_span {t_span!r}, y0 {y0!r}", [[] for _ in events],
                      None, y0, 0)  # fmt: skip
    stepper = _Stepper(fun, t0, y0, t_bound, rtol, atol)
    ts, interpolants = [t0], []
    g = [event(t0, y0) for event in events]
    t_events: list[list[float]] = [[] for _ in events]
    status, message, y_end = None, "The solver successfully reached the end.", y0
    while status is None:
        error = stepper.step()
        if error is not None:
            return Result(-1, error, t_events, None, stepper.y, stepper.nfev)
        t, y = stepper.t, stepper.y
        if t - t_bound >= 0:
            status = 0
        sol = stepper.interpolant() if dense_output or events else None
        if dense_output:
            interpolants.append(sol)
        g_new = [event(t, y) for event in events]
        roots = [
            (_root(event, sol, stepper.t_old, t), i)
            for i, (event, a, b) in enumerate(zip(events, g, g_new, strict=True))
            if (event.direction >= 0 and a <= 0 <= b) or (event.direction <= 0 and a >= 0 >= b)
        ]
        if roots:
            t_root, i = min(roots)
            t_events[i].append(t_root)
            status, message = 1, "A termination event occurred."
            t, y = t_root, sol(t_root)
        g = g_new
        if len(ts) > 1 and ts[-1] == t:  # an event at the step's start: drop the step
            if dense_output:
                interpolants.pop()
        else:
            ts.append(t)
        y_end = y
    dense = DenseSolution(ts, interpolants) if dense_output else None
    return Result(status or 0, message, t_events, dense, y_end, stepper.nfev)
