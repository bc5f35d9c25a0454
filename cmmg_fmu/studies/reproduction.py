"""The reproduction report: every quantity Cheng et al. (2022) state, one row each, beside the
model's value from the shipped scenarios (``cmmg reproduce --out DIR``, docs/reproduction.md).

Each row is a ``Spec`` record in ``SPECS`` (the table of rows, evaluated by ``evaluate``): where
the paper states it, what kind of row it is, the paper's words or number, our band with its
time point (fixed before the runs, never moved to fit them) and the measure that reads the
model's value from the runs. Kinds (decision 65): *prediction* (could fail: the headline counts
these only), *fitted* (a calibration target, with the parameter fitted to it: a check of the
fit), *input* (the paper's number is a model input) and *structural* (true for any
parameters). Table 2-4's printed +- is read as SEM (decision 63): the band is the printed +-,
and where mean +- SD gives another verdict the report says so.

All runs are the shipped scenario files with no traces (``trace_days = []``, which does not
change the rows), through the FMU.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

from .. import parameters, scenario
from ..gr import master
from ..parameters import bladder_from_values
from ..physics.membrane import LAYER_NAMES, volumetric_growth
from ..results.report import flow_falls, restored_day, void_at
from . import flatness, paper_data

MAIN = ("boo_gf1", "boo_gf2", "boo_gf3")
VARIANTS = (
    "boo_gf1_table6_alpha",
    "boo_gf2_table6_alpha",
    "boo_gf3_table6_alpha",
    "boo_gf1_per_month",
    "boo_gf2_per_month",
    "boo_gf3_per_month",
)
KINDS = ("prediction", "fitted", "input", "structural")
LAMBDA_M_H = 1.5  # Table 6, the SMC stretch at which voiding is triggered
STRETCH_RESTORED = 0.01  # |lambda_m - lambda_m,h| at which we call the SMC stretch restored
SQRT_N2 = math.sqrt(paper_data.TABLE2_N)  # SD / SEM of Table 2 (decision 63)
SQRT_N4 = math.sqrt(paper_data.SAMPLES_N)  # SD / SEM of Tables 3-4


@dataclass(frozen=True)
class Measured:
    """The model's side of a row: a number, or a description with its verdict."""

    value: float = math.nan
    text: str = ""  # the model column (default: the value with the row's unit)
    ok: bool | None = None  # the verdict of a row without a numeric band


@dataclass(frozen=True)
class Runs:
    """The rows of every run and the scenario a row reads."""

    runs: dict[str, list[dict]]
    name: str

    @property
    def rows(self) -> list[dict]:
        return self.runs[self.name]

    def sham(self) -> dict:
        return [r for r in self.rows if r["phase"] == "void" and r["tau_days"] <= 0.0][-1]

    def at(self, day: float) -> dict:
        return void_at(self.rows, day, since=0.0)

    def after(self, phase: str) -> list[dict]:
        return [r for r in self.rows if r["phase"] == phase and r["tau_days"] > 0.0]

    def last(self, name: str | None = None) -> dict:
        """The last void of a run: the homeostasis a statement without a time point means."""
        rows = self.runs[name or self.name]
        return [r for r in rows if r["phase"] == "void"][-1]


@dataclass(frozen=True)
class Spec:
    """One stated quantity, as data: the report's row before the runs."""

    where: str  # where the paper states it (table, figure, section)
    statement: str
    kind: str  # one of KINDS
    paper: str  # the paper's words or number
    band: str  # our band, with its time point
    measure: Callable[[Runs], Measured | float]
    lo: float = math.nan  # numeric band (NaN: the measure gives the verdict)
    hi: float = math.nan
    unit: str = ""
    reference: float = math.nan  # the paper's value the figure normalises by
    fitted: str = ""  # kind fitted: the parameter fitted to it
    sd: tuple[float, float] | None = None  # mean +- SD where the printed +- is a SEM
    scenario: str = "boo_gf1"

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"row {self.statement!r}: kind {self.kind!r} is not one of {KINDS}")
        if self.kind == "fitted" and not self.fitted:
            raise ValueError(f"row {self.statement!r}: a fitted row names its parameter")


@dataclass
class Row:
    """One row of the report: the spec with the model's value and the verdicts."""

    where: str
    statement: str
    kind: str
    paper: str
    band: str
    model: str
    inside: bool | None
    scenario: str
    inside_sd: bool | None = None  # the verdict with mean +- SD (only where it applies)
    sd_band: str = ""
    value: float = math.nan  # the model value, for the figure (NaN: qualitative)
    lo: float = math.nan
    hi: float = math.nan
    reference: float = math.nan
    fitted: str = field(default="")


def _fmt(x: float) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "n/a"
    if math.isinf(x):
        return "never"
    return f"{x:.3g}" if abs(x) < 1000 else f"{x:.0f}"


def _range(lo: float, hi: float, unit: str) -> str:
    return f"{_fmt(lo)} to {_fmt(hi)} {unit}".strip()


def _miss(spec: Spec, value: float, inside: bool | None) -> str:
    """How far a numeric row misses its band: relative to the nearer edge."""
    if inside is not False or math.isnan(spec.lo) or math.isinf(value):
        return ""
    edge = spec.hi if value > spec.hi else spec.lo
    if edge == 0.0:
        return ""
    pct = 100.0 * (value / edge - 1.0)
    return f" ({pct:+.1f} % from the band)" if abs(pct) < 10.0 else f" ({pct:+.0f} % from the band)"


def evaluate(spec: Spec, runs: dict[str, list[dict]]) -> Row:
    """The row of one spec from the runs."""
    got = spec.measure(Runs(runs, spec.scenario.split(",")[0].split(" ")[0]))
    m = got if isinstance(got, Measured) else Measured(value=float(got))
    numeric = not math.isnan(spec.lo)
    if numeric:
        inside = None if math.isnan(m.value) else bool(spec.lo <= m.value <= spec.hi)
    else:
        inside = m.ok
    inside_sd, sd_band = None, ""
    if spec.sd is not None and not math.isnan(m.value):
        inside_sd = bool(spec.sd[0] <= m.value <= spec.sd[1])
        sd_band = _range(*spec.sd, spec.unit)
    return Row(
        spec.where,
        spec.statement,
        spec.kind,
        spec.paper,
        spec.band,
        (m.text or f"{_fmt(m.value)} {spec.unit}".strip()) + _miss(spec, m.value, inside),
        inside,
        spec.scenario,
        inside_sd,
        sd_band,
        m.value,
        spec.lo,
        spec.hi,
        spec.reference,
        spec.fitted,
    )


# ----------------------------------------------------------------------------- Table 2

#: Table 2 quantities: key -> (label, kind and fitted parameter at tau = 0, at 4 weeks).
TABLE2_KINDS = {
    "void_volume_ml": (
        "void volume",
        ("fitted", "P_c^sham (Appendix B: to the contractile range R_F/R_V; Table 6's value)"),
        ("structural", ""),
    ),
    "residual_volume_ml": (
        "residual volume",
        ("fitted", "P_c^sham (Appendix B: to R_V; Table 6's value)"),
        ("prediction", ""),
    ),
    "void_duration_s": (
        "void duration",
        ("fitted", "alpha_sham (cmmg calibrate-alpha)"),
        ("fitted", "alpha_BOO (cmmg calibrate-gr, decision 21)"),
    ),
    "P_fill_max_Pa": (
        "max filling pressure",
        ("fitted", "k_nc_factor (decision 2)"),
        ("prediction", ""),
    ),
    "P_max_Pa": (
        "max void pressure",
        ("fitted", "k_m^act (Appendix B: Eq. 25 at P_act^max)"),
        ("prediction", ""),
    ),
    "mass_g": ("bladder mass", ("input", ""), ("prediction", "")),
}
UNITS = {"_ml": "ml", "_s": "s", "_Pa": "Pa", "_g": "g"}


def _unit(key: str) -> str:
    return next(u for suffix, u in UNITS.items() if key.endswith(suffix))


def _key(key: str, when: str) -> Callable[[Runs], float]:
    if when == "sham":
        return lambda r: r.sham()[key]
    return lambda r: r.at(28.0)[key]


def table2_specs(boo_only: bool = False) -> list[Spec]:
    out = []
    for key, (label, kind0, kind4) in TABLE2_KINDS.items():
        (m0, e0), (m4, e4) = paper_data.TABLE2[key]
        unit = _unit(key)
        cases = [("BOO 4 wk", m4, e4, kind4, "4 wk (first void on or after day 28)", "boo_gf1")]
        if not boo_only:
            cases.insert(
                0, ("sham", m0, e0, kind0, "last void before tau = 0", "boo_gf1 (tau < 0)")
            )
        for group, m, e, (kind, fitted), when, sc in cases:
            out.append(
                Spec(
                    f"Table 2 {group}",
                    label,
                    kind,
                    f"{_fmt(m)} +- {_fmt(e)} {unit}",
                    f"{_range(m - e, m + e, unit)}; {when}",
                    _key(key, "sham" if group == "sham" else "4wk"),
                    m - e,
                    m + e,
                    unit,
                    m,
                    fitted,
                    (m - SQRT_N2 * e, m + SQRT_N2 * e),
                    sc,
                )
            )
    return out


# ----------------------------------------------------------------------------- measures


def _first_leaky_to_void(r: Runs) -> Measured:
    after = [x for x in r.rows if x["tau_days"] > 0.0]
    first = after[0]["phase"] if after else "none"
    return Measured(text=f"first state: {first}", ok=first == "leaky")


def _leaks(r: Runs) -> Measured:
    voids = r.after("void")
    before = [x for x in r.after("leaky") if not voids or x["tau_days"] < voids[0]["tau_days"]]
    if not before:
        return Measured(text="never leaky", ok=False)
    span = f"leaky from day {before[0]['tau_days']:.2f} to {before[-1]['tau_days']:.2f}"
    return Measured(text=span, ok=True)


def _leaky_radius(r: Runs) -> float:
    return max((x["R_F_mm"] for x in r.after("leaky")), default=math.nan)


def _stretch_restored_in_leak(r: Runs) -> Measured:
    """Appendix B's alpha_m target on the leaky states after the largest SMC stretch (the
    leaky enlargement): every void is triggered at lambda_m,h, so a void restores the stretch
    by construction."""
    leaky = r.after("leaky")
    peak = max(range(len(leaky)), key=lambda i: leaky[i]["lambda_m_F"], default=0)
    late = leaky[peak:]
    day = next(
        (x["tau_days"] for x in late if abs(x["lambda_m_F"] - LAMBDA_M_H) <= STRETCH_RESTORED),
        math.inf,
    )
    closest = min((x["lambda_m_F"] for x in late), default=math.nan)
    return Measured(day, f"{_fmt(day)} (lambda_m falls to {closest:.3f} in the leak)")


def _voiding_returns(r: Runs) -> float:
    voids = r.after("void")
    return voids[0]["tau_days"] if voids else math.inf


def _small_frequent(r: Runs) -> Measured:
    voids = r.after("void")
    if len(voids) < 2:
        return Measured(text="fewer than two voids", ok=False)
    v0, dt = voids[0]["void_volume_ml"], voids[1]["tau_days"] - voids[0]["tau_days"]
    ok = v0 < 0.5 * r.sham()["void_volume_ml"] and dt < 1.0
    return Measured(text=f"{v0:.3g} ml, next after {dt:.3g} d", ok=ok)


def _smc_stabilises(r: Runs) -> float:
    return r.at(28.0)["m_smc"] / r.at(14.0)["m_smc"] - 1.0


def _duration_stabilises(r: Runs) -> Measured:
    d14, d28, d35 = (r.at(d)["void_duration_s"] for d in (14.0, 28.0, 35.0))
    ok = d14 < 0.8 * d28 and abs(d35 / d28 - 1.0) <= 0.05
    return Measured(text=f"{d14:.3g} / {d28:.3g} / {d35:.3g} s", ok=ok)


def _stretches(row: dict, q: str = "max") -> dict[str, float]:
    return {layer: row[f"lambda_c_{layer}_{q}"] for layer in LAYER_NAMES}


def _sheath(r: Runs) -> Measured:
    s = _stretches(r.at(28.0))
    return Measured(text=", ".join(f"{k} {v:.3f}" for k, v in s.items()), ok=max(s.values()) <= 1.0)


def _last_leaky(r: Runs) -> dict:
    first_void = _voiding_returns(r)
    return [x for x in r.after("leaky") if x["tau_days"] < first_void][-1]


def _loaded_in_leak(r: Runs) -> Measured:
    s = _stretches(_last_leaky(r))
    return Measured(text=", ".join(f"{k} {v:.3f}" for k, v in s.items()), ok=min(s.values()) > 1.0)


def _drop_when_voiding(r: Runs) -> Measured:
    """The last leaky state against the second void, the first one triggered at lambda_m,h
    (the first starts from the leaky volume, the leak's exit)."""
    leak, first = _stretches(_last_leaky(r)), _stretches(r.after("void")[1])
    text = ", ".join(f"{k} {leak[k]:.3f} -> {first[k]:.3f}" for k in LAYER_NAMES)
    return Measured(text=text, ok=all(first[k] < leak[k] for k in LAYER_NAMES))


def _cycle_narrows(r: Runs) -> Measured:
    s, a = r.sham(), r.at(28.0)
    dr0, dr4 = s["R_F_mm"] - s["R_V_mm"], a["R_F_mm"] - a["R_V_mm"]
    dm0, dm4 = s["lambda_m_F"] - s["lambda_m_V"], a["lambda_m_F"] - a["lambda_m_V"]
    text = f"R_F - R_V {dr0:.2f} -> {dr4:.2f} mm, lambda_m range {dm0:.3f} -> {dm4:.3f}"
    return Measured(text=text, ok=dr4 < dr0 and dm4 < dm0)


def _fall(kind: str) -> Callable[[Runs], float]:
    return lambda r: flow_falls(r.rows)[f"{kind}_flow_fall_at_4_weeks"]


def _ratio(key: str) -> Callable[[Runs], float]:
    return lambda r: r.at(28.0)[key] / r.sham()[key]


def _sham_interval(r: Runs) -> float:
    sham = [x["tau_days"] for x in r.rows if x["phase"] == "void" and x["tau_days"] <= 0.0]
    return sham[-1] - sham[-2]


# Table 3: the model's unloaded wall (kappa_0: R_0 and H_0 fixed, Eq. 23, decision 64) grows in
# thickness as v_hat H_0 (Eq. 26 at lambda = 1); the loaded wall is the row's thickness at kappa_F.
def _H_0_mm() -> float:
    return parameters.get("sham")["H_0"].value * 1e3


def _thickness(r: Runs) -> Measured:
    a = r.at(28.0)
    unloaded = volumetric_growth(a["m_smc"]) * _H_0_mm()
    return Measured(
        unloaded, f"unloaded {unloaded:.3g} mm; at the onset of voiding {a['thickness_mm']:.3g} mm"
    )


def _dimension(r: Runs) -> Measured:
    s, a = r.sham(), r.at(28.0)
    loaded = a["R_F_mm"] / s["R_F_mm"]
    return Measured(1.0, f"unloaded 1 x (R_0 fixed); at the onset of voiding {loaded:.3g} x")


# Table 4: the model's recruitment stretch, mapped to the biaxial configuration by
# lambda_F_bar / lambda_F (Section 2.6.1), lambda_F_bar the group's mean voiding stretch.
LAMBDA_F_BAR = {
    g: v[1][0] for g, v in paper_data.SAMPLES["lambda_F (voiding stretch), Table 4"].items()
}


def _recruitment(layer: str, group: str) -> Callable[[Runs], Measured]:
    def measure(r: Runs) -> Measured:
        row = r.sham() if group == "sham" else r.at(28.0)
        lam_F = row["R_F_mm"] / (parameters.get("sham")["R_0"].value * 1e3)
        mapped = row[f"lambda_Rc_{layer}_min"] * LAMBDA_F_BAR[group] / lam_F
        return Measured(mapped, f"{mapped:.3g} (kappa_0: {row[f'lambda_Rc_{layer}_min']:.3g})")

    return measure


#: Biaxial stretches at which Fig. 19a's compliance is compared (our grid over the recruitment
#: range of Tables 4 and A.7).
BIAXIAL_STRETCHES = (1.0, 1.05, 1.1, 1.2, 1.3, 1.4)


def _biaxial_stress(row: dict, group: str) -> list[float]:
    """The wall's passive Cauchy stress (kPa) of a row's G&R state at each biaxial stretch,
    mapped to the model by lambda_F / lambda_F_bar (Section 2.6.1)."""
    b = bladder_from_values(flatness.four_week_values(row, 0.0, 1.0))
    lam_F = row["R_F_mm"] / (b.R_0 * 1e3)
    return [b.passive_stress(x * lam_F / LAMBDA_F_BAR[group]) / 1e3 for x in BIAXIAL_STRETCHES]


def _compliance(r: Runs) -> Measured:
    sham, boo = _biaxial_stress(r.sham(), "sham"), _biaxial_stress(r.at(28.0), "BOO")
    text = "sham / 4 wk (kPa): " + ", ".join(
        f"{x:g}: {a:.3g} / {b:.3g}" for x, a, b in zip(BIAXIAL_STRETCHES, sham, boo, strict=True)
    )
    return Measured(text=text, ok=all(b < a for a, b in zip(sham, boo, strict=True)))


def _deposition(layer: str) -> Callable[[Runs], Measured]:
    samples = paper_data.boo_deposition(layer)

    def measure(r: Runs) -> Measured:
        a = r.at(28.0)
        model = [a[f"lambda_c_{layer}_{q}"] for q in ("min", "mode", "max")]
        ok = all(
            min(s[i] for s in samples) <= model[i] <= max(s[i] for s in samples) for i in range(3)
        )
        return Measured(text=" / ".join(f"{x:.3f}" for x in model), ok=ok)

    return measure


def _deposition_band(layer: str) -> str:
    samples = paper_data.boo_deposition(layer)
    return " / ".join(
        f"{min(s[i] for s in samples):.2f}-{max(s[i] for s in samples):.2f}" for i in range(3)
    )


def _table_band(quantity: str, group: str) -> tuple[float, float, float, float, float]:
    m, e = paper_data.SAMPLES[quantity][group][1]
    return m, m - e, m + e, m - SQRT_N4 * e, m + SQRT_N4 * e


# Section 4.3, at homeostasis (the last void of each run: no time point in the paper)
def _homeo(key: str) -> Callable[[Runs], Measured]:
    def measure(r: Runs) -> Measured:
        values = {n: r.last(n)[key] for n in MAIN}
        text = ", ".join(f"{n[-3:].upper()} {_fmt(v)}" for n, v in values.items())
        return Measured(text=text, ok=max(values, key=values.get) == "boo_gf3")

    return measure


def _radius_spread(r: Runs) -> float:
    radii = [r.last(n)["R_F_mm"] for n in MAIN]
    return max(radii) / min(radii) - 1.0


def _voids_more(name: str) -> Callable[[Runs], float]:
    return lambda r: r.last(name)["void_volume_ml"] / r.last("boo_gf1")["void_volume_ml"]


def _settles_latest(r: Runs) -> Measured:
    settle = {n: settling_day(r.runs[n]) for n in MAIN}
    text = ", ".join(f"{n[-3:].upper()} {_fmt(v)} d" for n, v in settle.items())
    return Measured(text=text, ok=max(settle, key=settle.get) == "boo_gf3")


def settling_day(rows: list[dict], tol: float = 0.02) -> float:
    """First void day after which every void's m_smc is within ``tol`` of the last one's."""
    voids = [r for r in rows if r["phase"] == "void" and r["tau_days"] > 0.0]
    last = voids[-1]["m_smc"]
    day = math.inf
    for r in reversed(voids):
        if abs(r["m_smc"] / last - 1.0) > tol:
            break
        day = r["tau_days"]
    return day


def _gf3_pressure(r: Runs) -> Measured:
    last = r.last()
    return Measured(last["P_max_Pa"], f"{last['P_max_Pa']:.0f} Pa (day {last['tau_days']:.1f})")


def _gf3_duration(r: Runs) -> Measured:
    last = r.last()
    return Measured(
        last["void_duration_s"], f"{last['void_duration_s']:.3g} s (day {last['tau_days']:.1f})"
    )


def _mm(x: float) -> tuple[float, float, float]:
    return x, 0.95 * x, 1.05 * x


# ----------------------------------------------------------------------------- the rows

T3_H, T3_D, T3_Y = ("H_0 (mm), Table 3", "D_0 (mm), Table 3", "Y_0 (mm), Table 3")
T4 = {layer: f"lambda_R^min {layer}, Table 4" for layer in ("LP", "DL")}
_h0 = _table_band(T3_H, "BOO")
_d = paper_data.ratio_band(T3_D, sd=False), paper_data.ratio_band(T3_D, sd=True)
_y = paper_data.ratio_band(T3_Y, sd=False), paper_data.ratio_band(T3_Y, sd=True)
WK4 = "4 wk"
HOMEO = "at homeostasis (last void)"


def _spec(**kw) -> Spec:
    return Spec(**kw)


# fmt: off
def other_specs() -> list[Spec]:
    """Every row after Table 2, in the paper's order."""
    out = [
        _spec(where="App. B; Sec. 4.2 (Fig. 11a: 2 to 6 mm)", statement="filled radius R_F, sham",
              kind="input", paper="5.9 mm", band="+-5 %; last void before tau = 0",
              measure=lambda r: r.sham()["R_F_mm"], lo=5.9 * 0.95, hi=5.9 * 1.05, unit="mm",
              reference=5.9, scenario="boo_gf1 (tau < 0)"),
        _spec(where="App. B; Sec. 4.2 (Fig. 11a: 2 to 6 mm)", statement="voided radius R_V, sham",
              kind="fitted", fitted="P_c^sham (Appendix B; Table 6's value)", paper="1.7 mm",
              band="+-5 %; last void before tau = 0", measure=lambda r: r.sham()["R_V_mm"],
              lo=1.7 * 0.95, hi=1.7 * 1.05, unit="mm", reference=1.7, scenario="boo_gf1 (tau < 0)"),
        _spec(where="Sec. 4.2", statement="sham void interval (once per day)", kind="input",
              paper="voids once per day", band="1 d +-5 %; last two voids before tau = 0",
              measure=_sham_interval, lo=0.95, hi=1.05, unit="d", reference=1.0,
              scenario="boo_gf1 (tau < 0)"),
        _spec(where="Sec. 3.1; Table 2", statement="void duration almost fourfold", kind="fitted",
              fitted="alpha_sham and alpha_BOO", paper="almost fourfold",
              band="3.5 to 4 x; 4 wk / sham", measure=_ratio("void_duration_s"), lo=3.5, hi=4.0,
              unit="x", reference=45.0 / 12.0),
        _spec(where="Sec. 4.2.1 (Fig. 15b); Sec. 3.1",
              statement="max void pressure more than doubles", kind="prediction",
              paper="more than doubles", band="> 2 x; 4 wk / sham", measure=_ratio("P_max_Pa"),
              lo=2.0, hi=math.inf, unit="x", reference=2.0),
        # Table 3 and Section 3.2.1, at the experiment's state: the explanted (unloaded) bladder
        _spec(where="Table 3; Sec. 3.2.1", statement="wall thickness, sham", kind="input",
              paper="0.78 +- 0.04 mm", band="0.74 to 0.82 mm; H_0 of the parameter set",
              measure=lambda r: _H_0_mm(), lo=0.74, hi=0.82, unit="mm", reference=0.78,
              scenario="boo_gf1 (tau < 0)"),
        _spec(where="Table 3; Sec. 3.2.1", statement="wall thickness, BOO (unloaded)",
              kind="prediction", paper="1.56 +- 0.18 mm",
              band=f"{_range(_h0[1], _h0[2], 'mm')}; 4 wk, unloaded", measure=_thickness,
              lo=_h0[1], hi=_h0[2], unit="mm", reference=_h0[0], sd=(_h0[3], _h0[4])),
        _spec(where="Table 3; Sec. 3.2.1", statement="diameter BOO / sham (unloaded)",
              kind="prediction", paper="+89 % (4.74 -> 8.95 mm)",
              band=f"{_range(_d[0][1], _d[0][2], 'x')}; 4 wk, unloaded", measure=_dimension,
              lo=_d[0][1], hi=_d[0][2], unit="x", reference=_d[0][0], sd=(_d[1][1], _d[1][2])),
        _spec(where="Table 3; Sec. 3.2.1", statement="height BOO / sham (unloaded; a sphere)",
              kind="prediction", paper="+62 % (10.10 -> 16.41 mm)",
              band=f"{_range(_y[0][1], _y[0][2], 'x')}; 4 wk, unloaded", measure=_dimension,
              lo=_y[0][1], hi=_y[0][2], unit="x", reference=_y[0][0], sd=(_y[1][1], _y[1][2])),
    ]
    for group, kind, when in (
        ("sham", "input", "last void before tau = 0"),
        ("BOO", "prediction", WK4),
    ):
        for layer in ("LP", "DL"):
            m, lo, hi, slo, shi = _table_band(T4[layer], group)
            out.append(
                _spec(where="Table 4; Sec. 3.2.2",
                      statement=f"lambda_R^min {layer}, {group} (biaxial frame)", kind=kind,
                      paper=f"{m:.2f} +- {paper_data.SAMPLES[T4[layer]][group][1][1]:.2f}",
                      band=f"{_range(lo, hi, '')}; {when}", measure=_recruitment(layer, group),
                      lo=lo, hi=hi, reference=m, sd=(slo, shi),
                      scenario="boo_gf1 (tau < 0)" if group == "sham" else "boo_gf1")
            )
    for layer in ("LP", "DL"):
        out.append(
            _spec(where="Table 5; Table A.8; Sec. 3.3",
                  statement=f"BOO deposition stretches {layer} (min / mode / max)",
                  kind="prediction",
                  paper=" / ".join(f"{x:.2f}" for x in paper_data.TABLE5_BOO[layer]),
                  band=f"B1-B4 range {_deposition_band(layer)}; fibre stretch at the onset, 4 wk",
                  measure=_deposition(layer))
        )
    out += [
        _spec(where="Fig. 19a; Sec. 5.1", statement="BOO tissue more compliant than sham",
              kind="prediction", paper="the increase in tissue compliance observed for BOO",
              band="4-wk passive stress below the sham's at lambda_bar 1 to 1.4 (biaxial frame)",
              measure=_compliance),
        _spec(where="Sec. 4.2", statement="the first contraction after the obstruction fails",
              kind="structural", paper="unable to contract and overcome the outlet",
              band="first state after tau = 0 is leaky (P_c^BOO > the sham P_max)",
              measure=_first_leaky_to_void),
        _spec(where="Sec. 4.2", statement="the bladder leaks (outflow = inflow)",
              kind="structural", paper="leaky bladder",
              band="leaky states before the first void (Eq. 14)", measure=_leaks),
        _spec(where="Sec. 4.2", statement="leaky bladder radius", kind="prediction",
              paper="around 8 mm", band="7.5 to 8.5 mm; largest leaky R_F", measure=_leaky_radius,
              lo=7.5, hi=8.5, unit="mm", reference=8.0),
        _spec(where="Fig. 13a-c; Sec. 4.2", statement="collagen load-bearing during the leak",
              kind="prediction", paper="the collagen fibers are engaged in load bearing",
              band="largest fibre stretch > 1 in every layer; last leaky state",
              measure=_loaded_in_leak),
        _spec(where="Sec. 4.2, App. B",
              statement=f"SMC stretch restored in the leak (within {STRETCH_RESTORED} of 1.5)",
              kind="prediction", paper="within 1 week",
              band="<= 7 d; leaky states after the largest lambda_m",
              measure=_stretch_restored_in_leak, lo=0.0, hi=7.0, unit="d", reference=7.0),
        _spec(where="Sec. 4.2 (Fig. 11b)", statement="voiding returns (end of the leaky phase)",
              kind="structural", paper="before the volume is restored",
              band="< 14 d (before the fitted restoration day)", measure=_voiding_returns, lo=0.0,
              hi=14.0, unit="d"),
        _spec(where="Fig. 13; Sec. 4.2", statement="fibre stretch drops when voiding returns",
              kind="prediction", paper="a small drop in fiber stretch distribution",
              band="largest fibre stretch: second void (the first triggered) < last leaky state,"
                   " every layer",
              measure=_drop_when_voiding),
        _spec(where="Sec. 4.2 (Fig. 11b)", statement="at first, small and frequent voids",
              kind="prediction", paper="small volume, more frequent",
              band="first void < half the sham void, next within 1 d", measure=_small_frequent),
        _spec(where="Sec. 4.2 (Fig. 11c)", statement="void volume restored", kind="fitted",
              fitted="time unit T (cmmg calibrate-gr, decision 20)", paper="~2 weeks",
              band="14 +- 1.5 d", measure=lambda r: restored_day(r.rows), lo=12.5, hi=15.5,
              unit="d", reference=14.0),
        _spec(where="Sec. 4.2 (Fig. 12a)",
              statement="SMC growth stabilises at ~2 weeks: m_smc(28 d) / m_smc(14 d) - 1",
              kind="prediction", paper="stabilises", band="within +-5 %", measure=_smc_stabilises,
              lo=-0.05, hi=0.05),
        _spec(where="Sec. 4.2 (Figs. 11a, 12c)",
              statement="radius variation and SMC stretch range of a void decrease",
              kind="prediction", paper="the variation in radius and range of SMC stretch decrease",
              band="R_F - R_V and lambda_m^F - lambda_m^V: 4 wk < sham", measure=_cycle_narrows),
        _spec(where="Sec. 4.2 (Fig. 11d)", statement="void duration stabilises only by ~4 weeks",
              kind="prediction", paper="not before ~4 weeks",
              band="d(14) < 0.8 d(28), d(35) within 5 % of d(28)", measure=_duration_stabilises),
        _spec(where="Sec. 4.2", statement="collagen a protective sheath again by ~4 weeks",
              kind="prediction", paper="by approximately 4 weeks",
              band="largest fibre stretch at the onset <= 1 in every layer; 4 wk", measure=_sheath),
        _spec(where="Sec. 4.2.1 (Fig. 15a)", statement="maximum (peak) flow rate fall",
              kind="prediction", paper="decreases by ~75 %", band="0.70 to 0.80; 4 wk / sham",
              measure=_fall("peak"), lo=0.70, hi=0.80, reference=0.75),
        _spec(where="ours (decision 32)", statement="mean flow fall, 1 - (V/t)_4wk / (V/t)_sham",
              kind="fitted", fitted="alpha_sham and alpha_BOO (the two durations)",
              paper="1 - 12/45 = 0.73 from Table 2", band="0.70 to 0.80; 4 wk / sham",
              measure=_fall("mean"), lo=0.70, hi=0.80, reference=0.75),
        _spec(where="Fig. 18; Sec. 5.1", statement="filled radius R_F at 4 wk (paper model)",
              kind="prediction", paper="7.8 mm", band="+-5 %; 4 wk",
              measure=lambda r: r.at(28.0)["R_F_mm"], lo=7.8 * 0.95, hi=7.8 * 1.05, unit="mm",
              reference=7.8),
        _spec(where="Fig. 18; Sec. 5.1", statement="residual volume at 4 wk (paper model)",
              kind="prediction", paper="1.18 ml", band="+-5 %; 4 wk",
              measure=lambda r: r.at(28.0)["residual_volume_ml"], lo=1.18 * 0.95, hi=1.18 * 1.05,
              unit="ml", reference=1.18),
        _spec(where="Fig. 18; Sec. 5.1", statement="bladder mass at 4 wk (paper model)",
              kind="prediction", paper="0.45 g", band="+-5 %; 4 wk",
              measure=lambda r: r.at(28.0)["mass_g"], lo=0.45 * 0.95, hi=0.45 * 1.05, unit="g",
              reference=0.45),
        # Section 4.3 has no time point: every row at homeostasis (the last void of each run)
        _spec(where="Sec. 4.3 (Fig. 16)", statement="same radius for GF1-3 (spread)",
              kind="structural", paper="the same target radius", band=f"< 1 %; {HOMEO}",
              measure=_radius_spread, lo=0.0, hi=0.01, scenario="boo_gf1-3"),
        _spec(where="Sec. 4.3 (Fig. 17b)", statement="GF2 voids more than GF1 (volume ratio)",
              kind="prediction", paper="more", band=f"> 1 x; {HOMEO}",
              measure=_voids_more("boo_gf2"), lo=1.0, hi=math.inf, unit="x",
              scenario="boo_gf1, boo_gf2"),
        _spec(where="Sec. 4.3 (Fig. 17b)", statement="GF3 voids more than GF1 (volume ratio)",
              kind="prediction", paper="more", band=f"> 1 x; {HOMEO}",
              measure=_voids_more("boo_gf3"), lo=1.0, hi=math.inf, unit="x",
              scenario="boo_gf1, boo_gf3"),
        _spec(where="Sec. 4.3 (Fig. 17a)", statement="GF3 needs the most SMC mass (g)",
              kind="prediction", paper="significant increases", band=f"GF3 the largest; {HOMEO}",
              measure=_homeo("mass_g"), scenario="boo_gf1-3"),
        _spec(where="Sec. 4.3",
              statement="GF3 takes the longest to reach homeostasis"
                        " (m_smc within 2 % of its last value)",
              kind="prediction", paper="longer time", band="GF3 the latest",
              measure=_settles_latest, scenario="boo_gf1-3"),
        _spec(where="Sec. 4.3 (Fig. 17d)", statement="GF3 needs the highest pressure (Pa)",
              kind="prediction", paper="higher active pressures", band=f"GF3 the highest; {HOMEO}",
              measure=_homeo("P_max_Pa"), scenario="boo_gf1-3"),
    ]
    return out + gf3_specs()


def gf3_specs(name: str = "boo_gf3") -> list[Spec]:
    return [
        _spec(where="Sec. 4.3 (Fig. 17d)", statement="GF3 pressure (~17 kPa)", kind="prediction",
              paper="17 kPa", band=f"17 +- 1 kPa; {HOMEO}", measure=_gf3_pressure, lo=16000.0,
              hi=18000.0, unit="Pa", reference=17000.0, scenario=name),
        _spec(where="Sec. 4.3 (Fig. 17c)",
              statement="GF3 void duration about unchanged (sham 12 s)", kind="prediction",
              paper="approximately the same", band=f"9.6 to 14.4 s (sham +-20 %); {HOMEO}",
              measure=_gf3_duration, lo=0.8 * 12.0, hi=1.2 * 12.0, unit="s", reference=12.0,
              scenario=name),
    ]
# fmt: on


SPECS: tuple[Spec, ...] = tuple(table2_specs() + other_specs())


def variant_specs(name: str) -> list[Spec]:
    """The 4-week rows of a variant (Table 2 BOO, the restoration day; GF3's rows)."""
    restored = next(s for s in SPECS if s.statement == "void volume restored")
    specs = table2_specs(boo_only=True) + [restored] + (gf3_specs(name) if "gf3" in name else [])
    return [_unfitted(replace(s, scenario=name)) for s in specs]


#: What a variant sets to the paper's value instead of fitting it: the start of the fitted
#: parameter's name in its rows (those rows become predictions of the variant).
VARIANT_UNFITS = {"table6_alpha": "alpha_BOO", "per_month": "time unit"}


def _unfitted(spec: Spec) -> Spec:
    if spec.kind == "structural" and "gf1" not in spec.scenario:
        return replace(spec, kind="prediction")  # Eq. 20's set point is GF1's only
    for suffix, parameter in VARIANT_UNFITS.items():
        if spec.scenario.endswith(suffix) and spec.fitted.startswith(parameter):
            return replace(spec, kind="prediction", fitted="")
    return spec


def paper_rows(runs: dict[str, list[dict]]) -> list[Row]:
    """The main section: every row of SPECS from boo_gf1-3."""
    return [evaluate(s, runs) for s in SPECS]


def variant_rows(name: str, rows: list[dict]) -> list[Row]:
    return [evaluate(s, {name: rows}) for s in variant_specs(name)]


# ----------------------------------------------------------------------------- Table 6


def parameter_table(scenario_dir: str | Path = "scenarios") -> list[tuple[str, str, str, str]]:
    """Table 6's values beside ours: (parameter, Table 6, ours, how ours was set)."""
    p = parameters.get("sham")
    sc = scenario.load(Path(scenario_dir) / "boo_gf1.toml")
    ml_s = 1e6  # Pa.s/m3 -> Pa/(ml/s)
    R_0 = p["R_0"].value * 1e3
    R_F = R_0 * p["lambda_Rm"].value * LAMBDA_M_H
    return [
        (
            "alpha_sham (Pa/(ml/s))",
            "19800",
            f"{p['alpha'].value / ml_s:.0f}",
            "fitted to the 12 s sham void (cmmg calibrate-alpha, decision 9)",
        ),
        (
            "alpha_BOO (Pa/(ml/s))",
            "22075",
            f"{sc.obstruction['alpha'] / ml_s:.0f}",
            "fitted to the 45 s 4-week void (cmmg calibrate-gr, decision 21)",
        ),
        (
            "time unit of alpha_c, alpha_m, beta_m (d)",
            "not stated",
            f"{sc.time_unit_days:g}",
            "fitted to the restoration day (cmmg calibrate-gr, decision 20)",
        ),
        (
            "Q_in (ml/day)",
            "0.8",
            f"{p['Q_in'].value * 86400 * 1e6:.3g}",
            "input: Sec. 4.2's one void of 0.84 ml per day",
        ),
        ("R_0 (mm)", "3.0", f"{R_0:.3g}", "input: R_F / lambda_F (decision 4)"),
        ("lambda_F^(0) = R_F / R_0", "1.94", f"{R_F / R_0:.3g}", "input: Table 6"),
        (
            "k_nc factor of sigma_nc",
            "4 (App. B as printed)",
            f"{p['k_nc_factor'].value:g}",
            "fitted to the 300 Pa filling pressure (decision 2)",
        ),
        (
            "P_c^sham, P_c^BOO (Pa)",
            "1450, 8487",
            f"{p['P_c'].value:.0f}, {sc.obstruction['P_c']:.0f}",
            "input: Table 6",
        ),
    ]


# ----------------------------------------------------------------------------- the report

HEADER = """# Reproduction of Cheng et al. (2022)

Generated by `cmmg reproduce --out DIR` (`cmmg_fmu/studies/reproduction.py`, the rows are the
records of its `SPECS`) from the shipped scenarios, through the FMU; `tests/test_master.py`
regenerates the main section and compares. Every quantity the paper states (Tables 2-5,
Appendix B, Sections 3-4 and Figs. 11-18), one row each, with where the paper states it.
*kind*: **prediction** (could fail; the headline counts these only), **fitted** (a calibration
target, with the parameter fitted to it: a check of the fit), **input** (the paper's number is
a model input), **structural** (true for any parameters); docs/model.md, decision 65.
*band* is the paper's mean +- its printed +-, which Tables 3-4's samples and Sec. 3.2.1's
P values show to be the SEM (decision 63); the column *inside (SD)* gives the verdict with
mean +- SD (SEM x sqrt(n), n = 12 for Table 2, 4 for Tables 3-4) where it differs. For a
statement without a number the band is our reading, and for one without a time point the
band names the time point: where the paper's figure shows it, else homeostasis (the last
void of the run); both fixed before the runs. "4 wk" is the first void on or after day 28.
Figure: `reproduction.png` (model against the bands, each normalised by the paper's value).

"""


def _verdict(x: bool | None) -> str:
    return "n/a" if x is None else ("yes" if x else "**no**")


def summary(rows: list[Row], what: str = "main") -> str:
    """The headline: predictions inside their bands (and with the SD bands), then the rest."""
    pred = [r for r in rows if r.kind == "prediction" and r.inside is not None]
    inside = sum(r.inside for r in pred)
    sd = sum(r.inside if r.inside_sd is None else r.inside_sd for r in pred)
    rest = []
    for kind in KINDS[1:]:
        judged = [r for r in rows if r.kind == kind and r.inside is not None]
        if judged:
            rest.append(f"{sum(r.inside for r in judged)} of {len(judged)} {kind}")
    return (
        f"{inside} of {len(pred)} {what} predictions inside their bands "
        f"({sd} of {len(pred)} with the SD bands). Not counted: {', '.join(rest)}.\n\n"
    )


def _table(rows: list[Row]) -> str:
    head = "| where | quantity | kind | paper | band | model | inside | inside (SD) | scenario |\n"
    head += "| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n"
    body = ""
    for r in rows:
        kind = f"fitted: {r.fitted}" if r.kind == "fitted" else r.kind
        sd = ""
        if r.inside_sd is not None and r.inside_sd != r.inside:
            sd = f"{_verdict(r.inside_sd)} ({r.sd_band})"
        body += (
            f"| {r.where} | {r.statement} | {kind} | {r.paper} | {r.band} | {r.model} | "
            f"{_verdict(r.inside)} | {sd} | {r.scenario} |\n"
        )
    return head + body


def _parameters(table: list[tuple[str, str, str, str]]) -> str:
    text = "\n## Table 6 beside the values we use\n\n| parameter | Table 6 | ours | how |\n"
    text += "| --- | --- | --- | --- |\n"
    return text + "".join(f"| {a} | {b} | {c} | {d} |\n" for a, b, c, d in table)


def _evidence() -> str:
    """Decision 63's evidence: Tables 3-4's printed +- against their samples' SD and SEM, and
    Section 3.2.1's P values against t-tests on either reading."""
    text = (
        "\n## The paper's +-: SEM, not SD (decision 63)\n\n"
        "Tables 3-4 list their four samples per group beside the printed mean +- x:\n\n"
        "| quantity | group | printed +- | SD of the samples | SEM of the samples |\n"
        "| --- | --- | --- | --- | --- |\n"
    )
    text += "".join(
        f"| {s.quantity} | {s.group} | {s.printed:.2f} | {s.sd:.3f} | {s.sem:.3f} |\n"
        for s in paper_data.spreads()
    )
    text += (
        "\nSection 3.2.1's P values for Table 3 against one-sided Welch t-tests "
        "(scipy's `ttest_ind_from_stats`, n = 4 + 4) reading the printed +- as SEM or as SD:"
        "\n\n| quantity | P printed | P, +- as SEM | P, +- as SD |\n| --- | --- | --- | --- |\n"
    )
    for q, printed in paper_data.TABLE3_P.items():
        sem, sd = (paper_data.p_values(q, as_sem) for as_sem in (True, False))
        text += f"| {q} | {printed:g} | {sem:.2g} | {sd:.2g} |\n"
    return text


def main_section(runs: dict[str, list[dict]], scenario_dir: str | Path = "scenarios") -> str:
    """The report up to the variants: what the test regenerates."""
    rows = paper_rows(runs)
    sc = scenario.load(Path(scenario_dir) / "boo_gf1.toml")
    cap = flatness.cap(void_at(runs["boo_gf1"], 28.0, since=0.0), **_outlet(sc))
    return (
        HEADER
        + summary(rows)
        + _table(rows)
        + _parameters(parameter_table(scenario_dir))
        + _evidence()
        + flatness.markdown(cap, sc.obstruction["P_c"])
    )


def _outlet(sc) -> dict[str, float]:
    return {"P_c": sc.obstruction["P_c"], "alpha": sc.obstruction["alpha"]}


def markdown(main: str, variants: list[Row] | None) -> str:
    text = main
    if variants is not None:
        text += (
            "\n## Variants with the paper's own parameters\n\n"
            "`boo_gf*_table6_alpha.toml`: Table 6's alpha_BOO = 22075 Pa/(ml/s) instead of the "
            "fitted 8904 (decision 21). `boo_gf*_per_month.toml`: Table 6's rates per month "
            "(time unit 30 d instead of the fitted 33.41 d, decision 20). 35 days each, so "
            "GF3's rows at homeostasis read the last void, day 35.\n\n"
        )
        text += summary(variants, "variant") + _table(variants)
    return text


def figure(rows: list[Row], path: str | Path) -> None:
    """Model values against the bands, each normalised by the paper's value."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    numeric = [
        r
        for r in rows
        if math.isfinite(r.value) and math.isfinite(r.reference) and r.reference != 0.0
    ]
    fig, ax = plt.subplots(figsize=(8, 0.28 * len(numeric) + 1.2))
    for i, r in enumerate(numeric):
        lo, hi = r.lo / r.reference, min(r.hi / r.reference, 3.0)
        ax.plot([lo, hi], [i, i], color="0.7", lw=6, solid_capstyle="butt")
        marker = "o" if r.kind == "prediction" else "s"
        ax.plot(r.value / r.reference, i, marker, color="C0" if r.inside else "C3", ms=5)
    ax.axvline(1.0, color="C1", lw=0.8)
    ax.set_yticks(range(len(numeric)))
    ax.set_yticklabels(
        [f"{r.where}: {r.statement} [{r.kind}, {r.scenario}]" for r in numeric], fontsize=6
    )
    ax.set_ylim(len(numeric) - 0.5, -0.5)
    ax.set_xlabel(
        "value / paper's value\n(grey: band; blue inside, red outside; circle: prediction)"
    )
    ax.set_xlim(0.0, 3.0)
    # the canvas grows to the longest label instead of cutting it
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def run_scenarios(
    names, scenario_dir: str | Path, fmu, host: str = "fmu", workers: int = 1
) -> dict[str, list[dict]]:
    """Rows of shipped scenarios, without traces or figures."""
    from .gr_convergence import run_all

    jobs = [(n, "", _Job(Path(scenario_dir) / f"{n}.toml", fmu, host)) for n in names]
    return {name: rows for (name, _), rows in run_all(jobs, workers).items()}


@dataclass
class _Job:
    path: Path
    fmu: object
    host: str

    def __call__(self) -> list[dict]:
        sc = replace(scenario.load(self.path), trace_days=[], figures=False)
        return master.run(sc, self.fmu, host=self.host).rows


def reproduce(
    out_dir: str | Path,
    fmu,
    scenario_dir: str | Path = "scenarios",
    host: str = "fmu",
    workers: int = 1,
    variants: bool = True,
    log: Callable[[str], None] = print,
) -> Path:
    """Run the scenarios, write ``reproduction.md`` and ``reproduction.png`` into out_dir."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = MAIN + (VARIANTS if variants else ())
    log(f"running {len(names)} scenarios ({host}, {workers} worker(s))")
    runs = run_scenarios(names, scenario_dir, fmu, host, workers)
    main_rows = paper_rows(runs)
    var_rows = [r for n in VARIANTS for r in variant_rows(n, runs[n])] if variants else None
    text = markdown(main_section(runs, scenario_dir), var_rows)
    (out / "reproduction.md").write_text(text)
    figure(main_rows + (var_rows or []), out / "reproduction.png")
    sc = scenario.load(Path(scenario_dir) / "boo_gf1.toml")
    at28 = void_at(runs["boo_gf1"], 28.0, since=0.0)
    flatness.figure(at28, **_outlet(sc), path=out / "alpha_boo_cap.png")
    log(summary(main_rows).strip())
    if var_rows is not None:
        log(summary(var_rows, "variant").strip())
    return out / "reproduction.md"


def command(out: str, fmu: str | None, scenario_dir: str, workers: int, variants: bool) -> int:
    """``cmmg reproduce``: build the FMU unless given, run, write the report."""
    import tempfile

    with tempfile.TemporaryDirectory(prefix="cmmg_reproduce_") as tmp:
        if fmu is None:
            from fmu_build import build_fmu

            fmu = build_fmu(Path(tmp))
        path = reproduce(out, fmu, scenario_dir, "fmu", workers, variants)
    print(f"wrote {path} and {path.with_suffix('.png')}")
    return 0
