"""Whatever the onboard side sends, on any port, the emulator counts it, logs it and goes on.

Random and mutated-valid input into every device of a running emulator (fast clock): serial
bytes into each sensor's pty and the slcan adapter, arbitrary frames on a virtual CAN bus, and
garbage datagrams into the MAVLink endpoint.
"""

from __future__ import annotations

import contextlib
import os
import socket
import time
from collections.abc import Iterator
from pathlib import Path

import can
import pytest
import serial
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hilbridge.log.recorder import Recorder
from hilbridge.model.vehicle import Vehicle
from hilbridge.profiles.bridge import BridgeInfo, BridgeProfile, CanBus, Mavlink, SerialDevice
from hilbridge.runtime.bridge import Parts, build
from hilbridge.runtime.clock import FastClock
from tests.integration.bridge_process import free_udp_port

MS = 1_000_000
SERIAL = ("adxl202", "compass", "pressure", "dvl", "altimeter", "gps")
VALID = [
    b"$ADXL,1,1000,1000,2000*00\r\n",
    b"s?\r",
    b"go\r",
    b"h\r",
    b"sdo=n\r",
    b"$PTNT,HPR*78\r\n",
    b"t2014A0B0C0D\r",
    b"O\r",
    b"C\r",
    b"S6\r",
    b"V\r",
]


class Rig:
    def __init__(self, tmp: Path, vehicle: Vehicle) -> None:
        self.port = free_udp_port()
        self.listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.listener.bind(("127.0.0.1", self.port))
        self.listener.setblocking(False)
        profile = BridgeProfile(
            BridgeInfo("fuzz", run_dir=str(tmp / "run")),
            can=CanBus(transport="virtual:fuzz"),
            serial={n: SerialDevice(baud=115200) for n in SERIAL},
            mavlink=Mavlink(url=f"udpout:127.0.0.1:{self.port}"),
        )
        self.rec = Recorder(tmp / "fuzz.mcap")
        self.parts: Parts = build(
            vehicle, profile, self.rec, FastClock(), seed=2, run_dir=tmp / "run"
        )
        ep = self.parts.emulator.endpoints().to_json()["devices"]
        self.ports = {n: serial.Serial(ep[n]["path"], 115200, timeout=0) for n in SERIAL}
        self.can = can.Bus(interface="virtual", channel="fuzz")
        self.t = 0
        self.emulator_addr: tuple[str, int] | None = None

    def tick(self, n: int = 5) -> None:
        for _ in range(n):
            self.parts.emulator.tick(self.t)
            self.t += MS

    def close(self) -> None:
        for p in self.ports.values():
            p.close()
        self.can.shutdown()
        self.parts.emulator.close()
        self.rec.close()
        self.listener.close()


@pytest.fixture(scope="module")
def rig(tmp_path_factory: pytest.TempPathFactory, vehicle: Vehicle) -> Iterator[Rig]:
    r = Rig(tmp_path_factory.mktemp("fuzz"), vehicle)
    yield r
    r.close()


def mutated(data: bytes, flips: list[tuple[int, int]]) -> bytes:
    out = bytearray(data)
    for pos, value in flips:
        if out:
            out[pos % len(out)] = value
    return bytes(out)


serial_input = st.one_of(
    st.binary(max_size=300),
    st.builds(
        mutated,
        st.sampled_from(VALID),
        st.lists(st.tuples(st.integers(0, 64), st.integers(0, 255)), max_size=4),
    ),
)
frames = st.builds(
    lambda i, ext, d: can.Message(
        arbitration_id=i if ext else i & 0x7FF, is_extended_id=ext, data=d
    ),
    st.integers(0, 0x1FFFFFFF),
    st.booleans(),
    st.binary(max_size=8),
)


@settings(
    max_examples=int(os.environ.get("HILBRIDGE_FUZZ_EXAMPLES", "40")),
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(
    st.sampled_from(SERIAL),
    serial_input,
    st.lists(frames, max_size=5),
    st.binary(min_size=1, max_size=280),
)
def test_any_input_is_survived(
    rig: Rig, device: str, data: bytes, msgs: list[can.Message], datagram: bytes
) -> None:
    rig.ports[device].write(data)
    for m in msgs:
        rig.can.send(m)
    if rig.emulator_addr is None:  # the endpoint's address: where its telemetry comes from
        rig.tick(20)
        with contextlib.suppress(BlockingIOError):  # nothing yet: try again next example
            rig.emulator_addr = rig.listener.recvfrom(4096)[1]

    if rig.emulator_addr is not None:
        rig.listener.sendto(datagram, rig.emulator_addr)
    time.sleep(0.002)
    rig.tick()  # must not raise


def test_the_emulator_still_works_after_the_fuzzing(rig: Rig) -> None:
    # malformed input on each device named below, here too: under pytest-xdist this test may
    # run on another worker than the fuzzing (its own rig, with nothing rejected yet)
    for device in ("adxl202", "gps"):
        rig.ports[device].write(b"\x00\xff$GARBAGE,1*ZZ\r\n")
    rig.can.send(can.Message(arbitration_id=0x201, data=b"\x30\xd2\x04", is_extended_id=False))
    end = time.monotonic() + 20.0
    while rig.emulator_addr is None:  # the endpoint's address: where its telemetry comes from
        assert time.monotonic() < end, "no MAVLink telemetry in 20 s"
        rig.tick(20)
        with contextlib.suppress(BlockingIOError):
            rig.emulator_addr = rig.listener.recvfrom(4096)[1]
    rig.listener.sendto(b"\xfd\x09garbage, not a MAVLink frame", rig.emulator_addr)
    time.sleep(0.002)
    rig.tick(20)
    rig.ports["compass"].write(b"go\r")
    got = b""
    end = time.monotonic() + 20.0
    # continuous output, whatever format the fuzzing left it in (until then: what was queued)
    while b"$C" not in got and b"$HCHDT" not in got:
        assert time.monotonic() < end, f"no compass output after go: {got[-200:]!r}"
        rig.tick(50)
        got += rig.ports["compass"].read(4096)
    counters = {d.name: d.counters() for d in rig.parts.emulator.devices}
    bad = {n: sum(v for k, v in c.items() if k.startswith("bad_")) for n, c in counters.items()}
    assert all(bad[n] > 0 for n in ("thrusters", "mavlink", "adxl202", "gps")), bad
