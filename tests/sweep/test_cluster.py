"""hilbridge sweep on Dask: a separately started scheduler and two workers (real processes on
127.0.0.1), a worker killed mid-run, the default LocalCluster and Ctrl-C, then --resume — each
against the same sweep run serially in this process, bit for bit.

One cluster serves the module (start-up is most of the cost); the killed-worker test runs after
the plain one (file order) and leaves one worker."""

from __future__ import annotations

import os
import pty
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from hilbridge.log.reader import open_log
from hilbridge.log.topics import STATE_TOPIC
from hilbridge.sweep.results import _table, deterministic, schema
from hilbridge.sweep.run import run_row
from hilbridge.sweep.spec import load_spec
from tests.sweep.helpers import (
    SHORT_SPEC,
    Cluster,
    dask_cluster,
    descendants,
    http_statuses,
    listening_tcp,
    open_files,
    sweep_here,
    write_spec,
)

REPO = Path(__file__).resolve().parents[2]

#: SHORT_SPEC: 2 s simulated at 1 ms, the truth logged every step with --keep-logs
STEPS = 2000


def serial_table(spec_path: Path) -> pa.Table:
    """The sweep run serially in this process, without Dask."""
    spec = load_spec(spec_path)
    return _table([run_row(spec, i) for i in range(spec.runs)], schema(spec))


def assert_bitwise_equal(a: pa.Table, b: pa.Table) -> None:
    a, b = deterministic(a), deterministic(b)
    assert a.column_names == b.column_names
    assert a.num_rows == b.num_rows
    for name in a.column_names:
        va, vb = a.column(name).to_pylist(), b.column(name).to_pylist()
        if pa.types.is_floating(a.schema.field(name).type):
            va = [None if v is None else float(v).hex() for v in va]
            vb = [None if v is None else float(v).hex() for v in vb]
        assert va == vb, f"column {name} differs"


@pytest.fixture(scope="module")
def short(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_spec(tmp_path_factory.mktemp("spec") / "short.toml", SHORT_SPEC)


@pytest.fixture(scope="module")
def serial(short: Path) -> pa.Table:
    return serial_table(short)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Cluster]:
    with dask_cluster(tmp_path_factory.mktemp("cluster")) as c:
        yield c


def test_scheduler_and_two_workers_give_the_serial_results(
    cluster: Cluster,
    short: Path,
    serial: pa.Table,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert cluster.alive() == 2
    code, stdout, stderr = sweep_here(
        capsys, str(short), "--scheduler", cluster.address, "--out", str(tmp_path / "out")
    )
    assert code == 0, stderr
    assert f"scheduler {cluster.address}, 2 workers (2 threads)" in stdout
    table = pq.read_table(tmp_path / "out" / "results.parquet")
    assert table.num_rows == 8
    assert table.column("index").to_pylist() == list(range(8))
    assert table.column("error").null_count == 8
    # the runs were shared out
    assert set(table.column("worker").to_pylist()) == {"worker-0", "worker-1"}
    assert_bitwise_equal(table, serial)
    # the identification did its job (2 s: the first forward step only)
    mse = table.column("mse_n2").to_pylist()
    assert all(0 < m < 20 for m in mse)
    # summary files
    assert (tmp_path / "out" / "summary.csv").read_text().startswith("metric,n,mean")
    assert "k_L" in stdout and "sensitivity" in stdout


def test_a_run_on_a_killed_worker_is_run_again_on_the_other(
    cluster: Cluster,
    short: Path,
    serial: pa.Table,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert cluster.alive() == 2
    out = tmp_path / "out"
    logs = str(out / "logs") + "/"
    victim = cluster.workers[1]
    held: list[str] = []
    finished = threading.Event()

    def kill_mid_run() -> None:
        # killed in the middle of a run: while it has that run's MCAP open
        while not held and not finished.is_set():
            held.extend(f for f in open_files(victim.pid) if f.startswith(logs))
            time.sleep(0.005)
        if held:
            victim.kill()
            victim.wait(10)

    killer = threading.Thread(target=kill_mid_run)
    killer.start()
    try:
        code, stdout, stderr = sweep_here(
            capsys, str(short), "--scheduler", cluster.address, "--keep-logs", "--out", str(out)
        )
    finally:
        finished.set()
        killer.join(30)
    assert held, "worker 1 ran no run"
    assert code == 0, stderr
    assert "2 workers" in stdout
    table = pq.read_table(out / "results.parquet")
    assert table.column("error").null_count == 8, table.column("error").to_pylist()
    assert_bitwise_equal(table, serial)
    # the run that died with worker 1 was run again, by worker 0, and its log written whole
    [killed] = held
    m = re.fullmatch(r".*/run-(\d+)\.mcap", killed)
    assert m is not None, killed
    index = int(m.group(1))
    assert table.column("worker")[index].as_py() == "worker-0"
    truth = open_log(killed).summary().topics[STATE_TOPIC]
    assert truth.message_count == STEPS + 1


def test_local_cluster_by_default_ctrl_c_then_resume(
    short: Path, serial: pa.Table, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    # stderr on a terminal (a pty), so that the progress bar is drawn; Ctrl-C is sent as a
    # terminal sends it, to the whole process group (the local cluster's workers too), once the
    # bar shows the first finished run
    master, slave = pty.openpty()
    proc = subprocess.Popen(
        [sys.executable, "-m", "hilbridge.cli", "sweep", str(short), "--out", str(out)],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=slave, text=True, start_new_session=True,
    )  # fmt: skip
    os.close(slave)
    terminal: list[bytes] = []

    def watch() -> None:
        sent = False
        while True:
            try:
                data = os.read(master, 4096)
            except OSError:  # EIO: every writer has closed the terminal
                return
            if not data:
                return
            terminal.append(data)
            if not sent and re.search(rb"\| [1-9]/8 ", b"".join(terminal)):
                os.killpg(proc.pid, signal.SIGINT)
                sent = True

    watcher = threading.Thread(target=watch)
    watcher.start()
    # while the cluster is up: every socket it listens on, and what its HTTP servers serve
    seen: dict[tuple[str, int], tuple[int | None, ...] | None] = {}
    probes: list[threading.Thread] = []

    def probe(addr: tuple[str, int]) -> None:
        seen[addr] = http_statuses(addr[1], ("/health", "/metrics"))

    try:
        while proc.poll() is None:
            for addr in listening_tcp([proc.pid, *descendants(proc.pid)]):
                if addr not in seen:
                    seen[addr] = None
                    probes.append(threading.Thread(target=probe, args=(addr,)))
                    probes[-1].start()
            time.sleep(0.02)
        stdout = proc.communicate(timeout=120)[0]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        for t in [watcher, *probes]:
            t.join(10)
        os.close(master)
    text = b"".join(terminal).decode(errors="replace")
    assert proc.returncode == 130, text
    assert "interrupted" in text and "--resume" in text
    assert "KeyboardInterrupt" not in text  # the workers did not take the Ctrl-C for their own
    # the bar (hilbridge.cli_progress): runs done of the total, the time so far and left
    assert re.search(r"sweep: runs: +12% \|.*\| 1/8 \d\d:\d\d<\d\d:\d\d", text), text
    assert f"a local cluster on 127.0.0.1, {os.cpu_count()} workers" in stdout
    # scheduler, workers, nannies and their HTTP servers: all on loopback, and whichever HTTP
    # server a probe reached before the cluster closed serves no Prometheus metrics (what each
    # serves is shown without a race by the test below, on a cluster that stays up)
    assert len(seen) >= 3, seen
    assert all(ip == "127.0.0.1" for ip, _ in seen), seen
    http = [s for s in seen.values() if s is not None and s != (None, None)]
    assert all(metrics in (404, None) for _, metrics in http), seen

    first = pq.read_table(out / "results.parquet")
    done = first.num_rows
    assert 1 <= done < 8
    assert first.column("error").null_count == done
    assert not (out / ".results.parquet.partial").exists()

    code, stdout, _ = sweep_here(
        capsys, str(short), "--workers", "0", "--resume", "--out", str(out), "--quiet"
    )
    assert code == 0
    assert f"ran {8 - done} runs (0 failed, {done} kept from the previous results)" in stdout
    table = pq.read_table(out / "results.parquet")
    assert table.column("index").to_pylist() == list(range(8))
    # the kept rows are the rows of the first run, wall time and worker included
    kept = table.take(first.column("index"))
    assert kept.column("worker").to_pylist() == first.column("worker").to_pylist()
    assert kept.column("wall_s").to_pylist() == first.column("wall_s").to_pylist()
    assert_bitwise_equal(table, serial)


def test_a_cluster_without_workers_or_with_other_code_is_refused(
    short: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.parquet").write_bytes(b"an earlier sweep's results")
    args = (str(short), "--connect-timeout", "1", "--out", str(out), "--force")
    with dask_cluster(tmp_path / "cluster", n_workers=0) as cluster:
        code, _, stderr = sweep_here(capsys, *args, "--scheduler", cluster.address)
        assert code == 1
        assert "hilbridge sweep: error: the scheduler has no workers (waited 1 s)" in stderr
        # a worker whose hilbridge differs from this one by a comment
        other = tmp_path / "other"
        for package in ("hilbridge", "firmware_stubs"):
            shutil.copytree(
                REPO / package, other / package, ignore=shutil.ignore_patterns("__pycache__")
            )
        with open(other / "hilbridge" / "units.py", "a") as f:
            f.write("# another version\n")
        cluster.add_worker(env={**os.environ, "PYTHONPATH": str(other)})
        cluster.wait_registered()
        code, _, stderr = sweep_here(capsys, *args, "--scheduler", cluster.address)
    assert code == 1
    assert re.search(r"error: worker tcp://127\.0\.0\.1:\d+ runs other code \(code version", stderr)
    assert "install the same hilbridge on every worker" in stderr
    # refused before anything ran: the results are as they were
    assert (out / "results.parquet").read_bytes() == b"an earlier sweep's results"


#: ``hilbridge sweep``'s LocalCluster (one worker), held up until stdin closes
HOLD_CLUSTER = """
import sys
from hilbridge.sweep.engine import SweepOptions, _cluster
with _cluster(SweepOptions(workers=1)) as client:
    client.wait_for_workers(1, timeout=60)
    print("up", flush=True)
    sys.stdin.read()
"""


def test_the_local_cluster_listens_on_loopback_and_serves_health_only() -> None:
    """The LocalCluster that ``hilbridge sweep`` starts, held up (in a process of its own) while
    every socket it listens on is probed: all on loopback; its HTTP servers (Dask always starts
    them) answer /health and refuse /metrics — no Prometheus metrics, no cluster state."""
    proc = subprocess.Popen(
        [sys.executable, "-c", HOLD_CLUSTER], cwd=REPO, stdin=subprocess.PIPE,
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    try:
        assert proc.stdout is not None
        first = proc.stdout.readline()
        assert first == "up\n", first + proc.communicate(timeout=60)[0]
        addrs = listening_tcp([proc.pid, *descendants(proc.pid)])
        seen = {a: http_statuses(a[1], ("/health", "/metrics")) for a in addrs}
        proc.communicate("", timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0
    # the scheduler's comm and HTTP ports, the nanny's and the worker's comm ports at least
    assert len(seen) >= 4, seen
    assert all(ip == "127.0.0.1" for ip, _ in seen), seen
    http = [s for s in seen.values() if s is not None]
    assert (200, 404) in http, seen
    assert all(s == (200, 404) for s in http), seen
