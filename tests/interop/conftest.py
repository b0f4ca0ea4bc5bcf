"""Real logs of every hilbridge writer, made once per session, and the node reader.

The TypeScript reference reader needs node and npm and the pinned packages of
``tests/interop/node`` (``npm ci`` runs here once if ``node_modules`` is missing). Without
node the tests skip, saying why; with ``HILBRIDGE_REQUIRE_NODE=1`` (set by ``.ci/run``) a
missing node or a failed install fails them instead, so CI proves conformance.
"""

from __future__ import annotations

import fcntl
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hilbridge.log.recorder import Recorder
from hilbridge.log.schemas import LOG_SCHEMA_NAME, STATE_SCHEMA_NAME
from hilbridge.log.topics import STATE_TOPIC
from tests.integration.bridge_process import REPO, bridge_profile, cli, fast_run, running_bridge
from tests.interop.readers import NODE_DIR, NodeReader

REQUIRE_NODE = "HILBRIDGE_REQUIRE_NODE"


def _unavailable(reason: str) -> None:
    if os.environ.get(REQUIRE_NODE) == "1":
        pytest.fail(f"{reason} ({REQUIRE_NODE}=1: the reference readers must run)")
    pytest.skip(reason)


@pytest.fixture(scope="session")
def ts() -> NodeReader:
    node, npm = shutil.which("node"), shutil.which("npm")
    if node is None or npm is None:
        _unavailable("node and npm not found: the TypeScript reference reader (@mcap/core) "
                     "needs them (https://nodejs.org)")  # fmt: skip
    assert node is not None and npm is not None
    # one install at a time: parallel workers (pytest -n) or sessions would each run npm ci,
    # which deletes node_modules first, under the others' feet
    with (NODE_DIR / "node_modules.lock").open("w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (NODE_DIR / "node_modules" / "@mcap" / "core").is_dir():
            proc = subprocess.run(
                [npm, "ci", "--ignore-scripts", "--no-audit", "--no-fund"],
                cwd=NODE_DIR, capture_output=True, text=True, timeout=600,
            )  # fmt: skip
            if proc.returncode != 0:
                _unavailable(f"npm ci in {NODE_DIR} failed: {proc.stderr.strip()[-1000:]}")
    return NodeReader(node)


@pytest.fixture(scope="session")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("interop")


def _ok(proc: subprocess.CompletedProcess[str]) -> None:
    assert proc.returncode == 0, proc.stderr + proc.stdout


@pytest.fixture(scope="session")
def sim_log(folder: Path) -> Path:
    out = folder / "sim.mcap"
    _ok(cli("sim", "--out", str(out), "--duration", "8", "--quiet"))
    return out


@pytest.fixture(scope="session")
def run_log(folder: Path) -> Path:
    """``hilbridge run --clock fast``: the live recorder process (sink) behind the emulator."""
    out = folder / "run.mcap"
    (folder / "fast").mkdir()
    _ok(fast_run(folder / "fast", out, 10, camera=True))  # its protobuf images too
    return out


@pytest.fixture(scope="session")
def playback_log(folder: Path, run_log: Path) -> Path:
    out = folder / "playback.mcap"
    _ok(cli("replay", str(run_log), "--mode", "playback", "--clock", "fast",
            "--run-dir", str(folder / "play"), "--endpoints", str(folder / "play.json"),
            "--start-delay", "0", "--out", str(out)))  # fmt: skip
    return out


@pytest.fixture(scope="session")
def resim_log(folder: Path, run_log: Path) -> Path:
    out = folder / "resim.mcap"
    _ok(cli("replay", str(run_log), "--mode", "resim", "--out", str(out)))
    return out


@pytest.fixture(scope="session")
def hil_logs(folder: Path) -> tuple[Path, Path]:
    """A real-time ``hilbridge run`` and the firmware stubs' onboard log of a short step
    experiment against it (slcan on a pty, the ADXL202 and compass ptys)."""
    tmp = folder / "hil"
    tmp.mkdir()
    onboard = tmp / "onboard.mcap"
    with running_bridge(tmp, duration_s=120.0) as bridge:
        cmd = [sys.executable, "-m", "firmware_stubs.step_experiment",
               "--endpoints", str(tmp / "endpoints.json"), "--set", "1", "--hold", "0.4",
               "--stop", "0.6", "--lead-in", "0.3", "--out", str(onboard)]  # fmt: skip
        proc = subprocess.run(
            cmd, cwd=tmp, env={**os.environ, "PYTHONPATH": str(REPO)},
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip
        _ok(proc)
        assert bridge.stop(signal.SIGINT) == 0
    return bridge.mcap, onboard


@pytest.fixture(scope="session")
def recorder_log(folder: Path) -> Path:
    """The Recorder's every record kind: metadata, an attachment, an unused channel, lz4."""
    out = folder / "recorder.mcap"
    with Recorder(out, compression="lz4", chunk_size=4096, metadata={"run": {"seed": "3"}}) as rec:
        state = rec.channel(STATE_TOPIC, STATE_SCHEMA_NAME)
        rec.channel("/never", LOG_SCHEMA_NAME)
        for i in range(2000):
            rec.write(state, i * 1_000_000, b'{"t":%d}' % i)
            if i % 300 == 0:
                rec.event(i * 1_000_000, 2, f"at {i}")
                rec.flush()
        rec.attach("vehicle.toml", (REPO / "profiles/vehicles/adelaide_auv.toml").read_bytes(),
                   media_type="application/toml", log_time_ns=5)  # fmt: skip
        rec.add_metadata("end", {"ok": "1"})
    return out


@pytest.fixture(scope="session")
def killed_log(folder: Path) -> Path:
    """``hilbridge run`` in real time, SIGKILLed with its recorder process mid-run."""
    tmp = folder / "killed"
    tmp.mkdir()
    out, ep = tmp / "run.mcap", tmp / "endpoints.json"
    proc = subprocess.Popen(
        [sys.executable, "-m", "hilbridge.cli", "run", "--bridge", str(bridge_profile(tmp)),
         "--out", str(out), "--endpoints", str(ep), "--run-dir", str(tmp / "run")],
        env={**os.environ, "PYTHONPATH": str(REPO)},
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        start_new_session=True,  # its own group: the emulator and its recorder child
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        # until several chunks are on disk (the recorder ends one at least every 0.5 s)
        while not (out.exists() and out.stat().st_size > 200_000):
            assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
            assert time.monotonic() < deadline, "the run wrote too little"
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(10)
        if proc.stderr:
            proc.stderr.close()
    return out


@pytest.fixture(scope="session")
def cut_logs(folder: Path, run_log: Path) -> list[Path]:
    """Copies of a finished run log cut at many offsets (inside chunks, indexes, summary)."""
    data = run_log.read_bytes()
    offsets = sorted({len(data) * k // 23 for k in range(1, 23)} | {len(data) - 1, 9, 100})
    paths = []
    for offset in offsets:
        p = folder / f"cut_{offset}.mcap"
        p.write_bytes(data[:offset])
        paths.append(p)
    return paths
