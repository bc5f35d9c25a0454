"""Cost of one sham micturition cycle through CMMGBladder.fmu and fmpy (medians of repeats).

    python benchmarks/sham_cycle.py [--repeats 7]

Three ways a host drives one full cycle (fill from the residual, void, relax):
  day     one doStep of a whole day
  coarse  10 s steps while filling, 10 ms steps through the void (what a plotting host does)
  inproc  the same cycle with the physics called in-process, without FMI (reference)
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from cmmg_fmu.parameters import bladder_from_values, get, inputs_from_values, settings_from_values
from cmmg_fmu.physics.micturition import Micturition
from fmu_build import build_fmu

DAY = 87000.0  # s: the first sham trigger is at 86400 s (V_F - V_res = 0.84 ml at 0.84 ml/day)


def fmu_cycle(md, unzip: str, fine_void: bool) -> float:
    vr = {v.name: v.valueReference for v in md.modelVariables}
    t0 = time.perf_counter()
    slave = FMU2Slave(
        guid=md.guid,
        unzipDirectory=unzip,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="bench",
    )
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    t = 0.0
    if not fine_void:
        slave.doStep(t, DAY)
    else:
        while t < DAY:
            phase = slave.getInteger([vr["phase"]])[0]
            count = slave.getInteger([vr["cycle_count"]])[0]
            if count == 1 and phase == 0:
                break
            h = 0.01 if phase != 0 or t > 86390.0 else 10.0
            slave.doStep(t, h)
            t += h
    assert slave.getInteger([vr["cycle_count"]])[0] == 1
    slave.terminate()
    slave.freeInstance()
    return time.perf_counter() - t0


def inproc_cycle() -> float:
    v = get("sham").values()
    t0 = time.perf_counter()
    c = Micturition(
        bladder_from_values(v), inputs_from_values(v), settings_from_values(v), V_start=v["V_start"]
    )
    c.advance(DAY)
    assert c.state.cycle_count == 1
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        fmu = build_fmu(Path(tmp))
        md = read_model_description(str(fmu))
        unzip = extract(str(fmu), unzipdir=str(Path(tmp) / "unzipped"))
        fmu_cycle(md, unzip, False)  # warm-up: first import of the physics in the FMU
        runs = {
            "day (1 doStep, incl. instantiate)": [
                fmu_cycle(md, unzip, False) for _ in range(args.repeats)
            ],
            "coarse/fine (10 s / 10 ms steps)": [
                fmu_cycle(md, unzip, True) for _ in range(args.repeats)
            ],
            "in-process physics, no FMI": [inproc_cycle() for _ in range(args.repeats)],
        }
    reference = statistics.median(runs["in-process physics, no FMI"])
    print(f"one sham cycle, median of {args.repeats} runs")
    for name, times in runs.items():
        med = statistics.median(times)
        print(f"  {name:<36} {med * 1e3:8.2f} ms   x{med / reference:5.2f} of in-process")


if __name__ == "__main__":
    main()
