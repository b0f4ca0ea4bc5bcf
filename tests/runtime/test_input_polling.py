"""The tick's input: one poll(2) for every descriptor, then only the devices whose descriptors
had an event (this tick or the one before) are polled; the rest every tick (real ptys)."""

from __future__ import annotations

import contextlib
import os
import select
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from hilbridge.devices.base import Device, DeviceContext
from hilbridge.devices.endpoints import SerialEndpoint
from hilbridge.log.recorder import Recorder
from hilbridge.model.plant import Plant
from hilbridge.model.vehicle import load_vehicle
from hilbridge.runtime.clock import FastClock
from hilbridge.runtime.emulator import Emulator
from hilbridge.runtime.step import PhysicsStep
from hilbridge.sensors.suite import SensorSuite
from hilbridge.transports.poller import Poller
from hilbridge.transports.pty import PtyPort

MS = 1_000_000


class Line(Device):
    """A pty that records what it read and how often it was polled."""

    def __init__(self, name: str, ctx: DeviceContext, port: PtyPort, *, watch: bool) -> None:
        super().__init__(name, ctx)
        self.port = self.own(port)
        self.watch = watch
        self.polls = 0
        self.got = b""

    def poll(self, t_ns: int) -> None:
        self.polls += 1
        super().poll(t_ns)

    def receive(self, t_ns: int) -> Iterable[Any]:
        self.got += self.port.read(t_ns)
        return ()

    def input_fds(self) -> tuple[int, ...] | None:
        return (self.port.fileno(),) if self.watch else None

    def endpoint(self) -> SerialEndpoint:
        return SerialEndpoint(self.port.path, self.port.baud, "test")


def _until(emu: Emulator, k: list[int], done: Any, limit: int = 2000) -> None:
    """Tick until ``done()`` (a pty's bytes cross through the kernel asynchronously)."""
    for _ in range(limit):
        emu.tick(k[0] * MS)
        k[0] += 1
        if done():
            return
        time.sleep(0.0005)
    raise AssertionError("the condition never held")


def test_a_device_is_polled_only_when_its_descriptors_had_events(tmp_path: Path) -> None:
    vehicle = load_vehicle("adelaide_auv")
    plant = Plant(vehicle, MS, 0)
    poller = Poller()
    with Recorder(tmp_path / "emu.mcap") as rec:
        ctx = DeviceContext(
            recorder=rec,
            wall_ns=time.time_ns,
            truth=plant.last_truth,
            thrust_command=lambda: plant.command,
            poller=poller,
        )
        watched = Line("watched", ctx, PtyPort(tmp_path / "w", 115200, poller=poller), watch=True)
        always = Line("always", ctx, PtyPort(tmp_path / "a", 115200, poller=poller), watch=False)
        step = PhysicsStep(plant, SensorSuite.from_profile(vehicle, 0), rec, truth_every=100)
        emu = Emulator(step, [watched, always], rec, FastClock(), poller=poller)
        k = [0]
        try:
            for _ in range(5):  # no client: a hang-up on each tick, so each tick polls
                emu.tick(k[0] * MS)
                k[0] += 1
            assert watched.polls == always.polls == 5 and not watched.port.connected

            client = os.open(tmp_path / "w", os.O_RDWR | os.O_NONBLOCK | os.O_NOCTTY)
            # the first tick without the hang-up polls it (the tick before had one): it
            # learns that a client came
            _until(emu, k, lambda: watched.port.connected)
            polls = watched.polls
            for _ in range(20):  # quiet: not polled at all; the other device every tick
                emu.tick(k[0] * MS)
                k[0] += 1
            assert watched.polls == polls and always.polls == k[0]

            os.write(client, b"$HELLO\r\n")
            _until(emu, k, lambda: watched.got == b"$HELLO\r\n")
            assert watched.polls > polls

            os.close(client)  # gone: a hang-up again, noticed
            _until(emu, k, lambda: not watched.port.connected)
        finally:
            emu.close()


def test_the_poller_reports_what_poll_2_does_and_forgets_what_it_unregisters() -> None:
    """The one check per tick (epoll on Linux) against poll(2) itself, on real pipes: the same
    descriptors ready with the same bits (input, and a writer gone: POLLHUP); registering a
    descriptor twice is harmless, unregistering one twice or one never registered too, and a
    descriptor number reused after a close (the port unregisters it first) is watched anew."""
    poller, ref = Poller(), select.poll()
    pipes = [os.pipe() for _ in range(3)]
    try:
        for r, _ in pipes:
            poller.register(r)
            ref.register(r, select.POLLIN)
        poller.register(pipes[0][0])  # again
        poller.poll()
        assert poller.events == {} and ref.poll(0) == []
        os.write(pipes[1][1], b"x")
        os.close(pipes[2][1])  # a hang-up
        poller.poll()
        assert poller.events == dict(ref.poll(0))
        assert set(poller.events) == {pipes[1][0], pipes[2][0]}
        poller.unregister(pipes[1][0])
        poller.unregister(pipes[1][0])
        poller.unregister(12345)
        poller.poll()
        assert set(poller.events) == {pipes[2][0]}
        old = pipes[2][0]
        poller.unregister(old)
        os.close(old)
        r, w = os.pipe()  # most likely the same number again
        pipes[2] = (r, w)
        poller.register(r)
        poller.poll()
        assert poller.events == {}
        os.write(w, b"y")
        poller.poll()
        assert poller.events == {r: select.POLLIN}
    finally:
        for r, w in pipes:
            for fd in (r, w):
                with contextlib.suppress(OSError):
                    os.close(fd)
