"""Drive CMMGBladder.fmu through sham cycles with fmpy and report them against Table 2."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from ..cosim.host import FMUHost
from ..results.files import atomic_directory, write_csv

ML = 1e-6
COARSE, FINE = 10.0, 0.05  # s: host steps while filling / during a void

#: Sham column of the target table (Table 2): (experiment mean, SD, SI->display, unit).
SHAM_TARGETS = {
    "volume": (0.84, 0.03, 1e6, "ml"),
    "residual": (0.02, 0.008, 1e6, "ml"),
    "duration": (12.0, 0.4, 1.0, "s"),
    "P_max": (3900.0, 220.0, 1.0, "Pa"),
    "P_fill_max": (300.0, 80.0, 1.0, "Pa"),
}
TRACE = ("P", "Q", "V", "S", "lambda_m")


@dataclass
class ShamRun:
    """Time series (sampled finely during voids) and per-void metrics of a sham run."""

    trace: list[dict]
    voids: list[dict]


def run_sham(fmu_path: Path, days: float = 3.0) -> ShamRun:
    """Step the FMU coarsely while filling and finely through each void.

    When a coarse step would enter a contraction the host rolls back with
    getFMUstate/setFMUstate and redoes that interval at the fine step.
    """
    host = FMUHost(fmu_path, instance_name="sham")
    try:
        host.start({})
        void_names = [v.name for v in host.md.modelVariables if v.name.startswith("last_void.")]
        voids, trace, count, phase = [], [], 0, 0
        while host.t < days * 86400.0:
            h = FINE if phase != 0 else COARSE
            saved = host.save()
            host.step(h)
            phase, new_count = host.get_int("phase"), host.get_int("cycle_count")
            if h == COARSE and (phase != 0 or new_count > count):
                host.restore(saved)
                host.step(FINE)
                phase, new_count = host.get_int("phase"), host.get_int("cycle_count")
            host.free_state(saved)
            trace.append({"time": host.t, **host.get(TRACE), "phase": phase})
            if new_count > count:
                count = new_count
                metrics = host.get(void_names)
                voids.append({n.split(".", 1)[1]: x for n, x in metrics.items()})
    finally:
        host.close()
    return ShamRun(trace, voids)


def target_table(void: dict) -> list[dict]:
    """Rows of (quantity, experiment, model, inside the SD band) for one void."""
    rows = []
    for key, (mean, sd, factor, unit) in SHAM_TARGETS.items():
        value = void[key] * factor
        rows.append(
            {
                "quantity": f"{key} ({unit})",
                "experiment_mean": mean,
                "experiment_sd": sd,
                "model": value,
                "inside_sd": abs(value - mean) <= sd,
            }
        )
    return rows


def write_report(run: ShamRun, out_dir: Path) -> None:
    """Write trace.csv, voids.csv, summary.json and sham.png into ``out_dir`` atomically."""
    with atomic_directory(out_dir) as tmp:
        write_csv(tmp / "trace.csv", run.trace)
        write_csv(tmp / "voids.csv", run.voids)
        rows = target_table(run.voids[-1]) if run.voids else []
        summary = {"targets": rows, "voids": len(run.voids)}
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2))
        _plot(run, tmp / "sham.png")


def _plot(run: ShamRun, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(11, 5))
    grid = fig.add_gridspec(3, 2, left=0.07, right=0.98, bottom=0.1, top=0.93, wspace=0.25,
                            hspace=0.12)  # fmt: skip
    ax_pv = fig.add_subplot(grid[:, 0])
    V = [r["V"] / ML for r in run.trace]
    P = [r["P"] / 1e3 for r in run.trace]
    ax_pv.plot(V, P)
    ax_pv.set(xlabel="volume (ml)", ylabel="pressure (kPa)", title="pressure-volume loop (Fig. 9a)")
    last = run.voids[-1]["t_trigger"] if run.voids else 0.0
    window = [r for r in run.trace if last - 2.0 <= r["time"] <= last + 25.0]
    ts = [r["time"] - last for r in window]
    # one quantity per panel, each on its own labelled axis
    panels = (
        ("P", 1e3, "pressure P (kPa)"),
        ("Q", ML, "flow Q (ml/s)"),
        ("V", ML, "volume V (ml)"),
    )
    axes = []
    for i, (key, unit, label) in enumerate(panels):
        ax = fig.add_subplot(grid[i, 1], sharex=axes[0] if axes else None)
        ax.plot(ts, [r[key] / unit for r in window], color=f"C{i}")
        ax.set_ylabel(label, fontsize=8)
        axes.append(ax)
    for ax in axes[:-1]:
        ax.tick_params(labelbottom=False)
    axes[0].set_title("last sham void (Fig. 15)")
    axes[-1].set_xlabel("time since trigger (s)")
    fig.savefig(path, dpi=120)
    plt.close(fig)
