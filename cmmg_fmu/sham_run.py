"""Drive CMMGBladder.fmu through sham cycles with fmpy and report them against Table 2."""

from __future__ import annotations

import csv
import json
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

ML = 1e-6
COARSE, FINE = 10.0, 0.05  # s: host steps while filling / during a void

#: Sham column of MODEL_NOTES' target table: (experiment mean, SD, SI->display, unit).
SHAM_TARGETS = {
    "volume": (0.84, 0.03, 1e6, "ml"),
    "residual": (0.02, 0.008, 1e6, "ml"),
    "duration": (12.0, 0.4, 1.0, "s"),
    "P_max": (3900.0, 220.0, 1.0, "Pa"),
    "P_fill_max": (300.0, 80.0, 1.0, "Pa"),
}
TRACE = ("P", "Q", "V", "S", "lambda_m", "phase")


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
    md = read_model_description(str(fmu_path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzip = extract(str(fmu_path))
    slave = FMU2Slave(
        guid=md.guid,
        unzipDirectory=unzip,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="sham",
    )
    try:
        slave.instantiate()
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        trace_vrs = [vr[n] for n in TRACE]
        void_names = [v.name for v in md.modelVariables if v.name.startswith("last_void.")]
        t, t_end, voids, trace = 0.0, days * 86400.0, [], []
        count = 0
        phase = 0
        while t < t_end:
            h = FINE if phase != 0 else COARSE
            saved = slave.getFMUstate()
            slave.doStep(t, h)
            phase, new_count = slave.getInteger([vr["phase"], vr["cycle_count"]])
            if h == COARSE and (phase != 0 or new_count > count):
                slave.setFMUstate(saved)
                h = FINE
                slave.doStep(t, h)
                phase = slave.getInteger([vr["phase"]])[0]
            slave.freeFMUstate(saved)
            t += h
            values = slave.getReal(trace_vrs[:-1]) + slave.getInteger(trace_vrs[-1:])
            trace.append({"time": t, **dict(zip(TRACE, values, strict=True))})
            new_count = slave.getInteger([vr["cycle_count"]])[0]
            if new_count > count:
                count = new_count
                metrics = slave.getReal([vr[n] for n in void_names])
                voids.append(
                    {n.split(".", 1)[1]: x for n, x in zip(void_names, metrics, strict=True)}
                )
        slave.terminate()
    finally:
        slave.freeInstance()
        shutil.rmtree(unzip, ignore_errors=True)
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
    out_dir = Path(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".sham-", dir=out_dir.parent))
    _write_csv(tmp / "trace.csv", run.trace)
    _write_csv(tmp / "voids.csv", run.voids)
    rows = target_table(run.voids[-1]) if run.voids else []
    (tmp / "summary.json").write_text(
        json.dumps({"targets": rows, "voids": len(run.voids)}, indent=2)
    )
    _plot(run, tmp / "sham.png")
    if out_dir.exists():
        backup = out_dir.with_name(out_dir.name + ".previous")
        shutil.rmtree(backup, ignore_errors=True)
        os.replace(out_dir, backup)
    os.replace(tmp, out_dir)


def _write_csv(path: Path, rows: list[dict]) -> None:
    if not rows:
        path.write_text("")
        return
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def _plot(run: ShamRun, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_pv, ax_t) = plt.subplots(1, 2, figsize=(11, 4.5))
    V = [r["V"] / ML for r in run.trace]
    P = [r["P"] / 1e3 for r in run.trace]
    ax_pv.plot(V, P)
    ax_pv.set(xlabel="volume (ml)", ylabel="pressure (kPa)", title="pressure-volume loop (Fig. 9a)")
    last = run.voids[-1]["t_trigger"] if run.voids else 0.0
    window = [r for r in run.trace if last - 2.0 <= r["time"] <= last + 25.0]
    ts = [r["time"] - last for r in window]
    ax_t.plot(ts, [r["P"] / 1e3 for r in window], label="P (kPa)")
    ax_t.plot(ts, [r["Q"] / ML * 10 for r in window], label="Q (0.1 ml/s)")
    ax_t.plot(ts, [r["V"] / ML for r in window], label="V (ml)")
    ax_t.plot(ts, [r["S"] for r in window], label="S")
    ax_t.set(xlabel="time since trigger (s)", title="last sham void (Fig. 15)")
    ax_t.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
