"""The MAVLink endpoint against a real pymavlink peer over UDP (and TCP) on 127.0.0.1.

The device is driven directly, ``poll`` and ``service`` at a fake model time, one call per
millisecond; a message's rate is checked by counting what the peer received over so many
simulated seconds. Waiting on sockets is bounded and never asserted on.
"""

from __future__ import annotations

import math
import os
import select
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

from hilbridge.devices.base import DeviceContext
from hilbridge.devices.mavlink_endpoint import MavlinkEndpoint
from hilbridge.estimation.dead_reckoning import NavConfig
from hilbridge.log.reader import open_log
from hilbridge.log.recorder import Recorder
from hilbridge.log.schemas import LogLevel
from hilbridge.log.topics import EVENTS_TOPIC, MAVLINK_RX_TOPIC, MAVLINK_TX_TOPIC
from hilbridge.model.truth import Truth
from hilbridge.profiles.bridge import Mavlink
from hilbridge.protocols.mavlink_telemetry import DEFAULT_RATES_HZ
from hilbridge.sensors.compass import CompassReading
from hilbridge.sensors.pressure import PressureReading
from hilbridge.transports.mavlink import mavlink2, mavutil

MS = 1_000_000
S = 1_000_000_000
MAX_THRUST = 44.1
NAV = NavConfig(max_thrust_n=MAX_THRUST)
GCS_SYSTEM = 255


@dataclass
class MemorySink:
    """What the recorder would get, kept in memory."""

    topics: dict[int, str] = field(default_factory=dict)
    messages: list[tuple[str, int, Any, int | None]] = field(default_factory=list)
    events: list[str] = field(default_factory=list)

    def channel(self, topic: str, schema_name: str) -> int:
        for cid, t in self.topics.items():
            if t == topic:
                return cid
        self.topics[len(self.topics) + 1] = topic
        return len(self.topics)

    def write(
        self, channel_id: int, log_time_ns: int, message: Any, publish_time_ns: int | None = None
    ) -> None:
        self.messages.append((self.topics[channel_id], log_time_ns, message, publish_time_ns))

    def event(
        self,
        log_time_ns: int,
        level: LogLevel,
        message: str,
        name: str = "hilbridge",
        file: str = "",
        line: int = 0,
        publish_time_ns: int | None = None,
    ) -> None:
        self.events.append(message)

    def on(self, topic: str) -> list[dict[str, Any]]:
        return [m for t, _, m, _ in self.messages if t == topic]


@dataclass
class Vehicle:
    """The parts of the emulator a device sees: truth and thrust commands."""

    truth: Truth = Truth(
        0,
        (10.0, -5.0, 2.0, 0.0, 0.0, 1.0),
        (0.0,) * 6,
        (0.0,) * 6,
        (0.0,) * 4,
        (0.0,) * 4,
        (0.0, 0.0, 0.0),
    )
    thrust: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)


def make_ctx(sink: Any, vehicle: Vehicle) -> DeviceContext:
    return DeviceContext(
        recorder=sink,
        wall_ns=time.time_ns,
        truth=lambda: vehicle.truth,
        thrust_command=lambda: vehicle.thrust,
        thruster_names=("a", "b", "c", "d"),
    )


@pytest.fixture
def gcs() -> Iterator[Any]:
    """A ground station listening on a free UDP port of 127.0.0.1."""
    conn = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=GCS_SYSTEM)
    yield conn
    conn.close()


@pytest.fixture
def vehicle() -> Vehicle:
    return Vehicle()


@pytest.fixture
def sink() -> MemorySink:
    return MemorySink()


@pytest.fixture
def make_device(
    gcs: Any, sink: MemorySink, vehicle: Vehicle
) -> Iterator[Callable[..., MavlinkEndpoint]]:
    made: list[MavlinkEndpoint] = []

    def make(**profile: Any) -> MavlinkEndpoint:
        port = gcs.port.getsockname()[1]
        profile.setdefault("url", f"udpout:127.0.0.1:{port}")
        dev = MavlinkEndpoint("mavlink", make_ctx(sink, vehicle), Mavlink(**profile), NAV)
        made.append(dev)
        return dev

    yield make
    for dev in made:
        dev.close()


def run(dev: MavlinkEndpoint, start_ns: int, end_ns: int, peer: Any = None) -> list[Any]:
    """Tick the device every ms of model time; with a ``peer``, return all it received (read
    every 100 ms of model time, so that its socket's buffer never overflows)."""
    got: list[Any] = []
    for t in range(start_ns, end_ns, MS):
        dev.poll(t)
        dev.service(t)
        if peer is not None and t % (100 * MS) == 0:
            while (msg := peer.recv_msg()) is not None:
                got.append(msg)
    return got + drain(peer) if peer is not None else got


def drain(conn: Any, quiet_s: float = 0.05, max_s: float = 5.0) -> list[Any]:
    """Everything the peer has received, until it has been quiet for ``quiet_s``."""
    out: list[Any] = []
    end = time.monotonic() + max_s
    while time.monotonic() < end:
        msg = conn.recv_msg()
        if msg is not None:
            out.append(msg)
        elif not conn.select(quiet_s):
            break
    return out


def deliver(dev: MavlinkEndpoint, t_ns: int, max_s: float = 2.0) -> None:
    """Wait (bounded) until what the peer sent is readable, then poll it in."""
    select.select([dev.link.fileno()], [], [], max_s)
    dev.poll(t_ns)


def of_type(msgs: list[Any], name: str) -> list[Any]:
    return [m for m in msgs if m.get_type() == name]


def counts(msgs: list[Any]) -> dict[str, int]:
    out: dict[str, int] = {}
    for m in msgs:
        out[m.get_type()] = out.get(m.get_type(), 0) + 1
    return out


def connect(dev: MavlinkEndpoint, gcs: Any) -> list[Any]:
    """The first 300 ms of ticks (every stream has been due once: the last, SYSTEM_TIME, at
    250 ms, DEFAULT_OFFSETS_S): the ground station hears us and learns where we are."""
    for t in range(0, 300 * MS, MS):
        dev.service(t)
    return drain(gcs)


# --- what goes out -------------------------------------------------------------------------------


def test_heartbeat_and_endpoint(make_device: Callable[..., MavlinkEndpoint], gcs: Any) -> None:
    dev = make_device()
    port = gcs.port.getsockname()[1]
    assert dev.endpoint().to_json() == {
        "kind": "mavlink",
        "url": f"udpin:127.0.0.1:{port}",
        "system_id": 1,
        "component_id": 1,
        "transport": f"udpout:127.0.0.1:{port}",
        "signed": False,
    }
    beats = of_type(connect(dev, gcs), "HEARTBEAT")
    assert len(beats) == 1
    hb = beats[0]
    assert hb.type == mavlink2.MAV_TYPE_SUBMARINE
    assert hb.autopilot == mavlink2.MAV_AUTOPILOT_GENERIC
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    assert hb.get_msgbuf()[0] == 0xFD  # MAVLink 2


def test_each_message_at_its_rate(make_device: Callable[..., MavlinkEndpoint], gcs: Any) -> None:
    rates = dict(DEFAULT_RATES_HZ, ATTITUDE=20.0, SYSTEM_TIME=2.0, VFR_HUD=0.0)
    dev = make_device(rates_hz=rates)
    got = counts(run(dev, 0, 10 * S, gcs))
    assert got == {name: round(10 * hz) for name, hz in rates.items() if hz}


def test_every_message_has_the_next_sequence_number_no_loss_counted(
    make_device: Callable[..., MavlinkEndpoint], gcs: Any
) -> None:
    """MAVLink's ``seq`` + 1 mod 256 per message sent (mavlink.io, packet serialization; the
    link sends with pymavlink's ``MAVLink.send``, which counts): over more than 256 messages
    the ground station's own loss counter stays at 0."""
    got = run(make_device(), 0, 10 * S, gcs)
    assert len(got) > 256
    seqs = [m.get_seq() for m in got]
    assert seqs == [(seqs[0] + k) % 256 for k in range(len(got))]
    assert (gcs.mav_loss, gcs.packet_loss()) == (0, 0)


def test_values_follow_the_readings(
    make_device: Callable[..., MavlinkEndpoint], gcs: Any, vehicle: Vehicle
) -> None:
    dev = make_device()
    vehicle.thrust = (MAX_THRUST, -MAX_THRUST / 2, 0.0, 0.0)
    dev.on_reading(
        "compass",
        CompassReading(0, 123.4, 1.5, -2.5, (20.0, 3.0, -50.0), 21.0, "true", False, False),
        0,
    )
    dev.on_reading("pressure", PressureReading(0, 131_325.0, 3.0), 0)
    msgs = connect(dev, gcs)
    att = of_type(msgs, "ATTITUDE")[0]
    assert att.yaw == pytest.approx(math.radians(123.4), abs=1e-6)
    assert att.pitch == pytest.approx(math.radians(1.5), abs=1e-6)
    assert att.roll == pytest.approx(math.radians(-2.5), abs=1e-6)
    hud = of_type(msgs, "VFR_HUD")[0]
    assert (hud.heading, hud.alt) == (123, -3.0)
    assert of_type(msgs, "GLOBAL_POSITION_INT")[0].hdg == 12340
    assert of_type(msgs, "SCALED_PRESSURE")[0].press_abs == pytest.approx(1313.25)
    assert of_type(msgs, "SCALED_PRESSURE")[0].temperature == 2100
    assert of_type(msgs, "SCALED_IMU")[0].xmag == 200
    servo = of_type(msgs, "SERVO_OUTPUT_RAW")[0]
    assert (servo.servo1_raw, servo.servo2_raw, servo.servo3_raw) == (1900, 1300, 1500)
    assert of_type(msgs, "LOCAL_POSITION_NED")[0].z == 3.0


@pytest.mark.parametrize("use_ground_truth", [False, True])
def test_ground_truth_only_when_configured(
    make_device: Callable[..., MavlinkEndpoint], gcs: Any, use_ground_truth: bool
) -> None:
    dev = make_device(use_ground_truth=use_ground_truth)
    dev.on_reading(
        "compass",
        CompassReading(0, 123.4, 0.0, 0.0, (20.0, 3.0, -50.0), 21.0, "true", False, False),
        0,
    )
    msgs = connect(dev, gcs)
    yaw = of_type(msgs, "ATTITUDE")[0].yaw
    local = of_type(msgs, "LOCAL_POSITION_NED")[0]
    if use_ground_truth:  # the Vehicle fixture's truth: yaw 1 rad at (10, -5, 2)
        assert yaw == pytest.approx(1.0) and (local.x, local.y, local.z) == (10.0, -5.0, 2.0)
    else:
        assert yaw == pytest.approx(math.radians(123.4), abs=1e-6)
        assert (local.x, local.y, local.z) == (0.0, 0.0, 0.0)


def test_no_ground_station_no_harm(make_device: Callable[..., MavlinkEndpoint], gcs: Any) -> None:
    dev = make_device()
    gcs.close()  # the port it sends to is now closed
    run(dev, 0, 3 * S)
    assert dev.counters()["tx"] == sum(round(3 * hz) for hz in DEFAULT_RATES_HZ.values())


# --- what comes in -------------------------------------------------------------------------------


def test_timesync_answered(make_device: Callable[..., MavlinkEndpoint], gcs: Any) -> None:
    dev = make_device()
    connect(dev, gcs)
    gcs.mav.timesync_send(0, 123_456_789)
    deliver(dev, 1_234_567_000)
    reply = of_type(drain(gcs), "TIMESYNC")
    assert [(m.tc1, m.ts1) for m in reply] == [(1_234_567_000, 123_456_789)]
    gcs.mav.timesync_send(42, 1)  # a reply to a request we never made: not answered
    deliver(dev, 2 * S)
    assert of_type(drain(gcs), "TIMESYNC") == []


def command(gcs: Any, cmd: int, p1: float, p2: float = 0.0, target: int = 1) -> None:
    gcs.mav.command_long_send(target, 1, cmd, 0, p1, p2, 0, 0, 0, 0, 0)


def test_set_message_interval(make_device: Callable[..., MavlinkEndpoint], gcs: Any) -> None:
    dev = make_device()
    connect(dev, gcs)
    att = mavlink2.MAVLINK_MSG_ID_ATTITUDE
    set_interval = mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL

    def rate_over_5s(start_s: int, interval_us: float) -> tuple[int, int]:
        command(gcs, set_interval, att, interval_us)
        deliver(dev, start_s * S)
        msgs = run(dev, start_s * S, (start_s + 5) * S, gcs)
        acks = [m.result for m in of_type(msgs, "COMMAND_ACK") if m.command == set_interval]
        assert acks == [mavlink2.MAV_RESULT_ACCEPTED]
        return len(of_type(msgs, "ATTITUDE")), len(of_type(msgs, "HEARTBEAT"))

    assert rate_over_5s(1, 500_000) == (10, 5)  # 2 Hz; the others unchanged
    assert rate_over_5s(6, -1) == (0, 5)  # disabled
    assert rate_over_5s(11, 0) == (50, 5)  # the profile's 10 Hz again
    command(gcs, set_interval, 27, 100_000)  # RAW_IMU: not something we send
    deliver(dev, 16 * S)
    acks = of_type(drain(gcs), "COMMAND_ACK")
    assert [(a.result, a.target_system) for a in acks] == [(mavlink2.MAV_RESULT_DENIED, GCS_SYSTEM)]


def test_get_interval_and_other_commands(
    make_device: Callable[..., MavlinkEndpoint], gcs: Any
) -> None:
    dev = make_device()
    connect(dev, gcs)
    command(gcs, mavlink2.MAV_CMD_GET_MESSAGE_INTERVAL, mavlink2.MAVLINK_MSG_ID_VFR_HUD)
    command(gcs, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    command(gcs, mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, 30, -1, target=7)  # not for us
    for _ in range(3):
        deliver(dev, S)
    msgs = drain(gcs)
    assert [(m.message_id, m.interval_us) for m in of_type(msgs, "MESSAGE_INTERVAL")] == [
        (mavlink2.MAVLINK_MSG_ID_VFR_HUD, 250_000)
    ]
    assert [(a.command, a.result) for a in of_type(msgs, "COMMAND_ACK")] == [
        (mavlink2.MAV_CMD_GET_MESSAGE_INTERVAL, mavlink2.MAV_RESULT_ACCEPTED),
        (mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, mavlink2.MAV_RESULT_UNSUPPORTED),
    ]
    assert dev.schedule.rate_hz("ATTITUDE") == 10.0
    assert dev.counters()["rx_not_for_us"] == 1


def test_request_data_stream(make_device: Callable[..., MavlinkEndpoint], gcs: Any) -> None:
    dev = make_device()
    connect(dev, gcs)
    run(dev, 300 * MS, S, gcs)  # up to 1 s: ATTITUDE's next is at 1.02 s, on its grid
    gcs.mav.request_data_stream_send(1, 1, mavlink2.MAV_DATA_STREAM_POSITION, 1, 1)
    deliver(dev, S)
    got = counts(run(dev, S, 5 * S, gcs))
    assert (got["GLOBAL_POSITION_INT"], got["LOCAL_POSITION_NED"], got["ATTITUDE"]) == (4, 4, 40)
    gcs.mav.request_data_stream_send(1, 1, mavlink2.MAV_DATA_STREAM_ALL, 0, 0)  # stop all
    deliver(dev, 5 * S)
    assert counts(run(dev, 5 * S, 8 * S, gcs)) == {"HEARTBEAT": 3}


def test_garbage_counted_logged_and_survived(
    make_device: Callable[..., MavlinkEndpoint], gcs: Any, sink: MemorySink
) -> None:
    dev = make_device()
    connect(dev, gcs)
    ours = next(iter(gcs.clients))
    good = gcs.mav.timesync_encode(0, 7).pack(gcs.mav)
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0xFF
    for junk in (b"\x00garbage, not MAVLink\r\n", bytes(bad_crc), good[:7], bytes(range(256))):
        gcs.port.sendto(junk, ours)
        deliver(dev, S)
    gcs.mav.timesync_send(0, 99)  # and the link still works
    deliver(dev, 2 * S)
    assert [(m.tc1, m.ts1) for m in of_type(drain(gcs), "TIMESYNC")] == [(2 * S, 99)]
    c = dev.counters()
    assert c["bad_bad_checksum"] == 1
    assert c["bad_bad_framing"] >= 3  # the text, the truncated packet, the byte ramp
    assert any("CRC" in e for e in sink.events) and any("prefix" in e for e in sink.events)
    rx = sink.on(MAVLINK_RX_TOPIC)
    assert rx[0]["name"] == "BAD_DATA" and rx[0]["data"] == b"\x00garbage, not MAVLink\r\n".hex()
    assert rx[-1]["name"] == "TIMESYNC" and rx[-1]["fields"]["ts1"] == 99
    status = of_type(run(dev, 2 * S, 3 * S, gcs), "SYS_STATUS")
    assert status[-1].errors_comm == dev.errors_comm() > 0


def test_udpin_learns_its_peer(sink: MemorySink, vehicle: Vehicle) -> None:
    dev = MavlinkEndpoint("mavlink", make_ctx(sink, vehicle), Mavlink(url="udpin:127.0.0.1:0"), NAV)
    try:
        url = dev.endpoint().to_json()["url"]
        assert url.startswith("udpout:127.0.0.1:") and not url.endswith(":0")
        client = mavutil.mavlink_connection(url, source_system=GCS_SYSTEM)
        try:
            run(dev, 0, 2 * S)  # nobody to send to yet
            assert dev.counters()["link_tx_no_peer"] > 0
            client.mav.heartbeat_send(
                mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0
            )
            deliver(dev, 2 * S)
            assert len(of_type(run(dev, 2 * S, 4 * S, client), "HEARTBEAT")) == 2
        finally:
            client.close()
    finally:
        dev.close()


def test_tcpin_serves_a_client_that_comes_back(sink: MemorySink, vehicle: Vehicle) -> None:
    dev = MavlinkEndpoint("mavlink", make_ctx(sink, vehicle), Mavlink(url="tcpin:127.0.0.1:0"), NAV)
    try:
        url = dev.endpoint().to_json()["url"]
        assert url.startswith("tcp:127.0.0.1:")
        for round_ in range(2):
            client = mavutil.mavlink_connection(url, source_system=GCS_SYSTEM)
            try:
                select.select([dev.link.fileno()], [], [], 2.0)  # the client is waiting
                # on HEARTBEAT's grid (its offset, 50 ms): three in three seconds
                start = (4 * round_ + 1) * S + 50 * MS
                assert len(of_type(run(dev, start, start + 3 * S, client), "HEARTBEAT")) == 3
                client.mav.timesync_send(0, round_ + 1)
                deliver(dev, start + 3 * S)
                dev.service(start + 3 * S)
                assert [m.ts1 for m in of_type(drain(client), "TIMESYNC")] == [round_ + 1]
            finally:
                client.close()
            deliver(dev, start + 3 * S)  # sees the close, frees the slot
        assert dev.counters()["link_connects"] == 2
    finally:
        dev.close()


def test_serial_line_never_blocks(sink: MemorySink, vehicle: Vehicle) -> None:
    """On a pty nobody reads, output queues up to a limit, then whole packets are dropped; what
    does get through parses, and a request on the line is answered."""
    master, slave = os.openpty()
    try:
        dev = MavlinkEndpoint(
            "mavlink",
            make_ctx(sink, vehicle),
            Mavlink(url=os.ttyname(slave), rates_hz={"ATTITUDE": 500.0, "SCALED_IMU": 500.0}),
            NAV,
        )
        try:
            assert (
                dev.endpoint().to_json()["url"] is None
            )  # the client is whatever is on the other end
            assert dev.endpoint().to_json()["device"] == os.ttyname(slave)
            run(dev, 0, 10 * S)  # ~400 kB of telemetry
            # what waited more than a second (model time) for the line, or found the queue
            # full, was dropped, whole (which of the two depends on where the kernel's buffer
            # ended: a packet it took in part is never dropped late, the stream stays framed)
            c = dev.counters()
            assert c.get("link_tx_dropped_late", 0) + c.get("link_tx_dropped_backlog", 0) > 0
            assert dev.link.io.pending <= 1.1 * 1000 * 60  # ≤ 1 s of 1000 msg/s
            peer = mavlink2.MAVLink(None, srcSystem=GCS_SYSTEM)
            got: list[Any] = []
            os.set_blocking(master, False)
            for _ in range(10_000):  # what the line holds, then what was queued behind it
                try:
                    data = os.read(master, 65536)
                except BlockingIOError:
                    dev.service(10 * S)
                    if not select.select([master], [], [], 0.2)[0]:
                        break
                    continue
                got += peer.parse_buffer(data) or []
            assert got and not [m for m in got if m.get_type() == "BAD_DATA"]
            os.write(master, peer.timesync_encode(0, 31).pack(peer))
            deliver(dev, 11 * S)
            dev.service(11 * S)
            select.select([master], [], [], 2.0)
            reply = peer.parse_buffer(os.read(master, 65536)) or []
            assert [(m.tc1, m.ts1) for m in reply if m.get_type() == "TIMESYNC"] == [(11 * S, 31)]
        finally:
            dev.close()
    finally:
        os.close(master)
        os.close(slave)


# --- the log -------------------------------------------------------------------------------------


def test_every_message_in_and_out_is_in_the_mcap(
    tmp_path: Path, gcs: Any, vehicle: Vehicle
) -> None:
    path = tmp_path / "mavlink.mcap"
    port = gcs.port.getsockname()[1]
    wall_start = time.time_ns()
    with Recorder(path) as recorder:
        dev = MavlinkEndpoint(
            "mavlink", make_ctx(recorder, vehicle), Mavlink(url=f"udpout:127.0.0.1:{port}"), NAV
        )
        try:
            received = connect(dev, gcs)
            gcs.mav.timesync_send(0, 555)
            deliver(dev, 500 * MS)
            received += run(dev, 500 * MS, 2 * S, gcs)
        finally:
            dev.close()
    log = open_log(path)
    tx = list(log.iter_messages([MAVLINK_TX_TOPIC]))
    rx = list(log.iter_messages([MAVLINK_RX_TOPIC]))
    assert len(tx) == len(received) > 0
    assert [m.data["name"] for m in tx] == [m.get_type() for m in received]
    assert [m.data["data"] for m in tx] == [bytes(m.get_msgbuf()).hex() for m in received]
    assert all(m.publish_time_ns >= wall_start for m in tx)
    assert all(m.log_time_ns == round(m.data["t"] * S) for m in tx)
    reply = next(m for m in tx if m.data["name"] == "TIMESYNC")
    assert reply.log_time_ns == 500 * MS
    assert reply.data["fields"] == {"tc1": 500 * MS, "ts1": 555}
    assert reply.data["msgid"] == mavlink2.MAVLINK_MSG_ID_TIMESYNC
    [request] = rx
    assert request.data["name"] == "TIMESYNC" and request.data["fields"]["ts1"] == 555
    parsed = mavlink2.MAVLink(None).decode(bytearray.fromhex(request.data["data"]))
    assert parsed.ts1 == 555 and parsed.get_srcSystem() == GCS_SYSTEM
    assert list(log.iter_messages([EVENTS_TOPIC])) == []


def test_packets_are_checksummed_by_fastcrc_with_the_same_crc() -> None:
    """pymavlink's dialect checksums in C when fastcrc is installed (a dependency: the pure
    Python CRC was a third of each telemetry message's work on the tick); both give the
    CRC-16/MCRF4XX of the MAVLink spec, so the packets are the same bytes."""
    import random

    assert mavlink2.x25crc is mavlink2._x25crc_fast
    rng = random.Random(19)
    for n in (0, 1, 9, 40, 255, 300):
        buf = bytes(rng.randrange(256) for _ in range(n))
        fast, slow = mavlink2._x25crc_fast(buf), mavlink2._x25crc_slow(buf)
        assert fast.crc == slow.crc, n
        fast.accumulate(b"\x32")  # the message's CRC_EXTRA, added as pymavlink packs
        slow.accumulate(b"\x32")
        assert fast.crc == slow.crc, n
