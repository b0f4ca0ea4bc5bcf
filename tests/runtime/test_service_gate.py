"""The emulator's service gate (Device.service_gate): a gated device's service is called on
the ticks its port has bytes or answers queued, and only then; an ungated one's every tick."""

from __future__ import annotations

import time
from pathlib import Path

from hilbridge.devices.base import Device, DeviceContext
from hilbridge.devices.endpoints import SerialEndpoint
from hilbridge.log.recorder import Recorder
from hilbridge.model.plant import Plant
from hilbridge.model.vehicle import load_vehicle
from hilbridge.runtime.clock import FastClock
from hilbridge.runtime.emulator import Emulator
from hilbridge.runtime.step import PhysicsStep
from hilbridge.sensors.suite import SensorSuite
from hilbridge.transports.pty import PtyPort

MS = 1_000_000


class Talker(Device):
    """Writes 10 bytes on its pty every ``every`` ticks (from emit, the emulator's service
    call); counts the service calls it gets and the bytes its port released."""

    def __init__(self, name: str, ctx: DeviceContext, port: PtyPort, gated: bool) -> None:
        super().__init__(name, ctx)
        self.port = self.own(port)
        self.gated = gated
        self.calls: list[int] = []
        self.released = 0

    def service_gate(self) -> PtyPort | None:
        return self.port if self.gated else None

    def service(self, t_ns: int) -> None:
        self.calls.append(t_ns)
        self.released += self.port.service(t_ns)

    def write(self, t_ns: int) -> None:
        self.port.write(b"0123456789", t_ns)

    def endpoint(self) -> SerialEndpoint:
        return SerialEndpoint(str(self.port.link), self.port.baud, "test")


def test_a_gated_device_is_serviced_only_while_its_port_has_output(tmp_path: Path) -> None:
    vehicle = load_vehicle("adelaide_auv")
    plant = Plant(vehicle, MS, 0)
    with Recorder(tmp_path / "emu.mcap") as rec:
        ctx = DeviceContext(rec, time.time_ns, plant.last_truth, lambda: plant.command)
        # 115200 baud: 10 bytes take 868 µs on the line, gone by the next tick
        gated = Talker("gated", ctx, PtyPort(tmp_path / "g", 115_200), gated=True)
        every = Talker("every", ctx, PtyPort(tmp_path / "e", 115_200), gated=False)
        step = PhysicsStep(plant, SensorSuite.from_profile(vehicle, 0), rec, truth_every=100)
        emu = Emulator(step, [gated, every], rec, FastClock())
        try:
            for k in range(30):
                if k % 10 == 3:  # queued before the tick: its service releases it then
                    gated.write(k * MS)
                    every.write(k * MS)
                emu.tick(k * MS)
        finally:
            emu.close()
    assert every.calls == [k * MS for k in range(30)]
    # each write's tick (the bytes' last bit not yet out) and the next (they leave)
    assert gated.calls == [k * MS for k in (3, 4, 13, 14, 23, 24)]
    assert gated.released == every.released == 30
