"""Simulate CMMGBladder.fmu with fmpy: two days of a sham bladder under a diurnal inflow.

python examples/simulate_sham.py [PATH/TO/CMMGBladder.fmu] [OUT_DIR]
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from fmpy import simulate_fmu

fmu = sys.argv[1] if len(sys.argv) > 1 else "results/fmu/CMMGBladder.fmu"
out = Path(sys.argv[2] if len(sys.argv) > 2 else "results")
out.mkdir(parents=True, exist_ok=True)

day = 86400.0
t = np.linspace(0.0, 2 * day, 97)
q_in = 0.84e-6 / day * (1.0 + 0.5 * np.sin(2 * np.pi * t / day))  # m3/s, more by day
inflow = np.array(list(zip(t, q_in, strict=True)), dtype=[("time", float), ("Q_in", float)])

result = simulate_fmu(
    fmu, stop_time=2 * day, output_interval=2.0, input=inflow, output=["P", "Q", "V", "cycle_count"]
)

fig, axes = plt.subplots(3, 1, sharex=True, figsize=(8, 7))
hours = result["time"] / 3600.0
for ax, name, scale, label in [
    (axes[0], "P", 1e-3, "pressure P (kPa)"),
    (axes[1], "Q", 1e6, "outflow Q (ml/s)"),
    (axes[2], "V", 1e6, "volume V (ml)"),
]:
    ax.plot(hours, result[name] * scale)
    ax.set_ylabel(label)
axes[-1].set_xlabel("time (h)")
fig.suptitle(f"CMMGBladder.fmu, sham, diurnal inflow: {result['cycle_count'][-1]} voids")
fig.tight_layout()
fig.savefig(out / "sham_fmpy.png", dpi=120)
print(f"{result['cycle_count'][-1]} voids; figure written to {out / 'sham_fmpy.png'}")
