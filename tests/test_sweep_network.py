"""A local Dask cluster listens on the loopback interface only (docs/sweeps.md): scheduler,
nannies, workers and the scheduler's HTTP server, read from the sockets the kernel reports."""

from __future__ import annotations

import psutil
from distributed import Client

from cmmg_fmu.studies.sweep_run import LOOPBACK, local_cluster


def _listening(pids: set[int]) -> set[tuple[int, str, int]]:
    return {
        (c.pid, c.laddr.ip, c.laddr.port)
        for c in psutil.net_connections(kind="inet")  # IPv4 and IPv6
        if c.status == psutil.CONN_LISTEN and c.pid in pids
    }


def test_a_local_cluster_listens_on_loopback_only():
    me = psutil.Process()
    before = _listening({me.pid})
    with local_cluster(2) as cluster, Client(cluster) as client:
        client.wait_for_workers(2)
        workers = client.scheduler_info()["workers"]
        children = {p.pid for p in me.children(recursive=True)}
        opened = _listening({me.pid} | children) - before
    assert len(workers) == 2
    # the scheduler and its HTTP server here; per worker process its nanny here and itself
    assert len(opened) >= 2 + 2 * 2, opened
    assert {ip for _, ip, _ in opened} == {LOOPBACK}, opened
    assert all(address.startswith(f"tcp://{LOOPBACK}:") for address in workers)
    assert cluster.scheduler_address.startswith(f"tcp://{LOOPBACK}:")
