"""Couple CMMGBladder.fmu to a urethra FMU by hand with fmpy (Gauss-Seidel), one sham void.

python examples/coupled_urethra.py results/fmu/CMMGBladder.fmu results/fmu/PURRUrethra.fmu
(build both first: cmmg build --out results/fmu)
"""

import sys
from pathlib import Path

if len(sys.argv) != 3 or not all(Path(p).is_file() for p in sys.argv[1:]):
    print(__doc__.strip(), file=sys.stderr)
    sys.exit(2)

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


def instance(path, name):
    md = read_model_description(path)
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=extract(path),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName=name,
    )
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


bladder, b = instance(sys.argv[1], "bladder")
urethra, u = instance(sys.argv[2], "urethra")
bladder.setBoolean([b["external_outlet"]], [True])  # outflow = the Q_out input
# start just below the trigger; P_c is the outlet's opening pressure (leak and re-arm logic)
bladder.setReal([b["V_start"], b["P_c"]], [0.85e-6, 1450.0])
bladder.exitInitializationMode()
urethra.exitInitializationMode()

t, h = 0.0, 0.01  # s, coupling step during an episode
while bladder.getInteger([b["cycle_count"]])[0] == 0:
    phase = bladder.getInteger([b["phase"]])[0]
    P, t_next = bladder.getReal([b["P"], b["t_next_event"]])
    urethra.setReal([u["P"]], [P])  # bladder pressure -> urethra
    Q = urethra.getReal([u["Q"]])[0] if phase in (1, 2, 3) else 0.0  # episode: couple
    bladder.setReal([b["Q_out"]], [Q])  # urethra flow -> bladder
    step = h if phase in (1, 2, 3) else t_next - t  # filling: jump to the trigger
    bladder.doStep(t, step)
    urethra.doStep(t, step)
    t += step

names = ["volume", "residual", "duration", "Q_max", "P_max"]
values = bladder.getReal([b[f"last_void.{n}"] for n in names])
print(", ".join(f"{n} = {v:.6g}" for n, v in zip(names, values, strict=True)), "(SI units)")
for fmu in (bladder, urethra):
    fmu.terminate()
    fmu.freeInstance()
