"""Run a sweep on Dask's distributed scheduler (or serially, in this process).

Without a scheduler address a :class:`distributed.LocalCluster` is started: one worker
process per core (``--workers N``), one thread each, every server of it — scheduler, nannies,
workers — on 127.0.0.1 and its dashboard off unless asked for (``--dashboard``, also on
loopback unless a host is given). With ``--scheduler tcp://host:8786`` the sweep runs on an
existing cluster (``dask scheduler`` / ``dask worker``); every worker must run the same code as
the client (the code version is compared before anything is submitted).

The spec is sent to every worker once (``scatter(broadcast=True)``); at most a window of runs
is in flight (four per worker thread), and half a window is submitted as half a window has come
back, so the client's memory stays flat however many runs there are. Rows are written as they
arrive (:class:`ResultsWriter`). A run that raises is a row with its ``error``; a worker that
dies has its runs rescheduled by Dask (``distributed.scheduler.allowed-failures`` times), and a
run that kills every worker it is given is a row whose error says so.
"""

from __future__ import annotations

import logging
import os
import signal
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow as pa

from hilbridge.errors import HilbridgeError
from hilbridge.sweep.results import RESULTS, ResultsWriter, read_results
from hilbridge.sweep.run import metric_columns, run_row
from hilbridge.sweep.spec import SweepSpec
from hilbridge.sweep.version import code_version

__all__ = ["SweepError", "SweepOptions", "SweepOutcome", "run_sweep"]

#: runs in flight per worker thread
WINDOW_PER_THREAD = 4


class SweepError(HilbridgeError):
    """The sweep cannot run (no scheduler, workers with other code, …)."""


@dataclass(frozen=True)
class SweepOptions:
    out_dir: str = "sweep_results"
    #: an existing scheduler's address; None: a LocalCluster
    scheduler: str | None = None
    #: LocalCluster worker processes (None: one per core); 0: serially in this process
    workers: int | None = None
    resume: bool = False
    keep_logs: bool = False
    #: told (runs done, of runs, failed) at the start (the kept runs done) and after each run
    #: (the command's bar: hilbridge.cli_progress)
    progress: Callable[[int, int, int], None] | None = None
    #: the LocalCluster's dashboard address ("[host]:port"; None: off)
    dashboard: str | None = None
    #: how long to wait for a scheduler to answer (s)
    connect_timeout_s: float = 30.0


@dataclass(frozen=True)
class SweepOutcome:
    path: Path
    runs: int
    ran: int
    reused: int
    failed: int
    interrupted: bool
    wall_s: float
    where: str


def _reusable(spec: SweepSpec, path: Path, keys: list[str]) -> pa.Table | None:
    """The rows of an earlier results file that this sweep can keep, re-indexed for it: a
    finished run (no error) whose key — parameters, context and code version — is one of ours."""
    if not path.is_file():
        return None
    old = read_results(path)
    if "run_key" not in old.column_names or "error" not in old.column_names:
        raise SweepError(f"{path}: not a hilbridge sweep results file (no run_key column)")
    first: dict[str, int] = {}
    for i, (key, err) in enumerate(
        zip(old.column("run_key").to_pylist(), old.column("error").to_pylist(), strict=True)
    ):
        if err is None:
            first.setdefault(key, i)
    take, index = [], []
    for i, key in enumerate(keys):
        if key in first:
            take.append(first[key])
            index.append(i)
    if not take:
        return None
    kept = old.take(pa.array(take, pa.int64()))
    col = kept.column_names.index("index")
    return kept.set_column(col, "index", pa.array(index, pa.int64()))


def _error_row(spec: SweepSpec, index: int, key: str, exc: BaseException) -> dict[str, Any]:
    row: dict[str, Any] = {"index": index, "run_key": key, "code_version": code_version()}
    row.update(spec.params(index))
    for name, _ in metric_columns(spec):
        row[name] = None
    row["error"] = f"{type(exc).__name__}: {exc}"
    row["wall_s"] = None
    row["worker"] = None
    return row


def run_sweep(
    spec: SweepSpec,
    opts: SweepOptions,
    *,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> SweepOutcome:
    """Run every run of ``spec`` not already in the results (``resume``); write the results."""
    start = time.monotonic()
    out_dir = Path(opts.out_dir)
    code = code_version()
    keys = [spec.run_key(spec.params(i), code) for i in range(spec.runs)]
    keep = _reusable(spec, out_dir / RESULTS, keys) if opts.resume else None
    done = set() if keep is None else set(keep.column("index").to_pylist())
    todo = [i for i in range(spec.runs) if i not in done]
    logs = None
    if opts.keep_logs:
        logs = str((out_dir / "logs").resolve())
        os.makedirs(logs, exist_ok=True)
    failed = ran = 0
    interrupted = False
    where = "this process (serially, no Dask)"
    progress = opts.progress or (lambda done, runs, failed: None)
    progress(len(done), spec.runs, 0)
    writer: ResultsWriter | None = None

    def take(row: dict[str, Any]) -> None:
        nonlocal failed, ran
        assert writer is not None
        writer.add(row)
        ran += 1
        failed += row["error"] is not None
        progress(len(done) + ran, spec.runs, failed)
        if on_row is not None:
            on_row(row)

    try:
        if opts.workers == 0:
            writer = ResultsWriter(out_dir, spec, keep)
            for i in todo:
                take(run_row(spec, i, logs))
        else:
            # the cluster first: a scheduler that cannot be reached leaves the results as
            # they were
            with _cluster(opts) as client:
                if todo:  # workers, and our code on them: else an error, and no file touched
                    _check_workers(client, opts.connect_timeout_s)
                where = _describe(client, opts)
                writer = ResultsWriter(out_dir, spec, keep)
                for row in _dask_rows(client, spec, todo, keys, logs):
                    take(row)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if writer is not None:
            path = writer.finish()
    if writer is None:  # interrupted while the cluster started: nothing was written
        path = out_dir / RESULTS
        if not path.is_file():
            writer = ResultsWriter(out_dir, spec, keep)
            path = writer.finish()
    return SweepOutcome(
        path, spec.runs, ran, len(done), failed, interrupted, time.monotonic() - start, where
    )


class _cluster:
    """A client on the given scheduler or on a new loopback LocalCluster; closes both."""

    def __init__(self, opts: SweepOptions) -> None:
        self.opts = opts
        self.cluster: Any = None
        self.client: Any = None

    def __enter__(self) -> Any:
        import dask
        from distributed import Client, LocalCluster

        o = self.opts
        try:
            if o.scheduler:
                self.client = Client(o.scheduler, timeout=o.connect_timeout_s)
            else:
                n = o.workers or os.cpu_count() or 1
                # The worker processes start with SIGINT ignored (a disposition they inherit):
                # Ctrl-C at a terminal signals the whole process group, and it is this process
                # that stops the sweep and then the workers, not each worker on its own.
                previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
                try:
                    with dask.config.set(_local_config(o.dashboard is not None)):
                        self.cluster = LocalCluster(
                            n_workers=n,
                            threads_per_worker=1,
                            processes=True,
                            host="127.0.0.1",
                            # Dask's scheduler always serves HTTP (health, metrics); without
                            # --dashboard only /health, on a free loopback port, not 8787
                            dashboard_address=o.dashboard or "127.0.0.1:0",
                            scheduler_kwargs={"dashboard": o.dashboard is not None},
                            worker_dashboard_address=None,
                            silence_logs=logging.ERROR,
                        )
                finally:
                    signal.signal(signal.SIGINT, previous)
                self.client = Client(self.cluster)
        except (OSError, TimeoutError) as exc:
            self.__exit__(None, None, None)
            where = o.scheduler or "a local cluster"
            raise SweepError(f"cannot connect to {where}: {exc}") from None
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self.client

    def __exit__(self, *exc: object) -> None:
        if self.client is not None:
            self.client.close()
            self.client = None
        if self.cluster is not None:
            self.cluster.close()
            self.cluster = None


def _local_config(dashboard: bool) -> dict[str, Any]:
    """The local cluster's Dask settings: its HTTP routes cut down (:func:`_quiet_http`)
    unless the dashboard is asked for, and its workers' housekeeping made rarer.

    A worker runs its task in a thread beside its event loop, and every callback of that loop
    takes the GIL from the run: measured on a 1-thread worker flying a CPU-bound task, its
    other threads took 19-26 ms of CPU per second by default, 16 without the statistical
    profiler (which samples the run's stack every 10 ms for the dashboard's profile page),
    7 with the event loop's tick (a check that the loop is not blocked) every 1 s instead of
    20 ms, 3 with the memory monitor every 0.5 s instead of 0.1 s and the system monitor
    every 2 s (benchmarks/bench_sweep.py: the overhead per task). The memory limits are still
    enforced, within 0.5 s; with --dashboard the profiler and the system monitor keep Dask's
    defaults, as the dashboard shows them."""
    cfg: dict[str, Any] = {
        "distributed.admin.tick.interval": "1s",
        "distributed.worker.memory.monitor-interval": "500ms",
    }
    if not dashboard:
        cfg.update(_quiet_http())
        cfg["distributed.worker.profile.enabled"] = False
        cfg["distributed.admin.system-monitor.interval"] = "2s"
    return cfg


def _quiet_http() -> dict[str, Any]:
    """Dask's HTTP routes cut down to /health (no Prometheus metrics, no JSON of the
    cluster's state) for the scheduler and the workers."""
    health = ["distributed.http.health"]
    return {"distributed.scheduler.http.routes": health, "distributed.worker.http.routes": health}


def _check_workers(client: Any, timeout_s: float) -> None:
    """A worker at least, and every worker running the client's code (a worker that joins
    later is checked by its rows' code version)."""
    try:
        client.wait_for_workers(1, timeout=timeout_s)
    except TimeoutError:
        raise SweepError(f"the scheduler has no workers (waited {timeout_s:g} s)") from None
    try:
        versions = client.run(code_version)
    except Exception as exc:  # a worker that cannot import hilbridge, …
        raise SweepError(f"a worker cannot run hilbridge: {type(exc).__name__}: {exc}") from None
    other = {w: v for w, v in versions.items() if v != code_version()}
    if other:
        w, v = next(iter(other.items()))
        raise SweepError(
            f"worker {w} runs other code (code version {v}, the client's {code_version()}): "
            "install the same hilbridge on every worker"
        )


def _describe(client: Any, opts: SweepOptions) -> str:
    info = client.scheduler_info()
    workers = info.get("workers", {})
    threads = sum(w.get("nthreads", 1) for w in workers.values())
    kind = f"scheduler {opts.scheduler}" if opts.scheduler else "a local cluster on 127.0.0.1"
    return f"{kind}, {len(workers)} workers ({threads} threads)"


def _dask_rows(
    client: Any,
    spec: SweepSpec,
    todo: list[int],
    keys: list[str],
    logs: str | None,
) -> Iterator[dict[str, Any]]:
    """The rows of ``todo`` as they finish, at most a window of runs in flight (the workers
    checked first: :func:`_check_workers`)."""
    from distributed import as_completed

    if not todo:
        return
    threads = sum(client.nthreads().values()) or 1
    window = max(8, WINDOW_PER_THREAD * threads)
    [spec_f] = client.scatter([spec], broadcast=True, hash=False)
    pending = iter(todo)
    index_of: dict[str, int] = {}
    futures: set[Any] = set()
    # submitted half a window at a time, when half the window has come back: each submission
    # is one graph update, and the scheduler (in this process, for a local cluster) keeps
    # something of every one (its default span's list of submitted collections)
    chunk = window // 2

    def submit(n: int) -> list[Any]:
        idx = [i for _, i in zip(range(n), pending, strict=False)]
        if not idx:
            return []
        fs = client.map(
            run_row,
            [spec_f] * len(idx),
            idx,
            [logs] * len(idx),
            key=[f"hilbridge-sweep-{keys[i]}-{i}" for i in idx],
        )
        for f, i in zip(fs, idx, strict=True):
            index_of[f.key] = i
            futures.add(f)
        return list(fs)

    ac = as_completed(submit(window), with_results=True, raise_errors=False)
    try:
        for fut, result in ac:
            i = index_of.pop(fut.key)
            futures.discard(fut)
            if isinstance(result, BaseException):  # KilledWorker, a cancelled run, …
                row = _error_row(spec, i, keys[i], result)
            else:
                row = result
                if row["code_version"] != code_version():
                    raise SweepError(
                        f"worker {row['worker']} ran other code (code version "
                        f"{row['code_version']}): install the same hilbridge on every worker"
                    )
            fut.release()
            if len(futures) <= window - chunk:
                for f in submit(chunk):
                    ac.add(f)
            yield row
    finally:
        if futures:
            client.cancel(list(futures))
