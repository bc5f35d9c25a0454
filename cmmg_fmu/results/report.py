"""What a G&R run reached: the target table (Table 2), the timeline (Section 4.2), void look-ups."""

from __future__ import annotations

import math

#: The target table (Table 2, the paper's model values):
#: key -> (label, sham mean, sd, paper sham, BOO mean, sd, paper BOO)
TARGETS = {
    "void_volume_ml": ("void volume (ml)", 0.84, 0.03, 0.84, 0.82, 0.12, 0.84),
    "residual_volume_ml": ("residual volume (ml)", 0.02, 0.008, 0.02, 1.2, 0.23, 1.18),
    "void_duration_s": ("void duration (s)", 12.0, 0.4, 12.0, 45.0, 5.0, 45.0),
    "P_fill_max_Pa": ("max filling pressure (Pa)", 300.0, 80.0, None, 280.0, 70.0, None),
    "P_max_Pa": ("max void pressure (Pa)", 3900.0, 220.0, 3900.0, 8900.0, 640.0, 9000.0),
    "mass_g": ("bladder mass (g)", 0.11, 0.005, None, 0.35, 0.041, 0.45),
    "R_F_mm": ("filled radius (mm)", 5.9, None, 6.0, None, None, 7.8),
}


#: What a leaky bladder that has not voided since the obstruction still has to report.
LEAKY_KEYS = ("mass_g", "R_F_mm")


def void_at(rows: list[dict], day: float, since: float = -math.inf) -> dict | None:
    """The first void at or after ``day`` (tau, days), else the last void before it; only
    voids after ``since`` count."""
    voids = [r for r in rows if r["phase"] == "void" and r["tau_days"] > since]
    later = [r for r in voids if r["tau_days"] >= day]
    if later:
        return later[0]
    return voids[-1] if voids else None


def target_table(rows: list[dict], obstructed: bool, data: dict | None = None) -> list[dict]:
    """The target table at tau = 0 (last void before it) and at 4 weeks, against the sham and
    BOO rats of Table 2; or, for a parameter set calibrated from a data file (``data``: the
    set's ``meta`` with its ``targets``), against that file's values (``data_table``)."""
    if data and data.get("targets"):
        return data_table(rows, obstructed, data)
    before = [r for r in rows if r["phase"] == "void" and r["tau_days"] <= 0.0]
    at0 = before[-1] if before else void_at(rows, 0.0)
    at28 = _four_weeks(rows, obstructed)
    table = []
    for key, (label, m0, sd0, p0, m4, sd4, p4) in TARGETS.items():
        if not obstructed:
            m4, sd4, p4 = m0, sd0, p0
        for when, row, mean, sd, paper in (
            ("tau = 0", at0, m0, sd0, p0),
            ("4 weeks", at28, m4, sd4, p4),
        ):
            value = None if row is None else row.get(key)
            inside = (
                None if (value is None or mean is None or sd is None) else (abs(value - mean) <= sd)
            )
            table.append(
                {
                    "quantity": label,
                    "when": when,
                    "experiment_mean": mean,
                    "experiment_sd": sd,
                    "paper_model": paper,
                    "this_run": value,
                    "tau_days": None if row is None else row.get("tau_days"),
                    "inside_band": inside,
                    # the day of the row really reported (the last void before tau = 0, the
                    # first on or after day 28, or the last one if the run is shorter)
                    "day": None if row is None else row.get("tau_days"),
                }
            )
    if obstructed:
        falls = flow_falls(rows)
        for key, label in (
            ("peak_flow_fall_at_4_weeks", "peak flow fall (1)"),
            ("mean_flow_fall_at_4_weeks", "mean flow fall (1)"),
        ):
            value = falls.get(key)
            table.append(
                {
                    "quantity": label,
                    "when": "4 weeks",
                    "experiment_mean": None,
                    "experiment_sd": None,
                    "paper_model": FLOW_FALL,
                    "this_run": value,
                    # the paper's "maximum flow rate ... ~75 %" is the peak-flow fall; the
                    # mean-flow fall is set by the two fitted durations (decision 32)
                    "inside_band": None
                    if value is None or key.startswith("mean")
                    else abs(value - FLOW_FALL) <= FLOW_FALL_BAND,
                }
            )
    return table


#: How far before day 28 a run may end and still report "4 weeks" (days): about one sham
#: void interval, so the row used is the last void of the fourth week.
FOUR_WEEKS_SLACK = 1.0


def data_table(rows: list[dict], obstructed: bool, data: dict) -> list[dict]:
    """A run against the data file its parameter set came from (issue 16).

    The run's value is the mean over the voids of a window that the table names: the days
    before the obstruction if there is one (the data describe the unobstructed bladder),
    else the whole run. Per-day quantities (voids and urine per 24 h) are counted over the
    window. Inside means within the data's stated band (low-high, or mean +- sd)."""
    t_lo = min((r["tau_days"] for r in rows), default=0.0)
    t_hi = max((r["tau_days"] for r in rows), default=0.0)
    if obstructed:
        start = -math.floor(-t_lo)  # the first whole day of the sham period
        window = (min(start, 0.0), 0.0)
    else:
        window = (math.floor(t_lo), math.ceil(t_hi - 1e-9))
    voids = [r for r in rows if r["phase"] == "void" and window[0] <= r["tau_days"] <= window[1]]
    days = window[1] - window[0]
    when = f"days {window[0]:g} to {window[1]:g} ({len(voids)} voids)"
    table = []
    for column, t in data["targets"].items():
        if column == "voids_per_day":
            value = len(voids) / days if days > 0 else None
        elif column == "urine_ml_per_day":
            value = sum(r["void_volume_ml"] for r in voids) / days if days > 0 else None
        elif voids and column in voids[0]:
            value = sum(r[column] for r in voids) / len(voids)
        else:
            value = None
        low, high = t.get("low"), t.get("high")
        inside = None if value is None or low is None or high is None else low <= value <= high
        table.append(
            {
                "quantity": t["label"],
                "when": when,
                "experiment_mean": t["mean"],
                "experiment_sd": None,
                "experiment_band": None if low is None else [low, high],
                "data_file": data.get("file"),
                "paper_model": None,
                "this_run": value,
                "inside_band": inside,
            }
        )
    return table


def experiment_text(row: dict) -> str:
    """The experimental value of a target-table row as text: mean +- sd or mean [low-high]."""
    if row["experiment_mean"] is None:
        return ""
    if row.get("experiment_band"):
        low, high = row["experiment_band"]
        return f"{row['experiment_mean']:.4g} [{low:.4g}-{high:.4g}]"
    return f"{row['experiment_mean']:g} +- {row['experiment_sd'] or 0:g}"


def _four_weeks(rows: list[dict], obstructed: bool) -> dict | None:
    """The 4-week row: a void after the obstruction, or the leaky state if none came; None
    for a run that ended before the fourth week did."""
    if not rows or rows[-1]["tau_days"] < 28.0 - FOUR_WEEKS_SLACK:
        return None
    if not obstructed:
        return void_at(rows, 28.0)
    row = void_at(rows, 28.0, since=0.0)
    if row is not None:
        return row
    leaky = [r for r in rows if r["tau_days"] >= 28.0] or rows[-1:]
    return {key: leaky[0][key] for key in LEAKY_KEYS} if leaky else None


def timeline(rows: list[dict], obstructed: bool = True) -> dict | None:
    """Section 4.2's milestones after tau = 0, beside what the paper reports; None for a run
    without obstruction (there is no 'after obstruction')."""
    if not obstructed:
        return None
    after = [r for r in rows if r["phase"] == "void" and r["tau_days"] > 0.0]
    sham = [r for r in rows if r["phase"] == "void" and r["tau_days"] <= 0.0]
    out = {
        "first_void_after_obstruction_day": after[0]["tau_days"] if after else None,
        "voiding_restored": bool(after),
        "void_volume_restored_day": restored_day(rows) if sham and after else None,
        "paper": {
            "void_volume_restored_day": 14.0,
            "duration_settled_day": 28.0,
            # Section 4.2.1: "the maximum flow rate decreases by approximately 75 %", the
            # peak-flow fall (docs/model.md, decision 32)
            "flow_fall": FLOW_FALL,
            "flow_fall_reading": "peak flow (decision 32)",
        },
    }
    out.update(flow_falls(rows))
    return out


RESTORED_FRACTION = 0.95  # a void of at least 95 % of the sham void volume counts as restored


#: Section 4.2.1's flow fall and the band we hold the peak-flow fall to (decision 32).
FLOW_FALL, FLOW_FALL_BAND = 0.75, 0.05


def flow_falls(rows: list[dict]) -> dict[str, float]:
    """Peak- and mean-flow falls of the 4-week void against the last sham void."""
    sham = [r for r in rows if r["phase"] == "void" and r["tau_days"] <= 0.0]
    at28 = _four_weeks(rows, True)  # None for a run that ended before the fourth week
    if not sham or at28 is None or "Q_max_ml_s" not in at28:  # no void since the obstruction
        return {}
    return {
        "peak_flow_fall_at_4_weeks": 1.0 - at28["Q_max_ml_s"] / sham[-1]["Q_max_ml_s"],
        "mean_flow_fall_at_4_weeks": 1.0 - at28["Q_mean_ml_s"] / sham[-1]["Q_mean_ml_s"],
    }


def restored_day(rows: list[dict], fraction: float = RESTORED_FRACTION) -> float:
    """First day after the obstruction with a void of at least ``fraction`` of the sham one."""
    sham = [r for r in rows if r["phase"] == "void" and r["tau_days"] <= 0.0]
    v0 = sham[-1]["void_volume_ml"]
    for r in rows:
        if r["phase"] == "void" and r["tau_days"] > 0.0 and r["void_volume_ml"] >= fraction * v0:
            return r["tau_days"]
    return float("inf")
