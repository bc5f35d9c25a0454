"""The cycle's ODE segment in one module that runs both as Python and compiled (decision 47).

One source, two paths: run as Python this module is the readable reference of a segment's
arithmetic; compiled by Cython in pure-Python mode (``fmu_build/kernel.py``, and ``pip
install .`` through setup.py) the same lines become C, and the micturition cycle calls it once
per segment instead of some 37 Python calls per right-hand side. ``kernel_loader`` picks the
compiled module where it loads and this file where it does not (or where ``CMMG_PURE_PYTHON=1``
says so). The two give the same numbers to the bit (tests/test_kernel.py): the build keeps
IEEE semantics (decision 48), and the arithmetic below is written in the order of the Python
it replaces.

It holds:

- ``brentq``, Brent's method (Brent 1973, Algorithms for Minimization without Derivatives,
  ch. 4): bisection guarding secant and inverse quadratic interpolation steps, with
  scipy.optimize.brentq's stopping rule and defaults, so the roots are scipy's (decision 49);
- Eq. 12's stimulus and Eq. 13's flow, written here once (constitutive.py and urethra.py
  take them from here);
- ``PressureLaw``, Eqs. 8-11 and 23-25 with a bladder's constants bound (the values of
  ``Bladder.pressure`` to the bit);
- ``Segment``, the ODE of one segment of the cycle: stretch, Eq. 12's stimulus, the phase's
  branch of Eq. 13 (decision 45) and the event functions, integrated by ``solve`` with the
  RK45 of physics/dopri.py (the same step control, arithmetic in the same order, events
  root-found on the step's quartic dense output to 4 eps).
"""

import bisect
import math

import cython
from cython.cimports.libc.math import fabs, isfinite, log, nextafter, sqrt

COMPILED = cython.compiled

_EPS = 2.220446049250313e-16  # float64 machine epsilon
_INF = cython.declare(cython.double, math.inf)
_FOUR_PI = cython.declare(cython.double, 4.0 * math.pi)  # membrane.radius_from_volume
_THIRD = cython.declare(cython.double, 1.0 / 3.0)


def _own_arrays(obj, **sizes) -> None:
    """Run as Python, a cclass's C array attributes are attributes of the class, shared by
    all its instances: give ``obj`` lists of its own (compiled, each instance has its
    arrays, and this is not called)."""
    for name, n in sizes.items():
        setattr(obj, name, [0.0] * n)


# ----------------------------------------------------------------------------- Brent


@cython.cclass
class RootFunction:
    """A scalar function f(x) for ``brent``; subclasses override ``value``."""

    @cython.ccall
    def value(self, x: cython.double) -> cython.double:
        raise NotImplementedError


@cython.cclass
class _Callable(RootFunction):
    fun: object

    def __init__(self, fun):
        self.fun = fun

    @cython.ccall
    def value(self, x: cython.double) -> cython.double:
        return self.fun(x)


@cython.cfunc
def _different_signs(a: cython.double, b: cython.double) -> cython.bint:
    return (a < 0.0) != (b < 0.0)


@cython.ccall
def brent(
    f: RootFunction,
    a: cython.double,
    b: cython.double,
    xtol: cython.double,
    rtol: cython.double,
    maxiter: cython.int,
) -> cython.double:
    """A zero of ``f`` in [a, b] (f(a), f(b) of opposite signs) to within xtol + rtol |x|.

    Brent's method: keep a bracket [x, x_far] with |f(x)| <= |f(x_far)|; try the secant (two
    points) or inverse quadratic interpolation (three), and take its step only if it is less
    than half the step before last and stays well inside the bracket, else bisect. The
    tolerance and the accepted-step test are those of scipy.optimize.brentq."""
    x_prev: cython.double = a
    x: cython.double = b
    f_prev: cython.double = f.value(x_prev)
    fx: cython.double = f.value(x)
    x_far: cython.double = 0.0
    f_far: cython.double = 0.0
    step_prev: cython.double = 0.0
    step: cython.double = 0.0
    i: cython.int
    if f_prev == 0.0:
        return x_prev
    if fx == 0.0:
        return x
    if not _different_signs(f_prev, fx):
        raise ValueError("f(a) and f(b) must have different signs")
    for i in range(maxiter):  # noqa: B007 (a C loop counter)
        if f_prev != 0.0 and fx != 0.0 and _different_signs(f_prev, fx):
            x_far, f_far = x_prev, f_prev  # the zero lies between x and x_prev
            step_prev = x - x_prev
            step = step_prev
        if fabs(f_far) < fabs(fx):  # x is the best point so far
            x_prev, x, x_far = x, x_far, x
            f_prev, fx, f_far = fx, f_far, fx
        tol: cython.double = (xtol + rtol * fabs(x)) / 2.0
        half: cython.double = (x_far - x) / 2.0
        if fx == 0.0 or fabs(half) < tol:
            return x
        if fabs(step_prev) > tol and fabs(fx) < fabs(f_prev):
            trial: cython.double = _INF  # an infinite step is refused: bisect
            if x_prev == x_far:  # two points: the secant
                trial = -fx * (x - x_prev) / (fx - f_prev)
            else:  # three points: inverse quadratic interpolation
                slope_prev: cython.double = (f_prev - fx) / (x_prev - x)
                slope_far: cython.double = (f_far - fx) / (x_far - x)
                # its denominator underflows to 0 with tiny values of f: C's x / 0 is
                # infinite (or NaN), a step that the test below refuses, so is ours
                denominator: cython.double = slope_far * slope_prev * (f_far - f_prev)
                if denominator != 0.0:
                    trial = -fx * (f_far * slope_far - f_prev * slope_prev) / denominator
            if 2.0 * fabs(trial) < min(fabs(step_prev), 3.0 * fabs(half) - tol):
                step_prev, step = step, trial
            else:
                step_prev, step = half, half
        else:
            step_prev, step = half, half
        x_prev, f_prev = x, fx
        if fabs(step) > tol:
            x += step
        else:
            x += tol if half > 0.0 else -tol
        fx = f.value(x)
    raise RuntimeError(f"Brent's method did not converge in {maxiter} iterations")


def brentq(
    f,
    a: float,
    b: float,
    xtol: float = 2e-12,
    rtol: float = 4 * _EPS,
    maxiter: int = 100,
) -> float:
    """A zero of the Python callable ``f`` in [a, b]: scipy.optimize.brentq's interface
    (its defaults, its ValueError without a sign change) on ``brent``."""
    if not xtol > 0.0:
        raise ValueError(f"xtol = {xtol!r} must be > 0")
    if not rtol >= 4 * _EPS:
        raise ValueError(f"rtol = {rtol!r} must be >= 4 eps ({4 * _EPS!r})")
    if maxiter < 0:
        raise ValueError(f"maxiter = {maxiter!r} must be >= 0")
    return brent(_Callable(f), float(a), float(b), xtol, rtol, maxiter)


# ----------------------------------------------------------------------------- Eqs. 12-13


@cython.ccall
def stimulus_ramp(t: cython.double, k_m1: cython.double) -> cython.double:
    """Rising branch of S(t), 1 - 1/(1 + (t/k_m1)^4), t in s since the trigger (Eq. 12)."""
    if t <= 0.0:
        return 0.0
    x: cython.double = (t / k_m1) ** 4
    return x / (1.0 + x)


@cython.ccall
def stimulus_decay(t_since_crit: cython.double, s_crit: cython.double,
                   k_m2: cython.double) -> cython.double:  # fmt: skip
    """Decaying branch of S(t), S(t_crit) / (1 + ((t - t_crit)/k_m2)^4) (Eq. 12)."""
    if t_since_crit <= 0.0:
        return s_crit
    return s_crit / (1.0 + (t_since_crit / k_m2) ** 4)


@cython.ccall
def open_urethra_flow(pressure: cython.double, P_c: cython.double,
                      alpha: cython.double) -> cython.double:  # fmt: skip
    """Eq. 13's flowing branch in m3/s, (P - P_c) / alpha, on both sides of P_c: the flow law
    of a segment that ends where the flow stops (docs/model.md, decision 45)."""
    return (pressure - P_c) / alpha


@cython.ccall
def linear_urethra_flow(pressure: cython.double, P_c: cython.double,
                        alpha: cython.double) -> cython.double:  # fmt: skip
    """Outflow in m3/s: (P - P_c) / alpha while P > P_c, else 0 (Eq. 13).

    ``pressure`` and ``P_c`` in Pa, ``alpha`` in Pa.s/m3.
    """
    if pressure <= P_c:
        return 0.0
    return open_urethra_flow(pressure, P_c, alpha)


# ----------------------------------------------------------------------------- pressure


@cython.final
@cython.cclass
class PressureLaw:
    """P(lam, S) in Pa (Eqs. 23 and 25) with a bladder's constants bound: ``Bladder.pressure``
    to the bit (tests/test_constitutive.py covers every branch). ``collagen`` is
    ``Bladder._collagen``: per layer (r, lambda_Rc^min, triangle pieces, m_c k_c)."""

    R_0: cython.double
    geometry0: cython.double
    k_nc: cython.double
    factor: cython.double
    folding: cython.bint
    m_smc: cython.double
    k_act: cython.double
    lam_Rm: cython.double
    lam_min: cython.double
    lam_max: cython.double
    n_layers: cython.int
    collagen: tuple
    r = cython.declare(cython.double[3])
    a = cython.declare(cython.double[3])
    scale = cython.declare(cython.double[3])
    first = cython.declare(cython.int[4])  # layer i's pieces are first[i] .. first[i + 1] - 1
    lo = cython.declare(cython.double[6])
    hi = cython.declare(cython.double[6])
    p = cython.declare(cython.double[6])
    q = cython.declare(cython.double[6])

    def __init__(self, R_0, geometry0, k_nc, factor, folding, collagen, m_smc, k_act,
                 lam_Rm, lam_min, lam_max):  # fmt: skip
        if not cython.compiled:
            _own_arrays(self, r=3, a=3, scale=3, first=4, lo=6, hi=6, p=6, q=6)
        self.R_0, self.geometry0, self.k_nc, self.factor = R_0, geometry0, k_nc, factor
        self.folding = folding
        self.m_smc, self.k_act = m_smc, k_act
        self.lam_Rm, self.lam_min, self.lam_max = lam_Rm, lam_min, lam_max
        if len(collagen) > 3:
            raise ValueError(f"{len(collagen)} collagen layers: the law holds at most 3")
        self.n_layers, self.collagen = len(collagen), tuple(collagen)
        n: cython.int = 0
        for i, (r, a, pieces, scale) in enumerate(collagen):
            self.r[i], self.a[i], self.scale[i] = r, a, scale
            self.first[i] = n
            for lo, hi, p, q in pieces:
                self.lo[n], self.hi[n], self.p[n], self.q[n] = lo, hi, p, q
                n += 1
        self.first[self.n_layers] = n

    def __call__(self, lam: float, S: float) -> float:
        return self.pressure(lam, S)

    def arguments(self) -> tuple:
        """The constructor's arguments (to build the same law on the other path)."""
        return (self.R_0, self.geometry0, self.k_nc, self.factor, self.folding, self.collagen,
                self.m_smc, self.k_act, self.lam_Rm, self.lam_min, self.lam_max)  # fmt: skip

    @cython.ccall
    def stretch(self, V: cython.double) -> cython.double:
        """Tissue stretch R / R_0 of a bladder of volume V m3 (membrane.radius_from_volume)."""
        return (3.0 * max(V, 0.0) / _FOUR_PI) ** _THIRD / self.R_0

    @cython.ccall
    def pressure(self, lam: cython.double, S: cython.double) -> cython.double:
        """Total pressure in Pa at tissue stretch lam and stimulus S (Eqs. 8-11, 23-25)."""
        if lam <= 0.0:
            return 0.0
        sigma: cython.double
        if self.folding and lam < 1.0:
            sigma = 0.0
        else:
            sigma = self.factor * self.k_nc * lam * lam * (1.0 - lam**-6)
        lam2: cython.double = lam * lam
        i: cython.int
        j: cython.int
        for i in range(self.n_layers):
            a: cython.double = self.a[i]
            if lam <= a:
                continue
            if self.first[i] == self.first[i + 1]:  # a == c == b: all fibres recruited at a
                lc: cython.double = lam / a
                sigma += self.r[i] * (self.scale[i] * lc * (lc - 1.0))
                continue
            total: cython.double = 0.0
            log_terms: cython.double = 0.0
            for j in range(self.first[i], self.first[i + 1]):
                lo: cython.double = self.lo[j]
                if lam <= lo:
                    break
                hi: cython.double = self.hi[j]
                top: cython.double = hi if lam > hi else lam
                p: cython.double = self.p[j]
                q: cython.double = self.q[j]
                log_terms += (q * lam2 - p * lam) * log(top / lo)
                total += -p * lam2 * (1.0 / top - 1.0 / lo) - q * lam * (top - lo)
            sigma += self.r[i] * (self.scale[i] * (total + log_terms))
        geometry: cython.double = self.geometry0 / lam**3
        passive: cython.double = geometry * sigma
        if S <= 0.0:
            return passive
        lam_m: cython.double = lam / self.lam_Rm
        if lam_m <= self.lam_min or lam_m >= self.lam_max:
            return passive + geometry * 0.0
        g: cython.double = (lam_m**4 + lam_m**2) * (lam_m - self.lam_min) * (self.lam_max - lam_m)
        return passive + geometry * (S * self.m_smc * self.k_act * g)

    @cython.ccall
    def active_pressure(self, lam: cython.double, S: cython.double) -> cython.double:
        """p_act in Pa (Eq. 25): ``Bladder.active_pressure`` to the bit."""
        if S <= 0.0 or lam <= 0.0:
            return 0.0
        lam_m: cython.double = lam / self.lam_Rm
        g: cython.double = 0.0
        if not (lam_m <= self.lam_min or lam_m >= self.lam_max):
            g = (lam_m**4 + lam_m**2) * (lam_m - self.lam_min) * (self.lam_max - lam_m)
        return self.geometry0 / lam**3 * (S * self.m_smc * self.k_act * g)


# ----------------------------------------------------------------------------- segment

# The flow law of a segment (decision 45) and its stimulus (Eq. 12 or the external input).
NO_FLOW, OPEN_FLOW, LINEAR_FLOW = 0, 1, 2
NO_STIMULUS, EQ12_STIMULUS, EXTERNAL_STIMULUS = 0, 1, 2
# the same as C constants for the compiled code (a module global is a Python object there)
_NO_FLOW = cython.declare(cython.int, NO_FLOW)
_OPEN_FLOW = cython.declare(cython.int, OPEN_FLOW)
_NO_STIMULUS = cython.declare(cython.int, NO_STIMULUS)
_EQ12_STIMULUS = cython.declare(cython.int, EQ12_STIMULUS)
_EXTERNAL_STIMULUS = cython.declare(cython.int, EXTERNAL_STIMULUS)
# Event functions: the name the cycle gives each (micturition.Micturition._events) and the
# direction of its zero crossing (+1 rising, -1 falling), as solve_ivp's ``direction``.
FLOW_START, FLOW_STOP, PEAK, Q_CRIT, STALLED, LEAK_SETTLED = range(6)
DIRECTIONS = (1, -1, -1, -1, 1, -1)
_FLOW_START = cython.declare(cython.int, FLOW_START)
_FLOW_STOP = cython.declare(cython.int, FLOW_STOP)
_PEAK = cython.declare(cython.int, PEAK)
_Q_CRIT = cython.declare(cython.int, Q_CRIT)
_STALLED = cython.declare(cython.int, STALLED)
S_FULL = 0.999  # micturition.S_FULL: the stall test of a fully activated void
_S_FULL = cython.declare(cython.double, S_FULL)

# The Dormand-Prince 5(4) tableau (Dormand & Prince 1980; dense output Shampine 1986),
# which dopri.py's generic solver takes from here.
_C = (0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0)
_A = (
    (),
    (1 / 5,),
    (3 / 40, 9 / 40),
    (44 / 45, -56 / 15, 32 / 9),
    (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
    (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
)
_B = (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84)
_E = (-71 / 57600, 0.0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40)
_P_ROWS = (
    (1.0, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432),
    (0.0, 0.0, 0.0, 0.0),
    (
        0.0,
        131558114200 / 32700410799,
        -68118460800 / 10900136933,
        87487479700 / 32700410799,
    ),
    (0.0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072),
    (
        0.0,
        127303824393 / 49829197408,
        -318862633887 / 49829197408,
        701980252875 / 199316789632,
    ),
    (0.0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844),
    (0.0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423),
)
_SAFETY = cython.declare(cython.double, 0.9)
_MIN_FACTOR = cython.declare(cython.double, 0.2)
_MAX_FACTOR = cython.declare(cython.double, 10.0)
_ERROR_EXPONENT = cython.declare(cython.double, -1.0 / 5.0)
_SQRT_N = cython.declare(cython.double, 2.0**0.5)  # dopri._rms: len(x) ** 0.5, two states
_TOL = cython.declare(cython.double, 4 * _EPS)  # solve_ivp's event tolerance


@cython.final
@cython.cclass
class _Tableau:
    """The tableau as C arrays: a[6][5] (stage i's row), b, e, c, p[7][4] (dense output)."""

    a = cython.declare(cython.double[30])
    b = cython.declare(cython.double[6])
    e = cython.declare(cython.double[7])
    c = cython.declare(cython.double[6])
    p = cython.declare(cython.double[28])

    def __init__(self):
        if not cython.compiled:
            _own_arrays(self, a=30, b=6, e=7, c=6, p=28)
        for i in range(6):
            self.c[i], self.b[i] = _C[i], _B[i]
            for j in range(len(_A[i])):
                self.a[5 * i + j] = _A[i][j]
        for i in range(7):
            self.e[i] = _E[i]
            for j in range(4):
                self.p[4 * i + j] = _P_ROWS[i][j]


_TAB = cython.declare(_Tableau, _Tableau())


@cython.cfunc
def _rms2(u: cython.double, v: cython.double) -> cython.double:
    """dopri._rms of two numbers: sqrt(u^2 + v^2) / sqrt(2), summed as sum() does."""
    return sqrt(0.0 + u * u + v * v) / _SQRT_N


@cython.final
@cython.cclass
class Segment:
    """One segment of the cycle: y = (V, outflow since the origin) / V_0 against local time.

    ``flow``: NO_FLOW (contraction), OPEN_FLOW (voiding) or LINEAR_FLOW (Eq. 13 with its kink);
    ``stimulus``: NO_STIMULUS, EQ12_STIMULUS (ramp, then decay from tau_crit) or
    EXTERNAL_STIMULUS (S_ext); ``events``: the event kinds ending the segment, in order."""

    law: PressureLaw
    scale: cython.double
    q_in: cython.double
    P_c: cython.double
    alpha: cython.double
    flow = cython.declare(cython.int, visibility="readonly")
    stimulus_kind: cython.int
    k_m1: cython.double
    k_m2: cython.double
    tau_crit: cython.double
    S_crit: cython.double
    S_ext: cython.double
    q_crit: cython.double
    target: cython.double
    n_events: cython.int
    events = cython.declare(cython.int[6])
    directions = cython.declare(cython.int[6])  # of the events' zero crossings
    # the last pressure evaluated: events are evaluated where the step's last stage was
    last_tau: cython.double
    last_V: cython.double
    last_P: cython.double

    def __init__(self, law, scale, q_in, P_c, alpha, flow, stimulus, k_m1, k_m2, tau_crit,
                 S_crit, S_ext, events=(), q_crit=0.0, target=0.0):  # fmt: skip
        if not cython.compiled:
            _own_arrays(self, events=6, directions=6)
        self.law, self.scale, self.q_in, self.P_c, self.alpha = law, scale, q_in, P_c, alpha
        self.flow, self.stimulus_kind = flow, stimulus
        self.k_m1, self.k_m2, self.tau_crit, self.S_crit = k_m1, k_m2, tau_crit, S_crit
        self.S_ext, self.q_crit, self.target = S_ext, q_crit, target
        self.n_events = len(events)
        for i, kind in enumerate(events):
            self.events[i], self.directions[i] = kind, DIRECTIONS[kind]
        self.last_tau, self.last_V, self.last_P = math.nan, math.nan, 0.0

    @cython.ccall
    def stimulus(self, tau: cython.double) -> cython.double:
        """S at local time tau (Eq. 12: the ramp, then the decay from tau_crit)."""
        if self.stimulus_kind == _NO_STIMULUS:
            return 0.0
        if self.stimulus_kind == _EXTERNAL_STIMULUS:
            return self.S_ext
        if tau >= self.tau_crit:  # False while tau_crit is nan
            return stimulus_decay(tau - self.tau_crit, self.S_crit, self.k_m2)
        return stimulus_ramp(tau, self.k_m1)

    @cython.ccall
    def stimulus_rate(self, tau: cython.double) -> cython.double:
        """dS/dt in 1/s at local time tau (Eq. 12 differentiated; 0 for a fixed S)."""
        if self.stimulus_kind != _EQ12_STIMULUS:
            return 0.0
        if tau >= self.tau_crit:
            x: cython.double = tau - self.tau_crit
            if x <= 0.0:
                return 0.0
            y: cython.double = (x / self.k_m2) ** 4
            return -self.S_crit * (4.0 * y / x) / (1.0 + y) ** 2
        if tau <= 0.0:
            return 0.0
        r: cython.double = (tau / self.k_m1) ** 4
        return (4.0 * r / tau) / (1.0 + r) ** 2

    @cython.ccall
    def pressure(self, tau: cython.double, V: cython.double) -> cython.double:
        """P in Pa at local time tau and volume V m3 (the last value remembered)."""
        if tau == self.last_tau and V == self.last_V:
            return self.last_P
        P: cython.double = self.law.pressure(self.law.stretch(V), self.stimulus(tau))
        self.last_tau, self.last_V, self.last_P = tau, V, P
        return P

    @cython.ccall
    def linear_flow(self, P: cython.double) -> cython.double:
        """Eq. 13 with its kink at the segment's P_c and alpha."""
        return linear_urethra_flow(P, self.P_c, self.alpha)

    @cython.ccall
    def pressure_rate(self, tau: cython.double, V: cython.double) -> cython.double:
        """dP/dt in Pa/s along the trajectory at (tau, V); its zero during flow is the peak."""
        law: PressureLaw = self.law
        lam: cython.double = law.stretch(V)
        S: cython.double = self.stimulus(tau)
        h: cython.double = 1e-6 * lam
        dP_dlam: cython.double = (law.pressure(lam + h, S) - law.pressure(lam - h, S)) / (2.0 * h)
        dV_dt: cython.double = self.q_in - self.linear_flow(law.pressure(lam, S))
        dS_dt: cython.double = self.stimulus_rate(tau)
        return dP_dlam * lam / (3.0 * V) * dV_dt + law.active_pressure(lam, 1.0) * dS_dt

    @cython.ccall
    def stall(self, tau: cython.double, P: cython.double) -> cython.double:
        """Positive once a void is fully activated and still passes less than its inflow
        (micturition.Micturition._stall)."""
        return min(self.stimulus(tau) - _S_FULL, (self.q_in - self.linear_flow(P)) / self.q_in)

    @cython.ccall
    def event(self, i: cython.int, tau: cython.double, y0: cython.double) -> cython.double:
        """The value of the segment's event function number i at (tau, y[0] = y0)."""
        kind: cython.int = self.events[i]
        V: cython.double = y0 * self.scale
        if kind == _FLOW_START or kind == _FLOW_STOP:
            return self.pressure(tau, V) - self.P_c
        if kind == _PEAK:
            return self.pressure_rate(tau, V)
        if kind == _Q_CRIT:
            return self.linear_flow(self.pressure(tau, V) - self.P_c + self.P_c) - self.q_crit
        if kind == _STALLED:
            return self.stall(tau, self.pressure(tau, V))
        return self.law.pressure(self.law.stretch(V), 0.0) - self.target  # LEAK_SETTLED

    @cython.cfunc
    def outflow(self, tau: cython.double, y0: cython.double) -> cython.double:
        """Q in m3/s of the segment's branch of Eq. 13 at (tau, y[0] = y0)."""
        if self.flow == _NO_FLOW:
            return 0.0
        P: cython.double = self.pressure(tau, y0 * self.scale)
        if self.flow == _OPEN_FLOW:
            return open_urethra_flow(P, self.P_c, self.alpha)
        return self.linear_flow(P)

    def arguments(self) -> tuple:
        """The constructor's arguments, the law's as its ``arguments()`` (to build the same
        segment on the other path)."""
        return (self.law.arguments(), self.scale, self.q_in, self.P_c, self.alpha, self.flow,
                self.stimulus_kind, self.k_m1, self.k_m2, self.tau_crit, self.S_crit, self.S_ext,
                self.event_kinds(), self.q_crit, self.target)  # fmt: skip

    def event_kinds(self) -> tuple:
        """The kinds of the segment's events, in order (FLOW_START, ...)."""
        return tuple([self.events[i] for i in range(self.n_events)])

    def event_functions(self) -> list:
        """The events as dopri.solve's (and solve_ivp's) callables f(tau, y), terminal, each
        with its ``direction``."""
        functions = []
        for i, kind in enumerate(self.event_kinds()):

            def fun(tau, y, i=i):
                return self.event(i, tau, y[0])

            fun.terminal, fun.direction = True, DIRECTIONS[kind]
            functions.append(fun)
        return functions

    def rhs(self, tau: float, y) -> list:
        """dy/dt as a list (what dopri.solve calls): Micturition's right-hand side."""
        if self.flow == _NO_FLOW:
            return [self.q_in / self.scale, 0.0]
        Q = self.outflow(tau, y[0])
        return [(self.q_in - Q) / self.scale, Q / self.scale]


@cython.final
@cython.cclass
class DenseOutput:
    """The piecewise quartic dense output of a segment; at a step boundary the earlier step
    is used (dopri.DenseSolution). ``data`` holds per step t_old, h, y_old[2], Q[2][4]."""

    ts: list
    data: list

    def __init__(self, ts, data):
        self.ts, self.data = ts, data

    def __call__(self, t: float) -> tuple:
        n: cython.Py_ssize_t = len(self.ts) - 1  # steps
        i: cython.Py_ssize_t = bisect.bisect_left(self.ts, t)
        i = min(max(i - 1, 0), n - 1)
        return (self.component(i, 0, t), self.component(i, 1, t))

    @cython.ccall
    def component(self, i: cython.Py_ssize_t, c: cython.int, t: cython.double) -> cython.double:
        """Component c of step i's quartic at t (dopri._Interpolant)."""
        d: list = self.data
        k: cython.Py_ssize_t = 12 * i
        t_old: cython.double = d[k]
        h: cython.double = d[k + 1]
        x: cython.double = (t - t_old) / h
        x2: cython.double = x * x
        x3: cython.double = x2 * x
        x4: cython.double = x3 * x
        m: cython.Py_ssize_t = k + 4 + 4 * c
        q0: cython.double = d[m]
        q1: cython.double = d[m + 1]
        q2: cython.double = d[m + 2]
        q3: cython.double = d[m + 3]
        y0: cython.double = d[k + 2 + c]
        return h * (q0 * x + q1 * x2 + q2 * x3 + q3 * x4) + y0


@cython.final
@cython.cclass
class Solution:
    """``status`` 0 (reached the bound), 1 (event number ``event`` at ``t_event``) or -1
    (failed, see ``message``); ``sol`` the dense output (None on failure), ``y`` the end
    state; ``nfev`` right-hand sides, ``attempts`` and ``rejected`` RK45 step attempts."""

    status = cython.declare(cython.int, visibility="readonly")
    message = cython.declare(str, visibility="readonly")
    event = cython.declare(cython.int, visibility="readonly")
    t_event = cython.declare(cython.double, visibility="readonly")
    sol = cython.declare(object, visibility="readonly")
    y = cython.declare(tuple, visibility="readonly")
    nfev = cython.declare(cython.int, visibility="readonly")
    attempts = cython.declare(cython.int, visibility="readonly")
    rejected = cython.declare(cython.int, visibility="readonly")

    def __init__(self, status, message, event, t_event, sol, y, nfev, attempts, rejected):
        self.status, self.message, self.event, self.t_event = status, message, event, t_event
        self.sol, self.y, self.nfev = sol, y, nfev
        self.attempts, self.rejected = attempts, rejected


@cython.final
@cython.cclass
class _Stepper:
    """RK45 of dopri._Stepper on the two states of a Segment, in C arrays."""

    seg: Segment
    t: cython.double
    t_old: cython.double
    t_bound: cython.double
    h_abs: cython.double
    rtol: cython.double
    atol: cython.double
    nfev: cython.int
    attempts: cython.int
    rejected: cython.int
    y = cython.declare(cython.double[2])
    y_old = cython.declare(cython.double[2])
    f = cython.declare(cython.double[2])
    y_new = cython.declare(cython.double[2])
    f_new = cython.declare(cython.double[2])
    K = cython.declare(cython.double[14])  # K[7 * component + stage]

    def __init__(self, seg, t0, y0, y1, t_bound, rtol, atol):
        if not cython.compiled:
            _own_arrays(self, y=2, y_old=2, f=2, y_new=2, f_new=2, K=14)
        self.seg, self.t, self.t_bound, self.rtol, self.atol = seg, t0, t_bound, rtol, atol
        self.y[0], self.y[1] = y0, y1
        self.nfev, self.attempts, self.rejected = 2, 0, 0
        self.t_old = t0
        self.fun(t0, y0, y1)
        self.f[0], self.f[1] = self.f_new[0], self.f_new[1]
        self.h_abs = self.initial_step()

    @cython.cfunc
    def fun(self, t: cython.double, y0: cython.double, y1: cython.double) -> cython.void:
        """The segment's right-hand side at (t, y) into f_new (Segment.rhs)."""
        seg: Segment = self.seg
        if seg.flow == _NO_FLOW:
            self.f_new[0], self.f_new[1] = seg.q_in / seg.scale, 0.0
            return
        Q: cython.double = seg.outflow(t, y0)
        self.f_new[0], self.f_new[1] = (seg.q_in - Q) / seg.scale, Q / seg.scale

    @cython.cfunc
    def initial_step(self) -> cython.double:
        """dopri._initial_step."""
        t0: cython.double = self.t
        interval: cython.double = fabs(self.t_bound - t0)
        if interval == 0.0:
            return 0.0
        s0: cython.double = self.atol + fabs(self.y[0]) * self.rtol
        s1: cython.double = self.atol + fabs(self.y[1]) * self.rtol
        d0: cython.double = _rms2(self.y[0] / s0, self.y[1] / s1)
        d1: cython.double = _rms2(self.f[0] / s0, self.f[1] / s1)
        h0: cython.double
        if d0 < 1e-5 or d1 < 1e-5:
            h0 = 1e-6
        else:
            h0 = 0.01 * d0 / d1
        h0 = min(h0, interval)
        if not (isfinite(h0) and h0 > 0.0):
            return interval
        self.fun(t0 + h0, self.y[0] + h0 * self.f[0], self.y[1] + h0 * self.f[1])
        d2: cython.double = (
            _rms2((self.f_new[0] - self.f[0]) / s0, (self.f_new[1] - self.f[1]) / s1) / h0
        )
        h1: cython.double
        if d1 <= 1e-15 and d2 <= 1e-15:
            h1 = max(1e-6, h0 * 1e-3)
        else:
            h1 = (0.01 / max(d1, d2)) ** (1.0 / 5.0)
        return min(min(100 * h0, h1), interval)

    @cython.cfunc
    def attempt(self, h: cython.double) -> cython.double:
        """One step of size h into y_new, f_new and K; returns the error norm
        (dopri._Stepper._try)."""
        tab: _Tableau = _TAB
        t: cython.double = self.t
        i: cython.int
        j: cython.int
        self.K[0], self.K[7] = self.f[0], self.f[1]
        for i in range(1, 6):
            s0: cython.double = 0.0
            s1: cython.double = 0.0
            for j in range(i):
                s0 += self.K[j] * tab.a[5 * i + j]
                s1 += self.K[7 + j] * tab.a[5 * i + j]
            self.fun(t + tab.c[i] * h, self.y[0] + s0 * h, self.y[1] + s1 * h)
            self.K[i], self.K[7 + i] = self.f_new[0], self.f_new[1]
        b0: cython.double = 0.0
        b1: cython.double = 0.0
        for j in range(6):
            b0 += self.K[j] * tab.b[j]
            b1 += self.K[7 + j] * tab.b[j]
        self.y_new[0], self.y_new[1] = self.y[0] + h * b0, self.y[1] + h * b1
        self.fun(t + h, self.y_new[0], self.y_new[1])
        self.K[6], self.K[13] = self.f_new[0], self.f_new[1]
        self.nfev += 6
        self.attempts += 1
        e0: cython.double = 0.0
        e1: cython.double = 0.0
        for j in range(7):
            e0 += self.K[j] * tab.e[j]
            e1 += self.K[7 + j] * tab.e[j]
        w0: cython.double = self.atol + max(fabs(self.y[0]), fabs(self.y_new[0])) * self.rtol
        w1: cython.double = self.atol + max(fabs(self.y[1]), fabs(self.y_new[1])) * self.rtol
        error_norm: cython.double = _rms2(e0 * h / w0, e1 * h / w1)
        if not error_norm < 1.0:
            self.rejected += 1
        return error_norm

    @cython.cfunc
    def step(self) -> str:
        """Advance one accepted step (dopri._Stepper.step); an error message or None."""
        t: cython.double = self.t
        if not (isfinite(t) and isfinite(self.h_abs) and isfinite(self.y[0])
                and isfinite(self.y[1])):  # fmt: skip
            state = [self.y[0], self.y[1]]
            return f"a value is not finite at t = {t!r} (state {state!r}, step {self.h_abs!r})"
        min_step: cython.double = 10 * fabs(nextafter(t, _INF) - t)
        h_abs: cython.double = max(self.h_abs, min_step)
        rejected: cython.bint = False
        t_new: cython.double
        factor: cython.double
        while True:
            if not h_abs >= min_step:
                return "Required step size is less than spacing between numbers."
            t_new = min(t + h_abs, self.t_bound)
            h: cython.double = t_new - t
            if not h > 0.0:
                return f"the step does not advance time at t = {t!r} (t + h == t)"
            h_abs = fabs(h)
            error_norm: cython.double = self.attempt(h)
            if not isfinite(error_norm):
                error_norm = _INF
            if error_norm < 1:
                if error_norm == 0:
                    factor = _MAX_FACTOR
                else:
                    factor = min(_MAX_FACTOR, _SAFETY * error_norm**_ERROR_EXPONENT)
                if rejected:
                    factor = min(1.0, factor)
                h_abs *= factor
                break
            h_abs *= max(_MIN_FACTOR, _SAFETY * error_norm**_ERROR_EXPONENT)
            rejected = True
        self.y_old[0], self.y_old[1] = self.y[0], self.y[1]
        self.t_old, self.t, self.h_abs = t, t_new, h_abs
        self.y[0], self.y[1] = self.y_new[0], self.y_new[1]
        self.f[0], self.f[1] = self.f_new[0], self.f_new[1]
        return None

    @cython.cfunc
    def append_step(self, data: list) -> cython.void:
        """The last step's t_old, h, y_old and quartic coefficients Q[2][4] onto data."""
        tab: _Tableau = _TAB
        c: cython.int
        m: cython.int
        j: cython.int
        data.append(self.t_old)
        data.append(self.t - self.t_old)
        data.append(self.y_old[0])
        data.append(self.y_old[1])
        for c in range(2):
            for m in range(4):
                s: cython.double = 0.0
                for j in range(7):
                    s += self.K[7 * c + j] * tab.p[4 * j + m]
                data.append(s)


@cython.cclass
class _EventOnStep(RootFunction):
    """Event function i of a segment along the last step's dense output."""

    seg: Segment
    dense: DenseOutput
    step: cython.Py_ssize_t
    i: cython.int

    def __init__(self, seg, dense, step, i):
        self.seg, self.dense, self.step, self.i = seg, dense, step, i

    @cython.ccall
    def value(self, x: cython.double) -> cython.double:
        return self.seg.event(self.i, x, self.dense.component(self.step, 0, x))


@cython.ccall
def solve(
    seg: Segment,
    t0: cython.double,
    t_bound: cython.double,
    y0: cython.double,
    y1: cython.double,
    rtol: cython.double,
    atol: cython.double,
) -> Solution:
    """Integrate the segment from (t0, y) to t_bound or its first event (dopri.solve with
    dense output and the segment's terminal events)."""
    if not t_bound > t0:
        raise ValueError(f"t_span = {(t0, t_bound)!r} must run forward (t1 > t0)")
    if not (isfinite(t0) and isfinite(t_bound) and isfinite(y0) and isfinite(y1)):
        message = f"not finite: t_span {(t0, t_bound)!r}, y0 {[y0, y1]!r}"
        return Solution(-1, message, -1, math.nan, None, (y0, y1), 0, 0, 0)
    st: _Stepper = _Stepper(seg, t0, y0, y1, t_bound, rtol, atol)
    ts: list = [t0]
    data: list = []
    dense: DenseOutput = DenseOutput(ts, data)
    n: cython.int = seg.n_events
    g = cython.declare(cython.double[6])  # the events' values at the last step's start
    g_new = cython.declare(cython.double[6])  # and end
    if not cython.compiled:
        g = [0.0] * 6
        g_new = [0.0] * 6
    i: cython.int
    for i in range(n):
        g[i] = seg.event(i, t0, y0)
    status: cython.int = -2  # running
    message = "The solver successfully reached the end."
    hit: cython.int = -1
    t_hit: cython.double = math.nan
    e0: cython.double = y0
    e1: cython.double = y1
    while status == -2:
        error = st.step()
        if error is not None:
            y_fail = (st.y[0], st.y[1])
            return Solution(-1, error, -1, math.nan, None, y_fail, st.nfev, st.attempts,
                            st.rejected)  # fmt: skip
        t: cython.double = st.t
        if t - t_bound >= 0:
            status = 0
        st.append_step(data)
        last: cython.Py_ssize_t = len(ts) - 1
        t_root: cython.double = _INF
        root: cython.int = -1
        for i in range(n):
            g_new[i] = seg.event(i, t, st.y[0])
            d: cython.int = seg.directions[i]
            a: cython.double = g[i]
            b: cython.double = g_new[i]
            if (d >= 0 and a <= 0 <= b) or (d <= 0 and a >= 0 >= b):
                fi = _EventOnStep(seg, dense, last, i)
                tr: cython.double = brent(fi, st.t_old, t, _TOL, _TOL, 100)
                if root < 0 or tr < t_root:
                    t_root, root = tr, i
        e0, e1 = st.y[0], st.y[1]
        if root >= 0:
            hit, t_hit = root, t_root
            status, message = 1, "A termination event occurred."
            t = t_root
            e0, e1 = dense.component(last, 0, t), dense.component(last, 1, t)
        for i in range(n):
            g[i] = g_new[i]
        if len(ts) > 1 and ts[len(ts) - 1] == t:  # an event at the step's start: drop it
            del data[len(data) - 12 :]
        else:
            ts.append(t)
    return Solution(status, message, hit, t_hit, dense, (e0, e1), st.nfev, st.attempts,
                    st.rejected)  # fmt: skip
