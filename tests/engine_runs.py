"""Runs of our FMUs in fmpy and libcosim, for tests/fresh_interpreter.py (never imported by a
test: each command runs in its own fresh interpreter, without cmmg_fmu on the path).

    python engine_runs.py COMMAND ARGS...   prints one JSON line

Floats go through JSON as repr, so they come back bit for bit.
"""

from __future__ import annotations

import gc
import importlib.machinery
import json
import sys
import time
import types
from pathlib import Path

from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave

NS = 1_000_000_000  # libcosim counts time in integer nanoseconds


def host_modules() -> dict:
    """What this host has of our package and of pythonfmu, at the end of a run."""
    return {
        "cmmg_fmu_imported": "cmmg_fmu" in sys.modules,
        "pythonfmu_imported": "pythonfmu" in sys.modules,
        # on sys.path at all (whatever sys.modules holds)
        "cmmg_fmu_importable": importlib.machinery.PathFinder.find_spec("cmmg_fmu") is not None,
    }


def _starts(fmu: str) -> dict:
    md = read_model_description(fmu)
    return {v.name: v.start for v in md.modelVariables if v.start is not None}


def simulate_all(directory: str, *names: str) -> dict:
    """fmpy.simulate_fmu on each FMU in turn (each run deletes its unzip directory)."""
    runs = {}
    for name in names:
        fmu = str(Path(directory) / f"{name}.fmu")
        starts = _starts(fmu)
        start_values = {}
        if "P" in starts:  # a urethra: a pressure 1 kPa above its opening pressure
            opening = next(k for k in ("P_c", "p_muo", "p_open") if k in starts)
            start_values["P"] = float(starts[opening]) + 1000.0
        result = simulate_fmu(fmu, stop_time=100.0, output_interval=10.0, start_values=start_values)
        runs[name] = {
            "starts": starts,
            "start_values": start_values,
            "columns": {k: result[k].tolist() for k in result.dtype.names},
        }
    return {"runs": runs, "host_modules": host_modules()}


def foreign_host(directory: str) -> dict:
    """A host that already has an unrelated ``cmmg_fmu`` (and ``pythonfmu``) imported."""
    foreign = types.ModuleType("cmmg_fmu")
    foreign.__version__ = "not ours"
    sys.modules["cmmg_fmu"] = foreign
    sys.modules["pythonfmu"] = types.ModuleType("pythonfmu")
    result = simulate_all(directory, "CMMGBladder", "LinearUrethra")
    result["still_foreign"] = sys.modules["cmmg_fmu"] is foreign
    return result


def provenance(fmu: str) -> dict:
    """Where the running slave's modules come from: files of each module of its package."""
    md = read_model_description(fmu)
    unzipped = extract(fmu)
    slave = FMU2Slave(
        guid=md.guid,
        unzipDirectory=unzipped,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="provenance",
    )
    slave.instantiate()
    entry = (Path(unzipped) / "resources" / "slavemodule.txt").read_text().strip()
    package = entry.removesuffix("_slave")
    files = {
        name: getattr(module, "__file__", None)
        for name, module in list(sys.modules.items())
        if name == entry or name == package or name.startswith(f"{package}.")
    }
    cls = getattr(sys.modules[entry], md.coSimulation.modelIdentifier)
    slave.freeInstance()
    return {
        "unzipped": str(Path(unzipped).resolve()),
        "entry": entry,
        "package": package,
        "files": files,
        "mro_modules": [c.__module__ for c in cls.__mro__],
        "host_modules": host_modules(),
    }


def entry_references(fmu: str, n: str) -> dict:
    """After n instantiations: the reference count of the entry module's dict and how many
    objects refer to it (pythonfmu releases one reference per instantiation it never took;
    fmu_build's entry script makes up for it)."""
    import gc

    md = read_model_description(fmu)
    unzipped = extract(fmu)
    for i in range(int(n)):
        slave = FMU2Slave(
            guid=md.guid,
            unzipDirectory=unzipped,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=f"instance{i}",
        )
        slave.instantiate()
        slave.freeInstance()
    entry = (Path(unzipped) / "resources" / "slavemodule.txt").read_text().strip()
    module = sys.modules[entry]
    # no local name holds the dict: getrefcount's argument is the only reference added
    return {
        "refcount": sys.getrefcount(module.__dict__) - 1,
        "referrers": len(gc.get_referrers(module.__dict__)),
        "host_modules": host_modules(),
    }


def _last_void_names(md) -> list[str]:
    return [v.name for v in md.modelVariables if v.name.startswith("last_void.")]


def fmpy_steps(fmu: str, h: float, t_end: float, v_start: float | None = None) -> dict:
    """The bladder alone in fmpy at fixed steps h up to t_end (doStep at k h, k = 0, 1, ...)."""
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(
        guid=md.guid,
        unzipDirectory=extract(fmu),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="bladder",
    )
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    if v_start is not None:
        slave.setReal([vr["V_start"]], [v_start])
    slave.exitInitializationMode()
    n = round(t_end / h)
    started = time.perf_counter()
    for k in range(n):
        slave.doStep(k * h, h)
    seconds = time.perf_counter() - started
    names = _last_void_names(md)
    out = dict(zip(names, slave.getReal([vr[n] for n in names]), strict=True))
    out["cycle_count"] = slave.getInteger([vr["cycle_count"]])[0]
    slave.terminate()
    slave.freeInstance()
    return {"last": out, "seconds": seconds, "host_modules": host_modules()}


def fmpy3_steps(fmu: str, h: float, t_end: float, early_return: bool) -> dict:
    """The FMI 3.0 bladder alone in fmpy: doStep at k h, k = 0, 1, ..., up to t_end; with
    early return allowed each doStep starts where the last one ended. Returns the last void,
    the number of doSteps and the time at which each void was first seen (cycle_count
    grew)."""
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU3Slave(
        guid=md.guid,
        unzipDirectory=extract(fmu),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="bladder",
    )
    slave.instantiate(earlyReturnAllowed=early_return)
    slave.enterInitializationMode(startTime=0.0)
    slave.exitInitializationMode()
    t, steps, seen, count, early = 0.0, 0, [], 0, []
    while t < t_end:
        start = t if early_return else steps * h
        size = min(h, t_end - start)
        _, _, returned_early, t = slave.doStep(start, size)
        early.append(returned_early)
        steps += 1
        (now,) = slave.getInt32([vr["cycle_count"]])
        if now != count:
            seen.append(t)
            count = now
    names = _last_void_names(md)
    out = dict(zip(names, slave.getFloat64([vr[n] for n in names]), strict=True))
    out["cycle_count"] = count
    slave.terminate()
    slave.freeInstance()
    return {
        "last": out,
        "steps": steps,
        "seen": seen,
        "early_returns": sum(early),
        "host_modules": host_modules(),
    }


def _libcosim():
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.ERROR)


def _libcosim_finish(execution, observer, index: int, md, extra: dict) -> dict:
    """Read the bladder's last void through a last-value observer added for the last step.

    A last-value observer reads every variable at every step (2 days at 1 s: 23 s against
    1 s without); reading changes nothing in our FMU, so it can join for the last step."""
    vr = {v.name: v.valueReference for v in md.modelVariables}
    names = _last_void_names(md)
    out = dict(zip(names, observer.last_real_values(index, [vr[n] for n in names]), strict=True))
    out["cycle_count"] = observer.last_integer_values(index, [vr["cycle_count"]])[0]
    (outlet,) = observer.last_boolean_values(index, [vr["external_outlet"]])
    return {"last": out, "external_outlet": bool(outlet), **extra}


def _run(execution, h: float, t_end: float):
    """Step to t_end; a last-value observer joins for the last step. Returns (observer, s)."""
    from libcosimpy.CosimObserver import CosimObserver

    n = round(t_end / h)
    started = time.perf_counter()
    assert execution.step(n - 1), "libcosim step failed"
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    assert execution.step(1), "libcosim step failed"
    return observer, time.perf_counter() - started


def libcosim_alone(fmu: str, h: float, t_end: float) -> dict:
    """The bladder alone in libcosim at a fixed step h."""
    _libcosim()
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimSlave import CosimLocalSlave

    execution = CosimExecution.from_step_size(round(h * NS))
    slave = CosimLocalSlave(fmu_path=fmu, instance_name="bladder")
    index = execution.add_local_slave(slave)
    observer, seconds = _run(execution, h, t_end)
    result = _libcosim_finish(execution, observer, index, read_model_description(fmu), {})
    result |= {"seconds": seconds, "host_modules": host_modules()}
    # Destroy the execution before the observer and slave it points to: left to the
    # interpreter's exit, the order is arbitrary and glibc reported heap corruption.
    del execution
    gc.collect()
    return result


def libcosim_ssp(ssp: str, bladder_fmu: str, h: float, t_end: float) -> dict:
    """An SSP package through CosimExecution.from_ssp_file at a fixed step h."""
    _libcosim()
    from libcosimpy.CosimExecution import CosimExecution

    execution = CosimExecution.from_ssp_file(ssp, step_size=round(h * NS))
    index = execution.slave_index_from_instance_name("bladder")
    observer, seconds = _run(execution, h, t_end)
    result = _libcosim_finish(execution, observer, index, read_model_description(bladder_fmu), {})
    result |= {"seconds": seconds, "host_modules": host_modules()}
    del execution
    gc.collect()
    return result


def libcosim_ssp_own_step(ssp: str, n: int) -> dict:
    """An SSP package through CosimExecution.from_ssp_file without a step: libcosim takes it
    from the package's DefaultExperiment annotation. n steps; the time reached, in ns."""
    _libcosim()
    from libcosimpy.CosimExecution import CosimExecution

    execution = CosimExecution.from_ssp_file(ssp)
    assert execution.step(n), "libcosim step failed"
    result = {"current_time_ns": execution.status().current_time, "host_modules": host_modules()}
    del execution
    gc.collect()
    return result


def libcosim_api(bladder_fmu: str, urethra_fmu: str, h: float, t_end: float, v_start: float):
    """The bladder and a urethra connected with libcosim's API: P -> P, Q -> Q_out."""
    _libcosim()
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimSlave import CosimLocalSlave

    bladder_md = read_model_description(bladder_fmu)
    urethra_md = read_model_description(urethra_fmu)
    b_vr = {v.name: v.valueReference for v in bladder_md.modelVariables}
    u_vr = {v.name: v.valueReference for v in urethra_md.modelVariables}
    execution = CosimExecution.from_step_size(round(h * NS))
    slaves = [
        CosimLocalSlave(fmu_path=bladder_fmu, instance_name="bladder"),
        CosimLocalSlave(fmu_path=urethra_fmu, instance_name="urethra"),
    ]
    b, u = (execution.add_local_slave(s) for s in slaves)
    # connect_* return the C status (0 = success), *_initial_value a bool (libcosimpy 0.0.6)
    assert execution.connect_real_variables(b, b_vr["P"], u, u_vr["P"]) == 0
    assert execution.connect_real_variables(u, u_vr["Q"], b, b_vr["Q_out"]) == 0
    assert execution.boolean_initial_value(b, b_vr["external_outlet"], True)
    assert execution.real_initial_value(b, b_vr["V_start"], v_start)
    observer, seconds = _run(execution, h, t_end)
    result = _libcosim_finish(execution, observer, b, bladder_md, {})
    result |= {"seconds": seconds, "host_modules": host_modules()}
    del execution
    gc.collect()
    return result


COMMANDS = {
    "simulate-all": lambda d, *names: simulate_all(d, *names),
    "foreign-host": foreign_host,
    "provenance": provenance,
    "entry-references": entry_references,
    "fmpy-steps": lambda f, h, t, v=None: fmpy_steps(
        f, float(h), float(t), None if v is None else float(v)
    ),
    "fmpy3-steps": lambda f, h, t, e: fmpy3_steps(f, float(h), float(t), e == "early"),
    "libcosim-alone": lambda f, h, t: libcosim_alone(f, float(h), float(t)),
    "libcosim-ssp": lambda s, f, h, t: libcosim_ssp(s, f, float(h), float(t)),
    "libcosim-ssp-own-step": lambda s, n: libcosim_ssp_own_step(s, int(n)),
    "libcosim-api": lambda b, u, h, t, v: libcosim_api(b, u, float(h), float(t), float(v)),
}


if __name__ == "__main__":
    command, *arguments = sys.argv[1:]
    print(json.dumps(COMMANDS[command](*arguments)))
