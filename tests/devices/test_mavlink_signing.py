"""MAVLink 2 signing and answers to the sender, against real pymavlink peers over UDP on
127.0.0.1: the right key, a wrong key and none; a forged timestamp; a command from another
local port. The device is ticked directly at a fake model time."""

from __future__ import annotations

import os
import select
import stat
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from hilbridge.devices.base import DeviceContext
from hilbridge.devices.mavlink_endpoint import MavlinkEndpoint
from hilbridge.devices.mavlink_schedule import DEFAULT_OFFSETS_S
from hilbridge.estimation.dead_reckoning import NavConfig
from hilbridge.profiles.bridge import Mavlink
from hilbridge.transports.mavlink import load_signing_key, mavlink2, mavutil
from tests.devices.test_mavlink_endpoint import MemorySink, Vehicle

MS = 1_000_000
KEY = bytes(range(32))
WRONG = bytes(range(1, 33))

#: the first ticks serviced: past the first stream's offset, so the link has sent and its
#: socket is bound
WARM_NS = round(min(DEFAULT_OFFSETS_S.values()) * 1e9) + MS


def make_dev(gcs: Any, sink: MemorySink, key: bytes | None) -> MavlinkEndpoint:
    vehicle = Vehicle()
    ctx = DeviceContext(
        recorder=sink,
        wall_ns=time.time_ns,
        truth=lambda: vehicle.truth,
        thrust_command=lambda: vehicle.thrust,
        thruster_names=("a", "b", "c", "d"),
    )
    url = f"udpout:127.0.0.1:{gcs.port.getsockname()[1]}"
    return MavlinkEndpoint(
        "mavlink", ctx, Mavlink(url=url), NavConfig(max_thrust_n=44.1), signing_key=key
    )


def received(conn: Any, quiet_s: float = 0.05) -> list[Any]:
    out = []
    end = time.monotonic() + 5
    while time.monotonic() < end:
        msg = conn.recv_msg()
        if msg is not None:
            out.append(msg)
        elif not conn.select(quiet_s):
            break
    return out


def tick(dev: MavlinkEndpoint, t_ns: int) -> None:
    select.select([dev.link.fileno()], [], [], 2.0)  # what a peer sent is readable (bounded)
    dev.poll(t_ns)
    dev.service(t_ns)


def set_interval(conn: Any, hz: float) -> None:
    conn.mav.command_long_send(
        1, 1, mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 30, 1e6 / hz, 0, 0, 0, 0, 0
    )  # ATTITUDE (id 30)


def acks(msgs: list[Any]) -> list[Any]:
    return [m for m in msgs if m.get_type() == "COMMAND_ACK"]


@pytest.fixture
def gcs() -> Iterator[Any]:
    conn = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=255)
    yield conn
    conn.close()


def test_signed_link_accepts_only_the_right_key(gcs: Any) -> None:
    sink = MemorySink()
    dev = make_dev(gcs, sink, KEY)
    assert dev.endpoint().to_json()["signed"] is True and KEY.hex() not in repr(dev.endpoint())
    gcs.setup_signing(KEY, sign_outgoing=True)
    for t in range(0, WARM_NS, MS):
        dev.service(t)
    heard = received(gcs)  # accepted by a parser that holds the key: signed with it
    assert heard and all(m.get_signed() for m in heard)
    raw = gcs.mav.signing
    assert raw.goodsig_count == len(heard) and raw.badsig_count == 0

    dev_port = dev.link.io.local_address()[1]
    wrong = mavutil.mavlink_connection(f"udpout:127.0.0.1:{dev_port}", source_system=200)
    wrong.setup_signing(WRONG, sign_outgoing=True)
    none = mavutil.mavlink_connection(f"udpout:127.0.0.1:{dev_port}", source_system=201)
    try:
        set_interval(wrong, 1.0)
        tick(dev, WARM_NS)
        set_interval(none, 2.0)
        tick(dev, WARM_NS + MS)
        assert dev.schedule.interval_us(30) == 100_000  # neither was applied (10 Hz stays)
        assert dev.counts["bad_wrong_signature"] == 1 and dev.counts["bad_unsigned"] == 1
        assert any("wrong_signature: Invalid signature from 127.0.0.1" in e for e in sink.events)
        assert any("unsigned: Invalid signature" in e for e in sink.events)
        set_interval(gcs, 4.0)  # the ground station, with the key
        tick(dev, WARM_NS + 2 * MS)
        assert dev.schedule.interval_us(30) == 250_000
        (ack,) = acks(received(gcs))
        assert ack.result == mavlink2.MAV_RESULT_ACCEPTED and ack.get_signed()
        # what the refused senders got: no answer at all (theirs would have left first)
        assert not acks(received(wrong)) and not acks(received(none))
    finally:
        wrong.close()
        none.close()
        dev.close()


def test_a_forged_future_timestamp_does_not_lock_out_the_key_holder(gcs: Any) -> None:
    """pymavlink stores a packet's timestamp before checking its signature: one forgery
    carrying the ground station's stream id and a far-future time would make every genuine
    packet after it 'old'. The codec undoes that for packets that fail."""
    dev = make_dev(gcs, MemorySink(), KEY)
    gcs.setup_signing(KEY, sign_outgoing=True, link_id=0)
    for t in range(0, WARM_NS, MS):
        dev.service(t)
    received(gcs)
    dev_port = dev.link.io.local_address()[1]
    forger = mavutil.mavlink_connection(f"udpout:127.0.0.1:{dev_port}", source_system=255)
    forger.setup_signing(WRONG, sign_outgoing=True, link_id=0)
    forger.mav.signing.timestamp = 2**47  # centuries ahead
    try:
        set_interval(forger, 1.0)
        tick(dev, WARM_NS)
        assert dev.counts["bad_wrong_signature"] == 1
        set_interval(gcs, 5.0)
        tick(dev, WARM_NS + MS)
        assert dev.schedule.interval_us(30) == 200_000  # the genuine command still works
    finally:
        forger.close()
        dev.close()


def test_commands_are_answered_to_their_sender(gcs: Any) -> None:
    """Unsigned: another local port's command is applied (nothing can tell it from the
    ground station's) but its answer goes back to it, not to the ground station."""
    sink = MemorySink()
    dev = make_dev(gcs, sink, None)
    for t in range(0, WARM_NS, MS):
        dev.service(t)
    received(gcs)
    local = dev.link.io.local_address()
    assert local is not None and local[0] == "127.0.0.1"  # bound before the first send
    other = mavutil.mavlink_connection(f"udpout:127.0.0.1:{local[1]}", source_system=77)
    try:
        set_interval(other, 1.0)
        tick(dev, WARM_NS)
        (ack,) = acks(received(other))
        assert ack.target_system == 77 and ack.result == mavlink2.MAV_RESULT_ACCEPTED
        other.mav.timesync_send(0, 123)
        tick(dev, WARM_NS + MS)
        assert [m.ts1 for m in received(other) if m.get_type() == "TIMESYNC"] == [123]
        # the ground station heard telemetry, and none of those answers
        set_interval(gcs, 10.0)
        tick(dev, WARM_NS + 2 * MS)
        got = received(gcs)
        assert [a.target_system for a in acks(got)] == [255]
        assert not [m for m in got if m.get_type() == "TIMESYNC"]
    finally:
        other.close()
        dev.close()


def test_a_key_file_others_can_read_is_refused(tmp_path: Path) -> None:
    key = tmp_path / "mavlink.key"
    key.write_text(KEY.hex() + "\n")
    os.chmod(key, 0o644)
    with pytest.raises(ValueError, match=r"mode 0644 lets group or others.*chmod 600"):
        load_signing_key(key)
    os.chmod(key, 0o600)
    assert load_signing_key(key) == KEY and stat.S_IMODE(key.stat().st_mode) == 0o600
    key.write_text("not a key")
    with pytest.raises(ValueError, match="64 hexadecimal digits"):
        load_signing_key(key)
