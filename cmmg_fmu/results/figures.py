"""Figures of a G&R run in the spirit of the paper's Figs. 9, 11-13, 15-18.

Every figure is drawn from plain data (rows, traces, a ``Context``), so that the figures of a
run can be rendered in worker processes while the run goes on (``render``), or again from a
result directory (``figures_from_directory``). Conventions in all of them:

* leaky G&R steps (no void) are shaded, and a void-metric line never bridges them;
* the obstruction (tau = 0) and its release are marked;
* where the run's parameter set has experimental data (the sham rat set: MODEL_NOTES' target
  table, from Cheng et al. 2022 Table 2 and Section 4), its mean +- SD is drawn at tau = 0 and
  at 4 weeks;
* every y axis has a label with its unit ("1" for a ratio), and a flat series is drawn flat
  (a y span of at least MIN_SPAN of its size, and a note of the digits it is constant to);
* titles cite the paper's figures only for rat parameter sets (the paper's species);
* numbers in legends carry SIGNIFICANT figures whatever their scale;
* a fixed layout per figure (no tight_layout: it was a third of the drawing time), checked by
  tests/test_figures_fit.py: no text outside the canvas.

``cmmg run`` draws KEY_FIGURES, ``cmmg figures DIR`` every figure of FIGURES.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

ML = 1e-6
DPI = 110
#: The least y span of a panel, as a fraction of the largest |value| in it: a series that
#: varies less is drawn flat in that window (a homeostatic run looks homeostatic).
MIN_SPAN = 0.1
#: A series whose range is below this fraction of its size is called constant in the panel.
CONSTANT = 1e-3
#: Significant figures of the numbers written into legends and labels.
SIGNIFICANT = 3
LEAKY_SHADE = {"color": "0.88", "zorder": 0}
EXPERIMENT_STYLE = {"fmt": "D", "color": "k", "ms": 4, "capsize": 3, "zorder": 5}
#: Quantile -> colour, the same in every collagen panel, listed from top to bottom.
QUANTILES = (("max", "C3"), ("mode", "C2"), ("min", "C0"))


@dataclass
class Context:
    """What every figure of one run needs to know besides its data."""

    name: str
    obstructed: bool
    release_day: float | None = None
    urethra: str = "internal linear urethra (Eq. 13)"
    #: cycles.csv key -> [(tau in days, mean, sd or None)] of the experiment
    experiment: dict[str, list[tuple[float, float, float | None]]] = field(default_factory=dict)
    #: target table rows (results.report.target_table) for model_vs_experiment.png
    targets: list[dict] = field(default_factory=list)
    #: a rat parameter set: the paper's species, so titles may cite its figures
    rat: bool = True

    def cite(self, figures: str) -> str:
        """`` (Fig. 11a)`` for a rat run, nothing for another species."""
        return f" ({figures})" if self.rat else ""

    @property
    def x_label(self) -> str:
        if self.obstructed:
            return "tau (days after obstruction)"
        return "tau (days; no obstruction in this run)"


def is_rat(result) -> bool:
    """Whether a run's bladder is rat-sized (the paper's species): an unloaded radius under
    1 cm (the sham rat's is 3.04 mm, the shipped human sets' over 2 cm). From the values the
    run used (summary.json's for a finished run), else from its parameter set."""
    from ..parameters import get

    r_0 = (getattr(result, "values", None) or {}).get("R_0")
    if r_0 is None:
        r_0 = get(result.scenario.parameters).value("R_0")
    return r_0 < 0.01


def number(x: float, digits: int = SIGNIFICANT) -> str:
    """``x`` with ``digits`` significant figures: 0.0423, 332, 20.5 (never 0.0 for 0.04), and
    a large number whole (1472, not 1.47e+03)."""
    return f"{x:.0f}" if abs(x) >= 10**digits else f"{x:.{digits}g}"


def context(result) -> Context:
    """The ``Context`` of a ``gr.master.RunResult``."""
    from .report import TARGETS, target_table

    sc = result.scenario
    obstructed = sc.obstruction is not None
    # a set calibrated from its own data file has no rat Table 2 to be drawn against
    targets = target_table(result.rows, obstructed) if obstructed and not result.data else []
    experiment: dict[str, list] = {}
    if sc.parameters == "sham":  # the target table holds the sham rat's data only
        label_to_key = {v[0]: k for k, v in TARGETS.items()}
        for row in target_table(result.rows, obstructed):
            if row["experiment_mean"] is None:
                continue
            if row["this_run"] is None:
                continue  # a run that ends before 4 weeks has nothing to compare there
            tau = 0.0 if row["when"] == "tau = 0" else 28.0
            key = label_to_key[row["quantity"]]
            experiment.setdefault(key, []).append(
                (tau, row["experiment_mean"], row["experiment_sd"])
            )
    urethra = Context.urethra if sc.urethra is None else f"{sc.urethra['model']} urethra"
    return Context(
        name=sc.name,
        obstructed=obstructed,
        release_day=sc.release_day,
        urethra=urethra,
        experiment=experiment,
        targets=targets,
        rat=is_rat(result),
    )


# ------------------------------------------------------------------------------ helpers
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams["axes.formatter.useoffset"] = False
    return plt


def _save(fig, path: Path) -> None:
    fig.savefig(path, dpi=DPI)
    _plt().close(fig)


def wrap(text: str, fig, fontsize: float, share: float = 0.92) -> str:
    """``text`` broken into lines that fit ``share`` of the width of ``fig`` at ``fontsize``
    (an average glyph is about half the font size wide)."""
    import textwrap

    chars = int(share * fig.get_figwidth() * 72 / (0.52 * fontsize))
    return textwrap.fill(text, chars)


def leaky_spans(rows: list[dict]) -> list[tuple[float, float]]:
    """(start, end) in days of each run of leaky rows, up to the next void (or the last row)."""
    spans, start = [], None
    for r in rows:
        if r["phase"] == "leaky":
            if start is None:
                start = r["tau_days"]
            end = r["tau_days"]
        elif start is not None:
            spans.append((start, r["tau_days"]))
            start = None
    if start is not None:
        spans.append((start, end))
    return spans


def segments(rows: list[dict], key: str, phase: str | None = None) -> list[tuple[list, list]]:
    """(x, y) runs of consecutive rows of ``phase`` (all rows if None): a row of another
    phase ends a run, so that no line is drawn across it."""
    out, xs, ys = [], [], []
    for r in rows:
        if phase is None or r["phase"] == phase:
            xs.append(r["tau_days"])
            ys.append(r[key])
        elif xs:
            out.append((xs, ys))
            xs, ys = [], []
    if xs:
        out.append((xs, ys))
    return out


def _line(ax, rows, key, phase=None, scale=1.0, label=None, **style) -> None:
    style = {"marker": ".", "ms": 3, "lw": 0.8} | style
    for i, (xs, ys) in enumerate(segments(rows, key, phase)):
        line = ax.plot(xs, [y * scale for y in ys], label=label if i == 0 else None, **style)
        style["color"] = line[0].get_color()


def _mark(ax, rows, ctx: Context) -> None:
    """Leaky spans shaded; obstruction and release as vertical lines."""
    for i, (a, b) in enumerate(leaky_spans(rows)):
        ax.axvspan(a, b, label="leaky (no void)" if i == 0 else None, **LEAKY_SHADE)
    if ctx.obstructed:
        ax.axvline(0.0, color="k", ls="--", lw=0.8, label="obstruction")
    if ctx.release_day is not None:
        ax.axvline(ctx.release_day, color="k", ls=":", lw=1.0, label="release")


def _experiment_points(ax, ctx: Context, key: str, scale: float = 1.0) -> None:
    points = ctx.experiment.get(key, [])
    for i, (tau, mean, sd) in enumerate(points):
        ax.errorbar(
            tau,
            mean * scale,
            yerr=None if sd is None else sd * scale,
            label="experiment (mean ± SD if reported)" if i == 0 else None,
            **EXPERIMENT_STYLE,
        )


def flat_limits(ax) -> None:
    """A y span of at least MIN_SPAN of the panel's size, centred on its data, so that a
    series that varies less looks flat, not like an oscillation of rounding noise; one
    constant to better than CONSTANT says to how many significant digits."""
    data = [line for line in ax.get_lines() if line.get_transform() == ax.transData]
    ys = [y for line in data for y in line.get_ydata() if math.isfinite(y)]  # not axvline
    if not ys:
        return
    lo, hi = min(ys), max(ys)
    size = max(abs(lo), abs(hi))
    if size == 0.0:
        ax.set_ylim(-1.0, 1.0)
    elif hi - lo < MIN_SPAN * size:
        centre = 0.5 * (lo + hi)
        ax.set_ylim(centre - 0.5 * MIN_SPAN * size, centre + 0.5 * MIN_SPAN * size)
    if size > 0.0 and hi - lo <= CONSTANT * size:
        note = "constant"
        if hi > lo:
            digits = math.floor(1e-9 - math.log10((hi - lo) / size))  # 1e-9: rounding of hi - lo
            note += f" to {digits} significant digits"
        ax.text(0.99, 0.04, f"{note}: {number(lo, 6)}", transform=ax.transAxes, ha="right",
                va="bottom", fontsize=7, color="0.3")  # fmt: skip


# ------------------------------------------------------------------------------ figures
def radius(rows, ctx: Context, path: Path) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.13, top=0.9)
    _mark(ax, rows, ctx)
    _line(ax, rows, "R_F_mm", "void", label="R_F (onset of voiding)", color="C0")
    _line(ax, rows, "R_F_mm", "leaky", label="R (leaky state)", color="C1", lw=0.0)
    _line(ax, rows, "R_V_mm", "void", label="R_V (end of voiding)", color="C2")
    _experiment_points(ax, ctx, "R_F_mm")
    flat_limits(ax)
    ax.set(xlabel=ctx.x_label, ylabel="radius (mm)")
    ax.set_title(f"{ctx.name}: bladder radius{ctx.cite('Fig. 11a')}")
    ax.legend(fontsize=8)
    _save(fig, path)


def _stacked(rows, ctx: Context, keys, title, path, phase=None) -> None:
    plt = _plt()
    fig, axes = plt.subplots(len(keys), 1, sharex=True, figsize=(7, 9))
    fig.subplots_adjust(left=0.14, right=0.97, bottom=0.06, top=0.95, hspace=0.12)
    for ax, (key, label) in zip(axes, keys, strict=True):
        _mark(ax, rows, ctx)
        _line(ax, rows, key, phase, color="C0", label="model")
        _experiment_points(ax, ctx, key)
        flat_limits(ax)
        ax.set_ylabel(label, fontsize=9)
    handles, labels = [], []
    for ax in axes:  # one legend with every kind of mark any panel shows
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    axes[0].legend(handles, labels, fontsize=7, loc="best")
    axes[0].set_title(f"{ctx.name}: {title}")
    axes[-1].set_xlabel(ctx.x_label)
    _save(fig, path)


def void_metrics(rows, ctx: Context, path: Path) -> None:
    keys = [
        ("void_volume_ml", "void volume (ml)"),
        ("residual_volume_ml", "residual (ml)"),
        ("void_duration_s", "void duration (s)"),
        ("Q_max_ml_s", "peak flow (ml/s)"),
        ("P_max_Pa", "peak void pressure (Pa)"),
    ]
    _stacked(rows, ctx, keys, "void metrics" + ctx.cite("Figs. 11c-d, 15"), path, phase="void")


def smc_growth(rows, ctx: Context, path: Path) -> None:
    keys = [
        ("m_smc", "SMC mass density m_m\n(1, sham = 1)"),
        ("thickness_mm", "thickness at kappa_F\n(mm)"),
        ("lambda_Rm", "SMC recruitment\nstretch lambda_Rm (1)"),
        ("lambda_m_F", "SMC stretch at\nkappa_F lambda_m (1)"),
        ("mass_g", "bladder mass (g)"),
    ]
    _stacked(rows, ctx, keys, "SMC growth and remodelling" + ctx.cite("Fig. 12"), path)


def collagen(rows, ctx: Context, path: Path) -> None:
    from ..physics.membrane import LAYER_NAMES

    plt = _plt()
    fig, axes = plt.subplots(2, 3, sharex=True, figsize=(11, 6))
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.09, top=0.88, wspace=0.3, hspace=0.22)
    for j, layer in enumerate(LAYER_NAMES):
        for i, (prefix, what) in enumerate(
            (("lambda_c", "fibre stretch at kappa_F"), ("lambda_Rc", "recruitment stretch"))
        ):
            ax = axes[i, j]
            _mark(ax, rows, ctx)
            for q, colour in QUANTILES:
                _line(ax, rows, f"{prefix}_{layer}_{q}", None, label=q, color=colour, lw=0.0)
            flat_limits(ax)
            ax.set_title(f"{layer}: {what}", fontsize=9)
            ax.set_ylabel(f"{prefix}_{layer} (1)", fontsize=8)
        axes[1, j].set_xlabel(ctx.x_label, fontsize=8)
    axes[0, 0].legend(fontsize=7, title="distribution", title_fontsize=7)
    fig.suptitle(f"{ctx.name}: collagen stretch distributions{ctx.cite('Figs. 13-14')}")
    _save(fig, path)


def _day_label(day: float) -> str:
    return f"tau = {day:g} d" + (" (sham)" if day < 0 else "")


def _small_multiples(traces, x_of, y_of, xlabel, ylabel, title, path, keep=None) -> None:
    """One panel per traced void, every other trace in grey behind it: none is hidden."""
    plt = _plt()
    days = sorted(traces)
    ncols = min(len(days), 3)
    nrows = math.ceil(len(days) / ncols)
    width, height = 3.4 * ncols + 0.6, 3.0 * nrows + 0.9
    fig, axes = plt.subplots(
        nrows, ncols, sharex=True, sharey=True, figsize=(width, height), squeeze=False
    )
    title = wrap(title + (" (grey: the other traced voids)" if len(days) > 1 else ""), fig, 10)
    top = 1.0 - (0.35 + 0.18 * (title.count("\n") + 1)) / height  # room for the title lines
    fig.subplots_adjust(left=0.7 / width, right=1 - 0.15 / width, bottom=0.55 / height, top=top,
                        wspace=0.08, hspace=0.3)  # fmt: skip
    data = {}
    for day in days:
        samples = [s for s in traces[day] if keep is None or keep(s)]
        data[day] = ([x_of(s) for s in samples], [y_of(s) for s in samples])
    for k, day in enumerate(days):
        ax = axes[k // ncols, k % ncols]
        for other in days:
            if other != day:
                ax.plot(*data[other], color="0.8", lw=0.8)
        ax.plot(*data[day], color=f"C{k}", lw=1.5)
        ax.set_title(_day_label(day), fontsize=9)
    for k in range(len(days), nrows * ncols):
        axes[k // ncols, k % ncols].set_visible(False)
    for ax in axes[:, 0]:
        ax.set_ylabel(ylabel)
    for ax in axes[-1, :]:
        ax.set_xlabel(xlabel)
    fig.suptitle(title, fontsize=10)
    _save(fig, path)


def pv_loops(traces, ctx: Context, path: Path) -> None:
    _small_multiples(
        traces,
        lambda s: s["V"] / ML,
        lambda s: s["P"] / 1e3,
        "volume (ml)",
        "pressure (kPa)",
        f"{ctx.name}: pressure-volume loops{ctx.cite('Fig. 9a')}",
        path,
    )


def pressure_flow(traces, ctx: Context, path: Path) -> None:
    """Bladder pressure against flow through each traced void: the urethra's signature."""
    _small_multiples(
        traces,
        lambda s: s["Q"] / ML,
        lambda s: s["P"] / 1e3,
        "flow Q (ml/s)",
        "bladder pressure P (kPa)",
        f"{ctx.name}: pressure-flow, {ctx.urethra}",
        path,
        keep=lambda s: s["Q"] > 0.0,
    )


def urodynamics(traces, ctx: Context, path: Path) -> None:
    plt = _plt()
    fig, (ax_q, ax_p) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.09, top=0.93, hspace=0.08)
    days = sorted(traces)
    styles = ("-", "--", "-.", ":")
    for k, day in enumerate(days):
        void = [s for s in traces[day] if s["time"] >= -2.0]
        t = [s["time"] for s in void]
        style = {"color": f"C{k}", "ls": styles[k % len(styles)], "lw": 1.4}
        ax_q.plot(t, [s["Q"] / ML for s in void], label=_day_label(day), **style)
        ax_p.plot(t, [s["P"] / 1e3 for s in void], **style)
    ax_q.set(ylabel="flow (ml/s)")
    ax_q.set_title(f"{ctx.name}: urodynamic curves of traced voids{ctx.cite('Fig. 15')}")
    ax_p.set(ylabel="pressure (kPa)", xlabel="time since trigger (s)")
    ax_q.legend(fontsize=8)
    _save(fig, path)


def _four_week_targets(ctx: Context) -> list[dict]:
    """The target rows at 4 weeks that have both an experiment and a value of this run."""
    return [
        r
        for r in ctx.targets
        if r["when"] == "4 weeks" and r["experiment_mean"] is not None and r["this_run"] is not None
    ]


def model_vs_experiment(ctx: Context, path: Path) -> None:
    plt = _plt()
    rows = _four_week_targets(ctx)
    width = 2.3 * len(rows)
    fig, axes = plt.subplots(1, len(rows), figsize=(width, 3.9), squeeze=False)
    fig.subplots_adjust(left=0.6 / width, right=1 - 0.1 / width, bottom=0.1, top=0.8, wspace=0.6)
    for ax, r in zip(axes[0], rows, strict=True):
        ax.bar(0, r["experiment_mean"], yerr=r["experiment_sd"] or 0.0, color="0.6", capsize=3)
        if r["paper_model"] is None:
            ax.text(1, 0.02, "not\nreported", ha="center", va="bottom", fontsize=7,
                    transform=ax.get_xaxis_transform())  # fmt: skip
        else:
            ax.bar(1, r["paper_model"], color="white", edgecolor="C1", hatch="///")
        ax.bar(2, r["this_run"], color="C0")
        ax.set_xticks([0, 1, 2], ["exp.", "paper", "ours"], fontsize=8)
        ax.set_title(r["quantity"].partition(" (")[0], fontsize=8)
        ax.set_ylabel(r["quantity"], fontsize=8)
    title = (
        f"{ctx.name}, 4 weeks after obstruction: experiment (mean ± SD), the paper's model "
        f"(hatched: approximate, read from its text and figures) and this run{ctx.cite('Fig. 18')}"
    )
    fig.suptitle(wrap(title, fig, 9), fontsize=9)
    _save(fig, path)


#: Figure file -> (function, what it is drawn from)
FIGURES = {
    "radius.png": (radius, "rows"),
    "void_metrics.png": (void_metrics, "rows"),
    "smc_growth.png": (smc_growth, "rows"),
    "collagen.png": (collagen, "rows"),
    "pv_loop.png": (pv_loops, "traces"),
    "urodynamics.png": (urodynamics, "traces"),
    "pressure_flow.png": (pressure_flow, "traces"),
    "model_vs_experiment.png": (model_vs_experiment, "targets"),
}


#: What ``cmmg run`` draws (about a second after the run): the void metrics (the README's
#: figure: the paper's main result, Figs. 11c-d and 15), the radius (Fig. 11a) and, where the
#: run has a 4-week row, the comparison with the experiment (Fig. 18). ``cmmg figures DIR``
#: draws these and the rest: SMC growth, collagen, the traced voids' loops and curves, and
#: the clinical pictures.
KEY_FIGURES = ("void_metrics.png", "radius.png", "model_vs_experiment.png")
#: The clinical pictures of urodynamics_figures.
CLINICAL_FIGURES = ("uroflow.png", "pressure_flow_ics.png", "bladder_diary.png")


def jobs(rows, traces, ctx: Context, out: Path, names=None) -> list[tuple]:
    """The figures of ``names`` (all if None) a run has data for, as (file name, rows,
    traces, context, path)."""
    todo = []
    for name, (_, needs) in FIGURES.items():
        if names is not None and name not in names:
            continue
        if needs == "traces" and not traces:
            continue
        if needs == "targets" and not _four_week_targets(ctx):
            continue  # a run shorter than 4 weeks
        todo.append((name, rows, traces, ctx, Path(out) / name))
    return todo


def render(job: tuple) -> str:
    """Draw one figure of ``jobs``; returns its file name."""
    name, rows, traces, ctx, path = job
    function, needs = FIGURES[name]
    if needs == "rows":
        function(rows, ctx, path)
    elif needs == "traces":
        function(traces, ctx, path)
    else:
        function(ctx, path)
    return name


def run_figures(result, out: Path, pool=None, names=KEY_FIGURES) -> list[str]:
    """Write the PNG figures of ``names`` (every figure if None) of one run into ``out`` (in
    ``pool``, a process pool, if given); returns the file names written."""
    from .urodynamics_figures import urodynamics_figures  # uroflow, ICS nomogram, diary

    todo = jobs(result.rows, result.traces, context(result), out, names)
    clinical = names is None or any(n in names for n in CLINICAL_FIGURES)
    if pool is None:
        drawn = [render(job) for job in todo]
        return drawn + (urodynamics_figures(result, out) if clinical else [])
    later = pool.apply_async(urodynamics_figures, (result, out)) if clinical else None
    return list(pool.map(render, todo)) + (later.get() if later else [])


def compare_growth_laws(runs: dict[str, list[dict]], path: Path) -> None:
    """GF1-GF3 side by side (Figs. 16-17) from their cycles.csv rows."""
    plt = _plt()
    keys = [
        ("R_F_mm", "R_F (mm)", None),
        ("m_smc", "SMC mass density\nm_m (1, sham = 1)", None),
        ("void_volume_ml", "void volume (ml)", "void"),
        ("void_duration_s", "void duration (s)", "void"),
        ("P_max_Pa", "peak void\npressure (Pa)", "void"),
    ]
    fig, axes = plt.subplots(len(keys), 1, sharex=True, figsize=(7, 10))
    fig.subplots_adjust(left=0.14, right=0.97, bottom=0.05, top=0.96, hspace=0.12)
    n = len(runs)
    for k, (name, rows) in enumerate(runs.items()):
        # earlier runs wider, so that a run that coincides with a later one still shows
        style = {"lw": 1.0 + 1.5 * (n - 1 - k), "ms": 2.0 + 2.0 * (n - 1 - k), "alpha": 0.85}
        for ax, (key, label, phase) in zip(axes, keys, strict=True):
            _line(ax, rows, key, phase, label=name, color=f"C{k}", **style)
            ax.set_ylabel(label, fontsize=9)
    for ax in axes:
        ax.axvline(0.0, color="k", ls="--", lw=0.8)
        flat_limits(ax)
    axes[0].legend(fontsize=8)
    axes[0].set_title("growth hypotheses side by side (Figs. 16-17); dashed: obstruction")
    axes[-1].set_xlabel("tau (days after obstruction)")
    _save(fig, path)


def figures_from_directory(directory: str | Path, pool=None) -> list[str]:
    """Draw every figure of a finished run from its cycles.csv, traces.json and
    summary.json: the key ones ``cmmg run`` drew and the rest (or all again after a change
    to this module, without running the scenario)."""
    from types import SimpleNamespace

    from .files import read_cycles, read_json_object

    directory = Path(directory)
    for name in ("cycles.csv", "summary.json", "traces.json"):
        if not (directory / name).exists():
            raise FileNotFoundError(f"{directory} is not a result directory of cmmg run: no {name}")
    summary = read_json_object(directory / "summary.json")
    result = SimpleNamespace(
        rows=read_cycles(directory / "cycles.csv"),
        traces=_traces(read_json_object(directory / "traces.json"), directory / "traces.json"),
        scenario=_scenario(summary, directory / "summary.json"),
        values=summary.get("parameters"),
        data=summary.get("data"),
    )
    return run_figures(result, directory, pool, names=None)


def _scenario(summary: dict, path: Path):
    """The Scenario a summary.json records; ResultFileError naming ``path`` if it does not."""
    from ..scenario import Scenario
    from .files import ResultFileError

    fields = summary.get("scenario")
    if not isinstance(fields, dict):
        raise ResultFileError(f"{path}: damaged, no scenario object")
    try:
        return Scenario(**fields)
    except (TypeError, ValueError) as err:
        raise ResultFileError(f"{path}: damaged scenario ({err})") from None


def _traces(traces: dict, path: Path) -> dict[float, list[dict]]:
    """Traces by day (days as numbers), each a list of samples; ResultFileError naming
    ``path`` otherwise."""
    from .files import ResultFileError

    try:
        by_day = {float(day): trace for day, trace in traces.items()}
    except ValueError as err:
        raise ResultFileError(f"{path}: damaged, a key is not a day ({err})") from None
    for day, trace in by_day.items():
        if not (isinstance(trace, list) and all(isinstance(s, dict) for s in trace)):
            raise ResultFileError(
                f"{path}: damaged, the trace of day {day:g} is not a list of samples"
            )
    return by_day


def _worker_start() -> None:
    """A figure worker: matplotlib imported before the run needs it; the signals are the
    parent's to handle (it ends the pool), so a Ctrl-C prints nothing here.

    The worker leaves the parent's process group: a SIGTERM to the group (what timeout,
    Slurm and systemd send) killed workers at any moment, one of them now and then while it
    held the pool's task queue lock, and the parent's Pool.terminate then waited for that
    lock for ever (2 of 8 tries of ``cmmg figures``). Only the parent ends the workers now,
    and the kernel kills a worker whose parent is gone (PR_SET_PDEATHSIG), so a parent
    killed outright leaves none behind."""
    import os
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    os.setpgid(0, 0)
    _die_with_parent()
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
    _plt().figure()  # the first figure loads the Agg backend and the fonts


def _die_with_parent() -> None:
    """SIGKILL to this process when its parent ends (Linux prctl PR_SET_PDEATHSIG)."""
    import ctypes
    import ctypes.util
    import os
    import signal

    PR_SET_PDEATHSIG = 1  # linux/prctl.h
    name = ctypes.util.find_library("c")
    if name is None:
        return
    ctypes.CDLL(name, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    if os.getppid() == 1:  # the parent was gone before the request was made
        os._exit(1)


def worker_pool(processes: int = 2):
    """A process pool that has imported matplotlib: start it before a run, pass it to
    ``run_figures`` after it, and the import and the drawing overlap with other work."""
    import multiprocessing
    import signal

    mask = {signal.SIGINT, signal.SIGTERM}
    old = signal.pthread_sigmask(signal.SIG_BLOCK, mask)  # the workers start with them blocked
    try:
        return multiprocessing.get_context("fork").Pool(processes, initializer=_worker_start)
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
