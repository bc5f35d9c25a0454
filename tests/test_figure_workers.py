"""SIGTERM to the process group (timeout, Slurm, systemd) while figures draw: the command
stops with its one line, it does not hang. The figure workers used to share the group, died
from the SIGTERM at any moment, now and then while holding the pool's task queue lock, and
Pool.terminate then waited for that lock for ever (2 of 8 tries of ``cmmg figures``)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

from cmmg_fmu.results import figures

WORKER_PIDS = """
import os, sys, time
from cmmg_fmu.results import figures
pool = figures.worker_pool()
pids = [p.pid for p in pool._pool]
pool.apply(time.sleep, (0.1,))  # the workers have run their initializer
print(" ".join(map(str, [os.getpgid(0)] + [os.getpgid(p) for p in pids] + pids)), flush=True)
time.sleep(60)
"""


def test_workers_leave_the_group_and_die_with_their_parent():
    parent = subprocess.Popen(
        [sys.executable, "-c", WORKER_PIDS], stdout=subprocess.PIPE, text=True,
        start_new_session=True,
    )  # fmt: skip
    try:
        numbers = list(map(int, parent.stdout.readline().split()))
        group, worker_groups, workers = numbers[0], numbers[1:3], numbers[3:]
        assert all(g != group for g in worker_groups)  # a group SIGTERM does not reach them
        parent.kill()  # SIGKILL: no code of the parent runs
        parent.wait()
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and any(_alive(p) for p in workers):
            time.sleep(0.05)
        assert not any(_alive(p) for p in workers)  # PR_SET_PDEATHSIG
    finally:
        if parent.poll() is None:
            parent.kill()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as f:  # a zombie is gone for our purpose
        return f.read().split(") ", 1)[1][0] != "Z"


def test_a_group_sigterm_while_figures_draw_stops_the_command(tmp_path):
    """Real figures of a real result, the group signalled while the workers draw."""
    import json

    from cmmg_fmu import scenario
    from cmmg_fmu.gr import master
    from cmmg_fmu.results import files

    sys.path.insert(0, os.path.dirname(__file__))
    from scenario_files import scenario_text

    path = tmp_path / "s.toml"
    path.write_text(scenario_text("s", sham_days=1.0, days=2.0, trace_days="[1.0]"))
    result = master.run(scenario.load(path), None, host="in-process")
    out = tmp_path / "out"
    files.write_results(result, out)
    assert json.loads((out / "summary.json").read_text())
    for delay in (1.5, 3.0, 4.5):
        done = subprocess.Popen(
            [sys.executable, "-m", "cmmg_fmu.cli", "figures", str(out)],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
        )  # fmt: skip
        time.sleep(delay)
        os.killpg(done.pid, signal.SIGTERM)
        try:
            _, err = done.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(done.pid, signal.SIGKILL)
            done.communicate()
            raise AssertionError(
                f"cmmg figures hung after SIGTERM to its group at {delay} s"
            ) from None
        assert done.returncode in (0, 143), err  # 0: it had finished before the signal
        if done.returncode == 143:
            assert err.strip().splitlines()[-1].startswith("cmmg figures: stopped by SIGTERM")


def test_the_pool_draws(tmp_path):
    with figures.worker_pool() as pool:
        assert pool.apply(os.getpgid, (0,)) != os.getpgid(0)
