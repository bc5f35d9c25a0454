"""Ctrl-C and SIGTERM stop a command cleanly: one line, 128 + signal, the FMU never sees them.

benchmarks/interrupts.py signals many real runs at random moments; these are a handful.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from cmmg_fmu.cosim.host import FMUHost
from cmmg_fmu.cosim.inprocess import InProcessHost

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "boo_gf1.toml"
BAR = re.compile(r"^\S+:\s+\d+%\|")
DAY = 86400.0
#: a step of 2000 sham days, about 0.5 s with the compiled kernel: a signal 0.05 s in lands
#: inside it
LONG_STEP = 2000 * DAY


@pytest.mark.parametrize("kind", ["fmu", "in-process"])
def test_a_signal_during_do_step_waits_until_the_step_returns(bladder_fmu, kind):
    """Without the hold-back, Python's KeyboardInterrupt surfaces inside the slave's do_step:
    through the FMU pythonfmu reports it as fmi2Fatal and the instance is lost; in-process
    the slave is left half-updated. The test process gets Python's own SIGINT handler first,
    as a console process has it (a pytest-xdist worker ignores SIGINT, and the hold-back
    then rightly ignores it too)."""
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    host = FMUHost(bladder_fmu) if kind == "fmu" else InProcessHost()
    try:
        host.start({})
        host.step(1.0)
        timer = threading.Timer(0.05, os.kill, (os.getpid(), signal.SIGINT))
        timer.start()
        with pytest.raises(KeyboardInterrupt):
            host.step(LONG_STEP)  # 2000 sham voids: far longer than 0.05 s
        timer.join()
        assert host.t == pytest.approx(LONG_STEP + 1.0)  # the step ran to its end
        count = host.get_int("cycle_count")
        host.step(2 * DAY)  # the instance still works: two more daily voids
        assert host.get_int("cycle_count") - count == 2
    finally:
        host.close()
        signal.signal(signal.SIGINT, before)


LATER_HANDLER = """
import os, signal, sys, threading
from cmmg_fmu.cosim.host import FMUHost
from cmmg_fmu.cosim.inprocess import InProcessHost
signal.signal(signal.SIGINT, signal.SIG_IGN)  # as a pytest-xdist worker starts
first = InProcessHost()  # a host that holds the signals, never closed
signal.signal(signal.SIGINT, signal.default_int_handler)  # the program's own, set later
host = FMUHost(sys.argv[1])
host.start({})
host.step(1.0)
threading.Timer(0.05, os.kill, (os.getpid(), signal.SIGINT)).start()
try:
    host.step(2000 * 86400.0)
except KeyboardInterrupt:
    print(host.t)
"""


def test_a_handler_set_after_the_first_host_gets_the_signal_after_the_step(bladder_fmu):
    """A program that installs its SIGINT handler after a first host acquired the hold-back
    (which then held the handler before it) still gets the signal between FMI calls, not
    inside the slave's do_step (there it was fmi2Fatal: interrupts.acquire took the later
    handler for the one to hold back only when no host was open)."""
    done = subprocess.run(
        [sys.executable, "-c", LATER_HANDLER, str(bladder_fmu)],
        capture_output=True,
        text=True,
        timeout=300,
        env=os.environ | {"PYTHONPATH": str(ROOT)},
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert float(done.stdout) == pytest.approx(LONG_STEP + 1.0)


WHILE_LOADING = """
import importlib, os, signal, sys
import cmmg_fmu.cli as cli
early = [m for m in sys.modules if m.startswith("cmmg_fmu.cli.") or m in ("numpy", "fmpy")]
assert not early, f"importing the entry module loads {early} before any handler is set"
real = importlib.import_module
def the_first_group_brings_a_signal(name, package=None):
    importlib.import_module = real
    os.kill(os.getpid(), int(sys.argv[1]))  # a Ctrl-C or kill while the commands load
    return real(name, package)
importlib.import_module = the_first_group_brings_a_signal
sys.exit(cli.main(["run", "scenarios/boo_gf1.toml"]))
"""


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_while_the_commands_load_stops_with_one_line(sig):
    """A signal while the command modules load (in benchmarks/interrupts.py a SIGTERM
    0.16 s after the start killed the process with no word; a SIGINT there printed a
    traceback): the entry module is import-light and main() sets its handlers before it
    imports the commands, so the stop is the command's one line and 128 + signal."""
    done = subprocess.run(
        [sys.executable, "-c", WHILE_LOADING, str(int(sig))],
        capture_output=True,
        text=True,
        timeout=120,
        env=os.environ | {"PYTHONPATH": str(ROOT)},
        cwd=ROOT,
    )
    line = assert_clean_stop(done, sig, "run")
    assert line.endswith("; nothing was written (it was still starting)"), line


def message_lines(stderr: str) -> list[str]:
    return [s for s in re.split(r"[\r\n]", stderr) if s.strip() and not BAR.match(s)]


def signalled(args: list[str], sig: int, when, env=None) -> subprocess.CompletedProcess:
    """Run ``cmmg args``, send ``sig`` once ``when()`` is true, and collect the output."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "cmmg_fmu.cli", *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    deadline = time.monotonic() + 300
    while not when() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert proc.poll() is None, "the command ended before it could be signalled"
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=120)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def assert_clean_stop(done, sig: int, command: str) -> str:
    assert done.returncode == 128 + sig, done.stderr
    lines = message_lines(done.stderr)
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith(f"cmmg {command}: stopped by {signal.Signals(sig).name}; ")
    for word in ("Traceback", "FATAL", "fatal", "refused"):
        assert word not in done.stderr
    return lines[0]


@pytest.mark.parametrize(
    ("sig", "after_s"), [(signal.SIGINT, 0.0), (signal.SIGTERM, 0.13), (signal.SIGINT, 0.41)]
)
def test_a_signalled_run_says_how_to_continue(bladder_fmu, tmp_path, sig, after_s):
    out = tmp_path / "run"
    checkpoint = tmp_path / "run.partial" / "checkpoint.json"
    seen: list[float] = []

    def when() -> bool:  # some time after the first checkpoint: inside the G&R run
        if checkpoint.exists() and not seen:
            seen.append(time.monotonic())
        return bool(seen) and time.monotonic() - seen[0] >= after_s

    done = signalled(["run", SCENARIO, "--out", out, "--fmu", bladder_fmu], sig, when)
    line = assert_clean_stop(done, sig, "run")
    assert f"--out {out} --resume" in line
    assert not out.exists() and checkpoint.exists()


def test_a_signalled_build_leaves_no_fmu(tmp_path):
    tmp = tmp_path / "tmp"
    tmp.mkdir()

    def building() -> bool:  # fmu_build's work directory exists
        return any(tmp.glob("cmmg_fmu_build_*"))

    env = os.environ | {"TMPDIR": str(tmp), "PYTHONPATH": str(ROOT)}
    out = tmp_path / "fmus"
    done = signalled(["build", "--out", out, "--model", "bladder"], signal.SIGINT, building, env)
    assert_clean_stop(done, signal.SIGINT, "build")
    assert not list(out.rglob("*.fmu"))


AFTER_THE_WORK = """
import os, signal, sys
sys.argv = ["cmmg", "scenarios"]
from cmmg_fmu.cli import main
code = main()
os.kill(os.getpid(), {sig})  # lands while it exits
sys.exit(code)
"""


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_while_the_program_exits_is_ignored(sig):
    """The work done, ``cmmg`` only exits: a signal then does not end it silently (a SIGTERM
    there gave rc -15 and no word in benchmarks/interrupts.py, 19 Dec 2026); it exits with
    the command's code. A caller of main(argv) gets its own handlers back."""
    done = subprocess.run(
        [sys.executable, "-c", AFTER_THE_WORK.format(sig=int(sig))],
        capture_output=True,
        text=True,
        timeout=120,
        env=os.environ | {"PYTHONPATH": str(ROOT)},
        cwd=ROOT,
    )
    assert done.returncode == 0, done.stderr
    assert "boo_gf1" in done.stdout and done.stderr == ""
    before = signal.getsignal(sig)
    assert main_in_process(["scenarios"]) == 0
    assert signal.getsignal(sig) is before


def main_in_process(argv: list[str]) -> int:
    from cmmg_fmu.cli import main

    return main(argv)


PLAIN_HOST = """
import os, signal, sys, threading
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
signal.signal(signal.SIGINT, signal.default_int_handler)  # a console script's
fmu, where = sys.argv[1:3]
md = read_model_description(fmu)
vr = {v.name: v.valueReference for v in md.modelVariables}
slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu, where),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="plain")
slave.instantiate()
slave.setupExperiment(startTime=0.0)
slave.enterInitializationMode()
slave.exitInitializationMode()
slave.doStep(0.0, 1.0)
threading.Timer(0.05, os.kill, (os.getpid(), signal.SIGINT)).start()
try:
    slave.doStep(1.0, 2000 * 86400.0)  # 2000 sham voids: far longer than 0.05 s
    print("not interrupted")
except KeyboardInterrupt as err:
    print("interrupted in", err.__traceback__.tb_next.tb_frame.f_code.co_filename)
print("voids", slave.getInteger([vr["cycle_count"]])[0])
slave.doStep(1.0 + 2000 * 86400.0, 2 * 86400.0)
print("voids", slave.getInteger([vr["cycle_count"]])[0])
slave.reset()
slave.terminate()
slave.freeInstance()
"""


def test_ctrl_c_in_a_plain_fmpy_host_arrives_after_the_do_step(bladder_fmu, tmp_path):
    """With no host of ours holding the signal back, KeyboardInterrupt was raised inside the
    slave's do_step: pythonfmu made it fmi2Fatal and the instance was lost (reset refused).
    The slave records it and the shim raises it again after pythonfmu has returned: the step
    runs to its end, the host gets KeyboardInterrupt in its own code (fmpy's wrapper), and the
    instance steps on."""
    done = subprocess.run(
        [sys.executable, "-c", PLAIN_HOST, str(bladder_fmu), str(tmp_path / "fmu")],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith("interrupted in ") and lines[0].endswith("fmpy/fmi2.py"), lines
    reference = InProcessHost()  # the same steps, uninterrupted
    try:
        reference.start({})
        reference.step(1.0)
        reference.step(LONG_STEP)
        voids = reference.get_int("cycle_count")
    finally:
        reference.close()
    assert lines[1:] == [f"voids {voids}", f"voids {voids + 2}"]  # the long step complete
