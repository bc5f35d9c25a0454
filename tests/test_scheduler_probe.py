"""A --scheduler address that accepts connections and never answers: the sweep stops after
SCHEDULER_TIMEOUT with one line instead of waiting for ever in distributed's Client; a real
scheduler passes the same probe."""

from __future__ import annotations

import socket
import threading

import pytest

from cmmg_fmu.studies import sweep_run


@pytest.fixture
def silent_address():
    """A TCP server that accepts every connection and never sends a byte."""
    server = socket.create_server(("127.0.0.1", 0))
    accepted = []

    def accept() -> None:
        while True:
            try:
                accepted.append(server.accept()[0])
            except OSError:  # the server closed
                return

    threading.Thread(target=accept, daemon=True).start()
    yield f"tcp://127.0.0.1:{server.getsockname()[1]}"
    server.close()
    for conn in accepted:
        conn.close()


def test_a_silent_scheduler_times_out_in_one_line(silent_address):
    with pytest.raises(TimeoutError, match=r"^no answer within 1 s$"):
        sweep_run.probe_scheduler(silent_address, timeout=1.0)


def test_a_real_scheduler_answers_the_probe():
    from distributed import LocalCluster

    with LocalCluster(n_workers=0, processes=False, dashboard_address=None) as cluster:
        sweep_run.probe_scheduler(cluster.scheduler_address, timeout=10.0)
