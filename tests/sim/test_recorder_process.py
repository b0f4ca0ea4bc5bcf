"""`hilbridge sim --log-process`, logging through a recorder process
(:func:`hilbridge.sim.open_log`): the same file as the inline writer, and as robust as
`hilbridge run` (a killed sim leaves a readable log, a dead recorder is an error, no process
left behind, backpressure instead of loss)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from hilbridge.log.reader import open_log
from hilbridge.log.schemas import LogLevel
from hilbridge.log.sink import RecorderLink

REPO = Path(__file__).resolve().parents[2]


def sim(out: Path, *extra: str) -> subprocess.Popen[bytes]:
    """`hilbridge sim` in a session of its own (so that its whole group can be found)."""
    return subprocess.Popen(
        [sys.executable, "-m", "hilbridge.cli", "sim", "--quiet", "--out", str(out), *extra],
        env={**os.environ, "PYTHONPATH": str(REPO)},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )


def records(path: Path) -> list[tuple[str, int, int, int, bytes]]:
    with open_log(str(path)) as log:
        return [
            (m.topic, m.log_time_ns, m.publish_time_ns, m.sequence, m.data)
            for m in log.iter_messages(raw=True)
        ]


def group_gone(pgid: int, timeout_s: float = 30.0) -> bool:
    """Whether every process of group ``pgid`` has exited within ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.05)
    return False


def children(pid: int) -> list[int]:
    with open(f"/proc/{pid}/task/{pid}/children") as f:
        return [int(p) for p in f.read().split()]


def wait_logging(out: Path, proc: subprocess.Popen[bytes], size: int = 64 << 10) -> None:
    """Until the log holds ``size`` bytes (more than its header and profiles: a chunk, the
    loop is flying)."""
    deadline = time.monotonic() + 120
    while not (out.exists() and out.stat().st_size >= size):
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else b""
        assert time.monotonic() < deadline, "the sim wrote no chunk in 120 s"
        time.sleep(0.05)


def test_recorder_process_writes_the_inline_file(tmp_path: Path) -> None:
    """Same seed: the same messages (topic, times, sequence, bytes) and the same file."""
    a, b = tmp_path / "process.mcap", tmp_path / "inline.mcap"
    for out, extra in ((a, ("--log-process",)), (b, ())):
        p = sim(out, "--duration", "3", "--seed", "7", *extra)
        _, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
    ra, rb = records(a), records(b)
    assert len(ra) > 3000  # truth every step, the pose, every sensor
    assert {r[0] for r in ra} >= {"/truth/state", "/truth/pose", "/events", "/sensors/adxl202"}
    assert ra == rb
    assert a.read_bytes() == b.read_bytes()


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT])
def test_a_killed_sim_leaves_a_readable_log(tmp_path: Path, sig: signal.Signals) -> None:
    """SIGKILL of the sim alone (its recorder sees the pipe close) or Ctrl-C of the group:
    a complete file of everything up to the kill, and no process left."""
    out = tmp_path / "k.mcap"
    p = sim(out, "--duration", "3000", "--log-process")
    wait_logging(out, p)
    if sig == signal.SIGKILL:
        os.kill(p.pid, sig)
    else:
        os.killpg(p.pid, sig)
    rc = p.wait(60)
    assert rc == (-9 if sig == signal.SIGKILL else 130)
    assert group_gone(p.pid), "a process of the sim outlived it"
    with open_log(str(out)) as log:
        assert not log.truncated  # the recorder finished the file: summary and footer
        truth = [m.log_time_ns for m in log.iter_messages(["/truth/state"], raw=True)]
    assert len(truth) > 1000
    assert truth == sorted(truth)


@pytest.mark.parametrize("mode", [(), ("--log-process",)], ids=["inline", "process"])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_a_stop_signal_ends_the_sim_at_a_pump_with_every_record_whole(
    tmp_path: Path, sig: signal.Signals, mode: tuple[str, ...]
) -> None:
    """The signal is handled, not raised inside a record's write (where a KeyboardInterrupt
    once cut a record in half: 'bad marshal data' in the recorder), and sent to the whole group
    (a supervisor's SIGTERM, a closed terminal's SIGHUP) it does not end the recorder process
    first: the loop ends at its next pump, says so, and the log is finished and holds every
    step flown."""
    out = tmp_path / "s.mcap"
    p = sim(out, "--duration", "3000", *mode)
    wait_logging(out, p)
    os.killpg(p.pid, sig)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 128 + sig, err
    assert f"hilbridge sim: stopped by {sig.name} at t = " in err.decode()
    assert group_gone(p.pid)
    with open_log(str(out)) as log:
        assert not log.truncated
        truth = [m.log_time_ns for m in log.iter_messages(["/truth/state"], raw=True)]
        last = [m.data["message"] for m in log.iter_messages(["/events"])][-1]
    assert last.startswith("sim: stopped after ") and " of 3000000 steps" in last
    flown = int(last.split()[3])
    assert len(truth) == flown + 1 and flown % 1024 == 1  # stopped at a pump, every step kept
    assert truth == [k * 1_000_000 for k in range(flown + 1)]


def test_the_recorder_s_death_is_an_error(tmp_path: Path) -> None:
    out = tmp_path / "d.mcap"
    p = sim(out, "--duration", "3000", "--log-process")
    wait_logging(out, p)
    (recorder,) = children(p.pid)
    os.kill(recorder, signal.SIGKILL)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 1
    text = err.decode()
    assert "hilbridge sim: error:" in text
    assert "the recorder process died (killed by signal SIGKILL" in text
    assert group_gone(p.pid)


def test_lossless_link_waits_for_a_stalled_recorder(tmp_path: Path) -> None:
    """A recorder that takes nothing for a while (stopped): pump waits, and every message
    reaches the file, where the ordinary link would drop them."""
    out = tmp_path / "b.mcap"
    link = RecorderLink(out, lossless=True, max_backlog=64 << 10, flush_interval_s=float("inf"))
    link.wait_started()
    link.channel("/events", "foxglove.Log")  # schema and channel before the stop
    pid = link._proc.pid
    os.kill(pid, signal.SIGSTOP)
    resume = threading.Timer(0.5, os.kill, (pid, signal.SIGCONT))
    resume.start()
    payload = "x" * 200
    n = 0
    t0 = time.monotonic()
    try:
        for batch in range(200):  # 200 x 100 x ~260 B: 5 MB, pipes' worth while it is stopped
            for i in range(100):
                link.event(n, LogLevel.INFO, payload, name=f"{batch}.{i}")
                n += 1
            link.pump()
        waited = time.monotonic() - t0
    finally:
        resume.join()
    link.close()
    assert link.dropped == 0
    assert waited >= 0.4  # it waited for the stopped recorder
    with open_log(str(out)) as log:
        times = [m.log_time_ns for m in log.iter_messages(["/events"], raw=True)]
    assert times == list(range(n))


def test_one_core_logs_inline(tmp_path: Path) -> None:
    """Inline by default; asked for a recorder process but allowed a single core, inline too:
    a recorder process could only share it."""
    from hilbridge.log.recorder import Recorder
    from hilbridge.sim import open_log

    allowed = os.sched_getaffinity(0)
    if len(allowed) < 2:
        pytest.skip("needs two cores to compare")
    with open_log(str(tmp_path / "default.mcap"), {}) as rec:
        assert isinstance(rec, Recorder)  # the default: inline
    with open_log(str(tmp_path / "two.mcap"), {}, process=True) as rec:
        assert isinstance(rec, RecorderLink)
    os.sched_setaffinity(0, {min(allowed)})
    try:
        with open_log(str(tmp_path / "one.mcap"), {}, process=True) as rec:
            assert isinstance(rec, Recorder)
    finally:
        os.sched_setaffinity(0, allowed)


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="needs two CPUs to place apart")
def test_the_loop_and_its_recorder_process_are_pinned_apart(tmp_path: Path) -> None:
    """As ``hilbridge run`` places them: the loop on the last allowed CPU, the recorder on the
    others (left to the scheduler the two swap cores: 42 us of the loop's CPU a step, not 30)."""
    from hilbridge.sim import open_log as open_sim_log

    allowed = os.sched_getaffinity(0)
    try:
        with open_sim_log(str(tmp_path / "p.mcap"), {}, process=True) as link:
            assert isinstance(link, RecorderLink)
            link.wait_started()
            assert os.sched_getaffinity(0) == {max(allowed)}
            assert os.sched_getaffinity(link.pid) == allowed - {max(allowed)}
    finally:
        os.sched_setaffinity(0, allowed)
    assert open_log(tmp_path / "p.mcap").summary() is not None
