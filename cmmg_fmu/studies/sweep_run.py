"""Running a sweep on Dask: one FMU instance per worker, one table row per finished sample.

The client builds the FMU once and ships its bytes to every worker in a worker plugin, which
writes them into the worker's local directory: that works on a LocalCluster and on a remote
cluster alike (the workers need cmmg-fmu and its dependencies installed, not the client's
files). Each worker thread instantiates the FMU once and reuses it for every sample with
fmi2Reset; an instance that failed is freed and replaced. Rows are appended to
``DIR/samples.csv`` as samples finish and flushed at once, so an interrupted sweep loses only
the samples that were running; ``resume`` runs the samples without an ``ok`` row (error rows
are run again: they may have been a lost worker).
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import hashlib
import json
import math
import os
import pickle
import re
import shutil
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from importlib import metadata
from pathlib import Path

from distributed import WorkerPlugin

from .. import scenario as scenario_mod
from ..results.files import (
    ResultDirError,
    backup_path,
    check_writable,
    result_lock,
    versions,
)
from .sweep import Sweep, metrics, problem, sample_matrix, sample_scenario

TABLE = "samples.csv"
DEFINITION = "sweep.json"


class SweepDirError(ValueError):
    """The result directory cannot be used (exists without --resume/--force, or belongs to
    another sweep)."""


def run_sweep(
    sweep: Sweep,
    out_dir: str | Path,
    n_workers: int = 2,
    scheduler: str | None = None,
    resume: bool = False,
    force: bool = False,
    fmu: str | Path | None = None,
    progress: bool = True,
) -> list[dict]:
    """Run every sample of ``sweep`` on Dask and return the table (rows by sample id).

    Without ``scheduler`` a LocalCluster of ``n_workers`` processes with one thread each is
    started and closed; with it (``tcp://host:8786``) that cluster's workers are used.
    ``fmu`` is a built CMMGBladder.fmu; by default one is built into ``out_dir``'s parent.
    """
    out = Path(out_dir)
    if scheduler is not None and not SCHEDULER_ADDRESS.match(scheduler):
        raise SweepDirError(
            f"--scheduler {scheduler!r} is not a Dask scheduler address such as tcp://host:8786"
        )
    matrix = sample_matrix(sweep)
    with ExitStack() as stack:
        try:
            stack.enter_context(result_lock(out))
        except ResultDirError as err:
            raise SweepDirError(str(err)) from None
        done = _prepare(sweep, matrix, out, resume, force)
        pending = [i for i in range(len(matrix)) if i not in done]
        if pending:
            if fmu is None:
                from fmu_build import build_fmu

                fmu = build_fmu(out.parent / "fmu")
            inputs = input_files(sweep, Path(fmu).parent)
            _execute(
                sweep, matrix, pending, Path(fmu), out / TABLE, n_workers, scheduler, progress,
                inputs,
            )  # fmt: skip
        return read_table(out / TABLE)


#: s, how long a --scheduler may take to answer a connection's handshake
SCHEDULER_TIMEOUT = 10.0


def probe_scheduler(address: str, timeout: float = SCHEDULER_TIMEOUT) -> None:
    """Connect to ``address`` and complete distributed's handshake within ``timeout`` s, then
    close; an OSError (TimeoutError) with one line otherwise. distributed's Client waits for
    ever on a server that accepts and never answers, whatever its own timeout."""
    import asyncio

    from distributed.comm import connect

    async def handshake() -> None:
        comm = await asyncio.wait_for(connect(address, timeout=timeout), timeout)
        await comm.close()

    try:
        asyncio.run(handshake())
    except TimeoutError:
        raise TimeoutError(f"no answer within {timeout:g} s") from None


SCHEDULER_ADDRESS = re.compile(r"^(tcp|tls|inproc|ucx|ws|wss)://[^\s/]+(:\d+)?/?$")


def input_files(sweep: Sweep, fmu_dir: Path) -> dict[str, tuple[str, bytes]]:
    """The files a sample's scenario reads besides the bladder FMU, to ship to the workers:
    scenario key -> (file name, bytes) for a urethra FMU, an inflow CSV or an inflow FMU
    given as paths, and ``builtin:NAME`` for the shipped urethra and inflow FMUs it names
    (built into ``fmu_dir`` here, where the coupled host looks for them)."""
    from ..cosim.builtin import INFLOW_MODELS, URETHRA_MODELS, builtin_fmu

    sc = scenario_mod.from_dict(copy.deepcopy(sweep.base), sweep.scenario_path)
    out: dict[str, tuple[str, bytes]] = {}
    u, f = sc.urethra or {}, sc.inflow or {}
    for key, value, builtins in (
        ("urethra.model", u.get("model"), URETHRA_MODELS),
        ("inflow.fmu", f.get("fmu"), INFLOW_MODELS),
        ("inflow.csv", f.get("csv"), {}),
    ):
        if value is None:
            continue
        if value in builtins:
            path = builtin_fmu(fmu_dir, *builtins[value])
            out[f"builtin:{value}"] = (path.name, path.read_bytes())
        else:
            path = Path(value)
            out[key] = (f"{key.replace('.', '-')}-{path.name}", path.read_bytes())
    return out


def localized(sweep: Sweep, directory: Path, files: dict) -> Sweep:
    """The sweep with its input files' paths replaced by the copies in ``directory``."""
    base = copy.deepcopy(sweep.base)
    for key, (name, _data) in files.items():
        if key.startswith("builtin:"):
            continue
        table, item = key.split(".")
        base[table][item] = str(directory / name)
    return dataclasses.replace(sweep, base=base)


# ---------------------------------------------------------------------- result directory
def columns(sweep: Sweep) -> list[str]:
    """The table's columns; ``status`` is last, so a row cut short by a crash never reads ok."""
    return ["sample", *sweep.keys, *sweep.metrics, "metric_tau_days"] + [
        "run_seconds",
        "worker",
        "error",
        "status",
    ]


def _definition(sweep: Sweep, matrix: list[dict]) -> dict:
    return {
        "sweep": sweep.definition,
        "source": sweep.source,
        "base_scenario": sweep.scenario_path,
        "base_with_overrides": sweep.base,
        "analysis": analysis_spec(sweep),
        "samples": matrix,
    }


def analysis_spec(sweep: Sweep) -> dict:
    """What the sensitivity analysis needs of a sweep (kept in sweep.json)."""
    return {
        "name": sweep.name,
        "method": sweep.method,
        "problem": problem(sweep) if sweep.method != "grid" else None,
        "samples": sweep.samples,
        "second_order": sweep.second_order,
        "seed": sweep.seed,
        "metrics": sweep.metrics,
    }


#: What must match for --resume (not the paths, which depend on where the command runs).
COMPARED = ("sweep", "base_with_overrides", "analysis", "samples")


def _prepare(sweep: Sweep, matrix: list[dict], out: Path, resume: bool, force: bool) -> set[int]:
    """Create, replace or reopen ``out``; the ids of the samples already done (ok)."""
    definition = _definition(sweep, matrix)
    if resume:
        if not (out / DEFINITION).exists():
            raise SweepDirError(f"nothing to resume: no {out / DEFINITION}")
        try:
            old = json.loads((out / DEFINITION).read_bytes().decode("utf-8"))
            if not isinstance(old, dict):
                raise ValueError("not a JSON object")
        except (OSError, UnicodeDecodeError, ValueError, RecursionError) as err:
            raise SweepDirError(
                f"{out / DEFINITION}: not readable ({type(err).__name__}: {err}); the sweep "
                f"cannot be resumed from it: start it afresh with --force"
            ) from None
        if {k: old.get(k) for k in COMPARED} != json.loads(
            json.dumps({k: definition[k] for k in COMPARED})
        ):
            raise SweepDirError(
                f"{out} holds another sweep (its {DEFINITION} differs); not resumed"
            )
        return _keep_ok_rows(sweep, matrix, out / TABLE)
    if out.exists():
        if not force:
            raise SweepDirError(
                f"{out} exists; pass --resume to continue it or --force to replace it (it is "
                f"kept as {out.name}.previous)"
            )
        try:
            notes = check_writable(out, replace=True, marker=DEFINITION)
        except ResultDirError as err:
            raise SweepDirError(str(err)) from None
        for note in notes:  # before anything is replaced or deleted
            print(f"  {note}", file=sys.stderr)
        backup = backup_path(out)
        if backup.exists():
            shutil.rmtree(backup)
        os.replace(out, backup)
    out.mkdir(parents=True)
    (out / DEFINITION).write_text(
        json.dumps({**definition, "versions": _versions()}, indent=2, default=str)
    )
    with (out / TABLE).open("w", newline="") as f:
        csv.DictWriter(f, fieldnames=columns(sweep)).writeheader()
    return set()


def _versions() -> dict:
    out = versions()
    for pkg in ("dask", "distributed", "SALib"):
        out[pkg] = metadata.version(pkg)
    return out


def _keep_ok_rows(sweep: Sweep, matrix: list[dict], table: Path) -> set[int]:
    """Rewrite the table with its ok rows only, one per sample, each checked against the
    sample it claims to be (atomically, through a temporary file of this process); their
    sample ids. A row whose id or values do not match sweep.json is dropped and run again."""
    rows = _raw_rows(table) if table.exists() else []
    kept: dict[int, dict] = {}
    for r in rows:
        i = _matching_sample(r, matrix)
        if i is not None and r.get("status") == "ok" and i not in kept:
            kept[i] = r
    tmp = table.with_name(f"{table.name}.{os.getpid()}.tmp")
    with tmp.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns(sweep), extrasaction="ignore")
        writer.writeheader()
        writer.writerows(kept[i] for i in sorted(kept))
    os.replace(tmp, table)
    return set(kept)


def _matching_sample(row: dict, matrix: list[dict]) -> int | None:
    """The sample id of a raw row if its swept values are those of that sample, else None."""
    try:
        i = int(row.get("sample") or "")
    except ValueError:
        return None
    if not 0 <= i < len(matrix):
        return None
    for key, value in matrix[i].items():
        text = row.get(key)
        if isinstance(value, str):
            if text != value:
                return None
            continue
        try:
            if float(text) != float(value):
                return None
        except (TypeError, ValueError):
            return None
    return i


def _raw_rows(table: Path) -> list[dict]:
    try:
        with table.open(newline="", encoding="utf-8-sig") as f:
            return list(csv.DictReader(f))
    except (UnicodeDecodeError, csv.Error) as err:
        raise SweepDirError(
            f"{table}: not a readable table ({type(err).__name__}: {err}); resume rewrites it "
            "from its readable rows only after it is repaired or removed"
        ) from None


def read_table(table: str | Path) -> list[dict]:
    """The rows of a samples.csv by sample id, numbers parsed (an empty cell is NaN).

    One row per sample (an ok row wins over an error row; the first of two ok rows), and,
    with the sweep.json beside it, only rows whose values are those of their sample there."""
    table = Path(table)
    matrix = None
    if (table.parent / DEFINITION).exists():
        try:
            matrix = json.loads((table.parent / DEFINITION).read_text())["samples"]
        except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as err:
            raise SweepDirError(
                f"{table.parent / DEFINITION}: not readable ({type(err).__name__}: {err})"
            ) from None
    raw = _raw_rows(table)
    if matrix is not None:
        raw = [r for r in raw if _matching_sample(r, matrix) is not None]

    def parse(key: str, text: str | None):
        if key in ("error", "status", "worker") or text is None:
            return text
        if text == "":
            return math.nan
        try:
            return int(text) if key == "sample" else float(text)
        except ValueError:
            return text  # a categorical value such as a growth law

    rows = [{k: parse(k, v) for k, v in r.items()} for r in raw]
    by_id: dict = {}
    for r in rows:  # one row per sample: an ok row wins over an error row, the first ok row
        i = r.get("sample")
        if not isinstance(i, int):
            continue
        if i not in by_id or (by_id[i].get("status") != "ok" and r.get("status") == "ok"):
            by_id[i] = r
    return [by_id[i] for i in sorted(by_id)]


# ---------------------------------------------------------------------- execution
def _execute(
    sweep: Sweep,
    matrix: list[dict],
    pending: list[int],
    fmu: Path,
    table: Path,
    n_workers: int,
    scheduler: str | None,
    progress: bool,
    inputs: dict | None = None,
) -> None:
    from distributed import Client, as_completed
    from tqdm import tqdm

    data = fmu.read_bytes()
    inputs = inputs or {}
    h = hashlib.sha256(data)
    for key in sorted(inputs):
        h.update(key.encode() + b"\0" + inputs[key][0].encode() + b"\0" + inputs[key][1])
    digest = h.hexdigest()[:16]
    with ExitStack() as stack:
        if scheduler is None:
            scheduler = stack.enter_context(local_cluster(n_workers))
        else:
            probe_scheduler(scheduler)
        client = stack.enter_context(Client(scheduler))
        client.register_plugin(FMUPlugin(data, digest, inputs))
        futures = {
            client.submit(run_sample, sweep, i, matrix[i], digest, pure=False): i for i in pending
        }
        with table.open("a", newline="") as f, tqdm(
            total=len(matrix), initial=len(matrix) - len(pending), unit="sample",
            desc=sweep.name, disable=not progress,
        ) as bar:  # fmt: skip
            writer = csv.DictWriter(f, fieldnames=columns(sweep))
            for future in as_completed(list(futures)):
                i = futures.pop(future)
                writer.writerow(_row_of(future, i, matrix))
                f.flush()
                # the row is on disk: the cluster may forget the result (a lost worker then
                # does not make the scheduler recompute samples that are done)
                future.release()
                bar.update(1)


#: where a local cluster listens
LOOPBACK = "127.0.0.1"


@contextmanager
def local_cluster(n_workers: int) -> Iterator:
    """A LocalCluster of ``n_workers`` processes with one thread each, whose workers import
    this cmmg_fmu. They are spawned with the client's sys.path, and an FMU instantiated in
    this process has put its resources directory, with a partial copy of cmmg_fmu (the model
    only), at its front; the package's own root goes first while the cluster lives (a worker
    restarted after a crash is spawned again).

    Scheduler, nannies, workers and the scheduler's HTTP server listen on the loopback
    interface only: Dask runs whatever a client sends it, so a cluster reachable from the
    network is bound deliberately (docs/sweeps.md), never by default."""
    from distributed import LocalCluster

    saved = list(sys.path)
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
    try:
        with LocalCluster(
            n_workers=n_workers,
            threads_per_worker=1,
            processes=True,
            host=LOOPBACK,
            dashboard_address=None,
            worker_dashboard_address=None,
        ) as cluster:
            yield cluster
    finally:
        sys.path[:] = saved


def _row_of(future, i: int, matrix: list[dict]) -> dict:
    """Sample ``i``'s row; a task that died with its worker becomes an error row."""
    if future.status == "finished":
        return future.result()
    return _error_row(i, matrix[i], f"the task failed on the cluster: {future.exception()!r}")


def _error_row(i: int, sample: dict, message: str) -> dict:
    return {
        "sample": i, **sample, "run_seconds": math.nan, "worker": "",
        "error": message, "status": "error",
    }  # fmt: skip


def run_sample(sweep: Sweep, i: int, sample: dict, digest: str) -> dict:
    """Run one sample on this worker (never raises: an error is a row).

    A scenario with an [urethra] or [inflow] table runs on the coupled host it describes,
    built from the files the client shipped; a plain one on this worker's reused bladder
    instance. With ``sample_timeout_s`` the sample runs in a child process that is killed
    when the time is up, so a sample that hangs inside a doStep is stopped too.
    """
    from distributed import get_worker

    worker = get_worker()
    plugin = worker.plugins[FMUPlugin.name_for(digest)]
    t0 = time.perf_counter()
    local = localized(sweep, plugin.dir, plugin.files)
    try:
        if sweep.sample_timeout_s is not None:
            row = _run_in_child(local, i, sample, plugin.path, sweep.sample_timeout_s)
        else:
            sc = sample_scenario(local, sample)
            coupled = sc.urethra is not None or sc.inflow is not None
            # a coupled sample gets its own host (built from the FMU's path, closed by run)
            result = _run_limited(sc, plugin.path if coupled else plugin.host(), None, t0)
            row = {"sample": i, **sample, **metrics(sweep, result.rows)}
    except Exception as err:  # noqa: BLE001 - any failure of one sample is recorded, not raised
        plugin.discard()
        row = _error_row(i, sample, f"{type(err).__name__}: {err}")
        row["worker"] = worker.address
    else:
        row |= {"worker": worker.address, "error": "", "status": "ok"}
    row["run_seconds"] = time.perf_counter() - t0
    return row


class SampleTimeoutError(RuntimeError):
    """A sample ran longer than the sweep's sample_timeout_s."""


def _run_limited(sc, host, timeout: float | None, t0: float):
    from ..gr import master

    def check(days: float) -> None:
        if timeout is not None and time.perf_counter() - t0 > timeout:
            raise SampleTimeoutError(
                f"stopped after sample_timeout_s = {timeout:g} s of wall time, at day "
                f"{days:.2f} of {sc.sham_days + sc.days:g}"
            )

    return master.run(sc, host, progress=check)


_CHILDREN = threading.local()  # this worker thread's sample process, reused across samples


def _run_in_child(sweep: Sweep, i: int, sample: dict, fmu: Path, timeout: float) -> dict:
    """Sample ``i`` in this worker thread's child process (``python -m
    cmmg_fmu.studies.sweep_run``), which keeps its FMU instance from sample to sample and is
    killed after ``timeout`` s of wall time (a new one serves the next sample). Dask's worker
    processes are daemons, which may not have multiprocessing children; a subprocess they
    may."""
    import select
    import subprocess

    child = getattr(_CHILDREN, "child", None)
    if child is None or child.poll() is not None:
        env = dict(os.environ)
        root = str(Path(__file__).resolve().parents[2])
        env["PYTHONPATH"] = os.pathsep.join([root, *filter(None, [env.get("PYTHONPATH")])])
        child = subprocess.Popen(
            [sys.executable, "-m", "cmmg_fmu.studies.sweep_run"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=env,
        )  # fmt: skip
        _CHILDREN.child = child
    job = pickle.dumps((sweep, i, sample, str(fmu)))
    child.stdin.write(len(job).to_bytes(8, "little") + job)
    child.stdin.flush()
    ready, _, _ = select.select([child.stdout], [], [], timeout)
    if not ready:
        child.kill()
        child.wait()
        _CHILDREN.child = None
        raise SampleTimeoutError(
            f"stopped after sample_timeout_s = {timeout:g} s of wall time (the sample's "
            "process was killed)"
        )
    size = child.stdout.read(8)
    if len(size) < 8:
        _CHILDREN.child = None
        raise RuntimeError(f"the sample's process exited with {child.wait()}")
    kind, value = pickle.loads(child.stdout.read(int.from_bytes(size, "little")))
    if kind == "error":
        raise RuntimeError(value)
    return value


def _child_main() -> None:
    """The child of ``_run_in_child``: samples from stdin, one host reused while it works,
    each row to stdout (length-prefixed pickles)."""
    from ..cosim.coupled import make_host
    from ..cosim.host import FMUHost
    from ..gr import master

    # the rows go to the parent through the original stdout; what the FMU and fmpy print
    # (their log lines) goes where stderr goes, not into the rows
    rows_out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    host = None
    while True:
        size = sys.stdin.buffer.read(8)
        if len(size) < 8:
            break
        sweep, i, sample, fmu = pickle.loads(sys.stdin.buffer.read(int.from_bytes(size, "little")))
        try:
            sc = sample_scenario(sweep, sample)
            if sc.urethra is not None or sc.inflow is not None:
                result = master.run(sc, make_host(sc, fmu, instance_name=sweep.name))
            else:
                if host is None:
                    host = FMUHost(fmu, instance_name=sweep.name)
                result = master.run(sc, host)
            out = ("ok", {"sample": i, **sample, **metrics(sweep, result.rows)})
        except Exception as err:  # noqa: BLE001 - reported to the worker as the sample's error
            if host is not None:
                host.close()
                host = None
            out = ("error", f"{type(err).__name__}: {err}")
        data = pickle.dumps(out)
        rows_out.write(len(data).to_bytes(8, "little") + data)
        rows_out.flush()
    if host is not None:
        host.close()


class FMUPlugin(WorkerPlugin):
    """Carries the FMU's bytes and the scenario's input files to each worker (also to workers
    that join later) and keeps one bladder FMU instance per worker thread."""

    def __init__(self, data: bytes, digest: str, files: dict | None = None):
        self.data, self.digest = data, digest
        self.files = files or {}
        self.name = self.name_for(digest)

    @staticmethod
    def name_for(digest: str) -> str:
        return f"cmmg-fmu-{digest}"

    def setup(self, worker) -> None:
        self.dir = Path(worker.local_directory) / self.name
        self.dir.mkdir(parents=True, exist_ok=True)
        self.path = self.dir / "CMMGBladder.fmu"
        self.path.write_bytes(self.data)
        for name, data in self.files.values():
            (self.dir / name).write_bytes(data)
        self._local = threading.local()
        self._hosts: list = []
        self._lock = threading.Lock()

    def host(self):
        """This thread's FMU instance (created on first use)."""
        from ..cosim.host import FMUHost

        if getattr(self._local, "host", None) is None:
            self._local.host = FMUHost(self.path, instance_name=self.name)
            with self._lock:
                self._hosts.append(self._local.host)
        return self._local.host

    def discard(self) -> None:
        """Free this thread's instance after a failure: the next sample gets a fresh one."""
        host = getattr(self._local, "host", None)
        self._local.host = None
        if host is not None:
            with self._lock:
                self._hosts.remove(host)
            host.close()

    def teardown(self, worker) -> None:
        for host in self._hosts:
            host.close()


if __name__ == "__main__":
    _child_main()
