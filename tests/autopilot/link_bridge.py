"""A bridge with an autopilot link (ArduPilot JSON or PX4 HIL) for the tests, the opt-in SITL
flights and the benchmarks: in this process on a free port, its loop in a thread
(:func:`link_bridge`), or ``hilbridge run`` as a process of its own on a shipped bridge
profile with this test's edits (:func:`run_process`)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from hilbridge.devices.base import Device
from hilbridge.log.recorder import Recorder
from hilbridge.log.sink import RecorderLink
from hilbridge.model.vehicle import load_vehicle
from hilbridge.profiles.bridge import Autopilot, BridgeProfile, Mavlink, load_bridge_profile
from hilbridge.runtime.bridge import Parts, build
from hilbridge.runtime.clock import FastClock
from hilbridge.runtime.emulator import Emulator
from tests.integration.bridge_process import REPO, free_tcp_port, free_udp_port


@dataclass
class LinkBridge:
    parts: Parts
    port: int
    run_dir: Path
    mcap: Path

    @property
    def emulator(self) -> Emulator:
        return self.parts.emulator

    @property
    def link(self) -> Device:
        return next(d for d in self.parts.devices if d.name == "autopilot")


def ardusub_bridge(**serial: bool) -> BridgeProfile:
    """The shipped ardusub bridge, with only the serial devices named (True) kept."""
    shipped = load_bridge_profile("ardusub")
    return replace(
        shipped,
        serial={k: v for k, v in shipped.serial.items() if serial.get(k)},
        mavlink=Mavlink(enabled=False),
    )


def px4_bridge(**serial: bool) -> BridgeProfile:
    """The shipped px4 bridge, with only the serial devices named (True) kept."""
    shipped = load_bridge_profile("px4")
    return replace(
        shipped,
        serial={k: v for k, v in shipped.serial.items() if serial.get(k)},
        mavlink=Mavlink(enabled=False),
    )


@contextmanager
def link_bridge(
    tmp: Path,
    *,
    vehicle: str = "bluerov2_heavy",
    bridge: BridgeProfile | None = None,
    seed: int = 7,
    duration_s: float | None = None,
    port: int | None = None,
    recorder_process: bool = False,
) -> Iterator[LinkBridge]:
    """The bridge (default: the ardusub bridge without its ptys) built and looping in a
    thread until the block ends (or ``duration_s`` of model time); the log closed after. The
    link listens on ``port`` (default: a free one). ``recorder_process``: the recorder in a
    process of its own (:class:`~hilbridge.log.sink.RecorderLink`, as ``hilbridge run`` has
    it: the deferred records formatted there), else in this one."""
    profile = bridge or ardusub_bridge()
    if port is None:
        port = free_tcp_port() if profile.autopilot.kind == "px4-hil" else free_udp_port()
    profile = replace(profile, autopilot=replace(profile.autopilot, port=port))
    assert isinstance(profile.autopilot, Autopilot)
    mcap = tmp / "link.mcap"
    run_dir = tmp / "run"
    run_dir.mkdir(mode=0o700, parents=True)
    with RecorderLink(mcap) if recorder_process else Recorder(mcap) as rec:
        parts = build(load_vehicle(vehicle), profile, rec, FastClock(), seed=seed, run_dir=run_dir)
        loop = threading.Thread(target=parts.emulator.run, args=(duration_s,), daemon=True)
        loop.start()
        try:
            yield LinkBridge(parts, port, run_dir, mcap)
        finally:
            parts.emulator.stop()
            loop.join(10)
            parts.emulator.close()
        assert not loop.is_alive(), "the lockstep loop did not stop"


@dataclass
class RunProcess:
    """``hilbridge run`` in a process of its own (:func:`run_process`)."""

    proc: subprocess.Popen[str]
    mcap: Path
    endpoints_path: Path
    run_dir: Path

    def endpoints(self, timeout_s: float = 60.0) -> dict[str, object]:
        """The endpoints it announced, once it has (an AssertionError if it exits first)."""
        deadline = time.monotonic() + timeout_s
        while not self.endpoints_path.exists():
            assert self.proc.poll() is None, self.proc.stderr.read() if self.proc.stderr else ""
            assert time.monotonic() < deadline, "no endpoints.json"
            time.sleep(0.05)
        return dict(json.loads(self.endpoints_path.read_text()))

    def stop(self, timeout_s: float = 60.0) -> tuple[str, str]:
        """Ctrl-C (its log is finished), and what it printed: (stdout, stderr)."""
        self.proc.send_signal(signal.SIGINT)
        out, err = self.proc.communicate(timeout=timeout_s)
        return out or "", err or ""


@contextmanager
def run_process(
    tmp: Path,
    bridge: str,
    *,
    vehicle: str = "bluerov2_heavy",
    edits: Mapping[str, str] | None = None,
    env: Mapping[str, str] | None = None,
    merge_stderr: bool = False,
) -> Iterator[RunProcess]:
    """``hilbridge run --vehicle VEHICLE --bridge <the shipped BRIDGE profile>`` with its run
    directory under ``tmp`` and each text of ``edits`` in the profile replaced (e.g. ``{"port
    = 0 ": "port = 9123 "}``); ``env`` added to this process's environment; stdout piped
    (stderr too, or into stdout with ``merge_stderr``). Stopped by SIGINT at the end if it
    still runs (killed if that does not end it)."""
    text = (REPO / "profiles" / "bridges" / f"{bridge}.toml").read_text()
    run_dir = tmp / "run"
    for old, new in {**(edits or {}), 'run_dir = ""': f'run_dir = "{run_dir}"'}.items():
        assert old in text, f"{bridge}.toml has no {old!r}"
        text = text.replace(old, new)
    profile = tmp / f"{bridge}.toml"
    profile.write_text(text)
    mcap, endpoints = tmp / "run.mcap", tmp / "endpoints.json"
    argv = ["run", "--vehicle", vehicle, "--bridge", str(profile), "--out", str(mcap)]
    proc = subprocess.Popen(
        [sys.executable, "-m", "hilbridge.cli", *argv, "--endpoints", str(endpoints)],
        env={**os.environ, **(env or {}), "PYTHONPATH": str(REPO)},
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT if merge_stderr else subprocess.PIPE,
        text=True,
    )
    try:
        yield RunProcess(proc, mcap, endpoints, run_dir)
    finally:
        stop_process(proc, signal.SIGINT, 60.0)
        for stream in (proc.stdout, proc.stderr):
            if stream is not None:
                stream.close()


def stop_process(
    proc: subprocess.Popen[Any], sig: int = signal.SIGTERM, wait_s: float = 10.0
) -> None:
    """``sig`` to ``proc`` if it still runs, and a kill if it has not ended ``wait_s`` later."""
    if proc.poll() is not None:
        return
    proc.send_signal(sig)
    try:
        proc.wait(wait_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(10)
