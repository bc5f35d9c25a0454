"""The pictures of clinical urodynamics for a run (issue 16): the uroflow curve, the
pressure-flow plot on the ICS nomogram and the frequency-volume chart (bladder diary).

The model's pressure is the detrusor pressure (no abdominal pressure), so the pressure-flow
plot shows Pdet against Q as a pressure-flow study would. The ICS zones are drawn from the
index definitions of cmmg_fmu.physics.urodynamics (BOOI 20 and 40, BCI 100 and 150): they are
criteria for human men, so a rat run is drawn at its own scale without them, saying so.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib import cm, colors  # noqa: E402

from ..physics.urodynamics import (  # noqa: E402
    BCI_FACTOR,
    BCI_LIMITS,
    BOOI_FACTOR,
    BOOI_LIMITS,
    CMH2O,
    from_samples,
)
from .figures import is_rat, number, wrap  # noqa: E402

ML = 1e-6
DAY_H = 24.0


def urodynamics_figures(result, out: Path) -> list[str]:
    """Write uroflow.png, pressure_flow_ics.png and bladder_diary.png where they apply: the
    first two need traced voids (or, for the nomogram, any void), the diary a day or more.
    Returns the file names written, as ``figures.render`` does."""
    rows = result.rows
    voids = [r for r in rows if r["phase"] == "void" and "P_det_Q_max_cmH2O" in r]
    written = []
    flows = _traced_voids(result.traces)
    if flows:
        written.append(_uroflow(flows, out / "uroflow.png"))
    if voids:
        obstructed = getattr(result.scenario, "obstruction", None) is not None
        label = "days since obstruction (tau)" if obstructed else "day of the run"
        rat = is_rat(result)
        written.append(_nomogram(voids, flows, out / "pressure_flow_ics.png", label, rat))
    span = max((r["tau_days"] for r in rows), default=0.0) - min(
        (r["tau_days"] for r in rows), default=0.0
    )
    if voids and span >= 1.0:
        written.append(_diary(voids, out / "bladder_diary.png"))
    return [p.name for p in written]


def _traced_voids(traces: dict) -> list[tuple[float, list[dict], dict]]:
    """(trace day, samples of the void from flow start, uroflow metrics) of each trace."""
    out = []
    for day, trace in sorted(traces.items()):
        samples = [s for s in trace if s["time"] >= 0.0]
        flowing = [i for i, s in enumerate(samples) if s["Q"] > 0.0]
        if not flowing:
            continue
        lo, hi = max(flowing[0] - 1, 0), min(flowing[-1] + 2, len(samples))
        void = samples[lo:hi]
        metrics = from_samples(
            [s["time"] for s in void], [s["Q"] for s in void], [s["P"] for s in void]
        )
        t0 = void[0]["time"] if flowing[0] == 0 else 0.5 * (void[0]["time"] + void[1]["time"])
        out.append((day, [dict(s, time=s["time"] - t0) for s in void], metrics))
    return out


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _uroflow(flows, path: Path) -> Path:
    """Q against time from the start of flow; Qmax a dot, Qave a dashed line over the
    flow time."""
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.12, top=0.92)
    for i, (day, void, m) in enumerate(flows):
        c = f"C{i % 10}"
        t = [s["time"] for s in void]
        ax.plot(t, [s["Q"] / ML for s in void], color=c, lw=1.5,
                label=f"tau = {day:g} d: Qmax {number(m['Q_max'] / ML)}, Qave "
                f"{number(m['Q_mean'] / ML)} ml/s, {number(m['volume'] / ML)} ml in "
                f"{number(m['duration'])} s")  # fmt: skip
        ax.plot([m["time_to_Q_max"]], [m["Q_max"] / ML], "o", color=c)
        ax.hlines(m["Q_mean"] / ML, 0.0, m["duration"], colors=c, linestyles="--", lw=1)
    ax.set(
        xlabel="time from the start of flow (s)",
        ylabel="flow rate Q (ml/s)",
        title="uroflow of traced voids (dot: Qmax; dashed: Qave over the flow time)",
    )
    ax.set_ylim(bottom=0.0)
    ax.set_xlim(left=0.0)
    ax.legend(fontsize=7)
    return _save(fig, path)


def _nomogram(voids, flows, path: Path, label: str, rat: bool) -> Path:
    """Pdet against Q on the ICS nomogram: every void's (Qmax, PdetQmax) a point coloured
    by the time since the obstruction, the traced voids as loops. For a rat, at the run's
    own scale and without the human zones."""
    fig, ax = plt.subplots(figsize=(7, 6))
    fig.subplots_adjust(left=0.11, right=0.98, bottom=0.09, top=0.9)
    if rat:
        q_top = 1.1 * max(r["Q_max_ml_s"] for r in voids)
        p_top = 1.1 * max(r["P_det_max_cmH2O"] for r in voids)
        title = ("pressure-flow of a rat (points: Qmax, PdetQmax; grey: traced voids); the "
                 "ICS nomogram's zones are criteria for men and are not drawn")  # fmt: skip
    else:
        q_top = max(25.0, 1.1 * max(r["Q_max_ml_s"] for r in voids))
        p_top = max(120.0, 1.1 * max(r["P_det_max_cmH2O"] for r in voids))
        title = "pressure-flow on the ICS nomogram (points: Qmax, PdetQmax; grey: traced voids)"
        _ics_zones(ax, q_top, p_top)
    for _day, void, _m in flows:
        ax.plot([s["Q"] / ML for s in void], [s["P"] / CMH2O for s in void], color="0.5",
                lw=0.8)  # fmt: skip
    taus = [r["tau_days"] for r in voids]
    norm = colors.Normalize(min(taus), max(max(taus), min(taus) + 1e-9))
    sc = ax.scatter([r["Q_max_ml_s"] for r in voids], [r["P_det_Q_max_cmH2O"] for r in voids],
                    c=taus, cmap=cm.viridis, norm=norm, s=14, zorder=3)  # fmt: skip
    fig.colorbar(sc, ax=ax, label=label)
    ax.set(
        xlim=(0.0, q_top),
        ylim=(0.0, p_top),
        xlabel="flow rate Q (ml/s)",
        ylabel="detrusor pressure Pdet (cmH2O)",
    )
    ax.set_title(wrap(title, fig, 9, share=0.7), fontsize=9)  # the colour bar takes the rest
    return _save(fig, path)


def _ics_zones(ax, q_top: float, p_top: float) -> None:
    """The ICS obstruction zones (BOOI) and contractility lines (BCI) of a nomogram."""
    q = [0.0, q_top]
    lo, hi = BOOI_LIMITS
    ax.fill_between(q, [hi + BOOI_FACTOR * x for x in q], p_top, color="tab:red", alpha=0.10)
    ax.fill_between(q, [lo + BOOI_FACTOR * x for x in q], [hi + BOOI_FACTOR * x for x in q],
                    color="tab:orange", alpha=0.10)  # fmt: skip
    ax.fill_between(q, 0.0, [lo + BOOI_FACTOR * x for x in q], color="tab:green", alpha=0.10)
    for limit in BOOI_LIMITS:
        ax.plot(q, [limit + BOOI_FACTOR * x for x in q], color="0.3", lw=1)
    for limit in BCI_LIMITS:
        ax.plot(q, [limit - BCI_FACTOR * x for x in q], color="0.3", lw=1, ls=":")
    ax.text(0.03 * q_top, 0.93 * p_top, "obstructed (BOOI > 40)", fontsize=8)
    ax.text(0.62 * q_top, lo + BOOI_FACTOR * 0.62 * q_top + 4, "equivocal", fontsize=8)
    ax.text(0.75 * q_top, 4, "unobstructed (BOOI < 20)", fontsize=8, ha="center")
    for limit in BCI_LIMITS:  # label each BCI line where it enters the plot
        y = min(limit - BCI_FACTOR * 1.0, 0.95 * p_top)
        ax.text((limit - y) / BCI_FACTOR + 0.3, y, f"BCI {limit:g}", fontsize=7, color="0.3")


def _day(tau: float) -> str:
    """A day to 0.1 d, without the "-0.0" of a day just before the obstruction."""
    return f"{round(tau, 1) + 0.0:g}"


def _diary(voids, path: Path) -> Path:
    """Frequency-volume chart: every void a bar at its clock time with its voided volume
    and the residual stacked on it (black), night hours shaded, voids and volume per day
    above each day; the first and (for longer runs) the last week."""
    first, last = voids[0]["tau_days"], voids[-1]["tau_days"]
    weeks = [(first, min(first + 7.0, last + 1e-9))]
    if last - first > 7.0:
        weeks.append((max(last - 7.0, first + 7.0), last + 1e-9))
    height = 3.4 * len(weeks)
    fig, axes = plt.subplots(len(weeks), 1, figsize=(10, height), squeeze=False)
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.35 / height, top=1 - 0.3 / height,
                        hspace=0.9 / 3.4)  # fmt: skip
    for ax, (a, b) in zip(axes[:, 0], weeks, strict=True):
        week = [r for r in voids if a <= r["tau_days"] <= b]
        # clock hours since the midnight before the first void of the window
        t0 = week[0]["tau_days"] * DAY_H - week[0]["clock_h"]
        x = [r["tau_days"] * DAY_H - t0 for r in week]
        vol = [r["void_volume_ml"] for r in week]
        res = [r["residual_volume_ml"] for r in week]
        top = max(v + r for v, r in zip(vol, res, strict=True))
        n_days = int(max(x) // DAY_H) + 1
        for d in range(n_days):  # nights 22:00-07:00
            ax.axvspan(d * DAY_H - 2.0, d * DAY_H + 7.0, color="0.92", lw=0)
            day = [v for xi, v in zip(x, vol, strict=True) if d * DAY_H <= xi < (d + 1) * DAY_H]
            voids_word = "void" if len(day) == 1 else "voids"
            ax.text((d + 0.5) * DAY_H, 1.08 * top,
                    f"{len(day)} {voids_word}\n{number(sum(day)) if day else 0} ml",
                    ha="center", va="center", fontsize=7)  # fmt: skip
        ax.bar(x, vol, width=0.6, color="C0", label="voided volume")
        ax.bar(x, res, width=0.6, bottom=vol, color="k", label="post-void residual")
        # each day labelled with its tau, the days of the data (tau -6 ... 0, 48 ... 55)
        first_day = round(t0 / DAY_H)
        ax.set_xticks([d * DAY_H for d in range(n_days + 1)])
        ax.set_xticklabels([f"tau {first_day + d} d" for d in range(n_days)] + [""], ha="left")
        ax.set_xticks([h for h in range(0, int(n_days * DAY_H) + 1, 6)], minor=True)
        ax.set(
            xlim=(-2.0, n_days * DAY_H + 2.0),  # no bar on the frame
            ylim=(0.0, 1.18 * top),
            ylabel="volume (ml)",
            title=f"bladder diary, tau = {_day(a)} to {_day(min(b, last))} d "
            "(bars at the clock time of each void; ticks every 6 h, night 22-7 h shaded)",
        )
        ax.title.set_fontsize(9)
        ax.legend(fontsize=7, loc="lower right")
    return _save(fig, path)
