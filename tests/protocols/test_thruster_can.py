"""Thruster controller on CAN: the DBC (via cantools), the codec, golden candump log."""

from __future__ import annotations

import math

import can
import cantools
import pytest
from cantools.database.can import Database
from hypothesis import given
from hypothesis import strategies as st

from hilbridge.protocols import thruster_messages as tm
from hilbridge.protocols.errors import ErrorKind
from hilbridge.protocols.thruster_can import CanRejected, ThrusterCanCodec, default_dbc_path
from hilbridge.protocols.thruster_messages import (
    ArmCommand,
    ControllerStatus,
    SetpointCommand,
    SetpointMode,
    ThrusterFault,
    ThrusterStatus,
)
from tests.protocols.strategies import DATA

CODEC = ThrusterCanCodec()


def load_db() -> Database:
    db = cantools.database.load_file(str(default_dbc_path()))
    assert isinstance(db, Database)
    return db


def candump(path: str) -> list[can.Message]:
    """The frames of a candump ``-l`` style log, read by python-can's own reader."""
    return list(can.LogReader(str(DATA / path)))


def test_dbc_names_who_sends_what() -> None:
    db = load_db()
    assert default_dbc_path().is_absolute()
    assert sorted(n.name for n in db.nodes) == ["PC104", "THRUSTER_CTRL"]
    for n in range(1, 9):  # eight thruster channels (the BlueROV2 Heavy has eight)
        sp = db.get_message_by_name(f"THRUSTER_{n}_SETPOINT")
        st_ = db.get_message_by_name(f"THRUSTER_{n}_STATUS")
        assert (sp.frame_id, sp.length, sp.senders) == (0x200 + n, 4, ["PC104"])
        assert (st_.frame_id, st_.length, st_.senders) == (0x280 + n, 8, ["THRUSTER_CTRL"])
        assert all(s.receivers == ["THRUSTER_CTRL"] for s in sp.signals)
        assert all(s.receivers == ["PC104"] for s in st_.signals)
    assert db.get_message_by_name("THRUSTER_ARM").senders == ["PC104"]
    assert db.get_message_by_name("CONTROLLER_STATUS").senders == ["THRUSTER_CTRL"]
    for message in db.messages:
        assert not message.is_extended_frame and message.comment
        for signal in message.signals:
            assert signal.byte_order == "little_endian" and signal.comment
            assert signal.minimum is not None and signal.maximum is not None
    thrust = db.get_message_by_name("THRUSTER_1_SETPOINT").get_signal_by_name("Thrust")
    assert (thrust.unit, thrust.scale, thrust.length, thrust.is_signed) == ("N", 0.01, 16, True)


def test_range_limits_are_the_dbcs_and_the_shared_constants() -> None:
    assert CODEC.thrust_limits_n == (tm.THRUST_MIN_N, tm.THRUST_MAX_N)
    assert CODEC.speed_level_limits == (tm.SPEED_LEVEL_MIN, tm.SPEED_LEVEL_MAX)


GOLDEN = [
    ArmCommand(True),
    SetpointCommand(1, SetpointMode.THRUST, 9.43, 0, 0),
    SetpointCommand(2, SetpointMode.THRUST, -6.12, 0, 1),
    SetpointCommand(3, SetpointMode.SPEED_LEVEL, 0.0, 3, 2),
    SetpointCommand(4, SetpointMode.THRUST, 120.0, 0, 3, ("thrust_n",)),
    ArmCommand(False),
    ThrusterStatus(1, 3150.0, 2.15, 24.0, 31.5, ThrusterFault.NONE, 4),
    ThrusterStatus(
        2, -2010.0, 1.5, 23.9, 30.0, ThrusterFault.WATCHDOG_TIMEOUT | ThrusterFault.NOT_ARMED, 5
    ),
    ControllerStatus(True, False, 1, 2, 1, 0, 9),
]
GOLDEN_REJECTS = [
    ErrorKind.WRONG_DLC,
    ErrorKind.UNKNOWN_ID,
    ErrorKind.BAD_VALUE,  # wrong magic
    ErrorKind.BAD_VALUE,  # mode 3
]


def test_golden_candump_log() -> None:
    frames = candump("thrusters_can.log")
    assert len(frames) == len(GOLDEN) + len(GOLDEN_REJECTS)
    for frame, expected in zip(frames, GOLDEN, strict=False):
        if isinstance(expected, (ThrusterStatus, ControllerStatus)):
            assert CODEC.decode_status(frame) == expected
            encoded = (
                CODEC.encode_status(expected)
                if isinstance(expected, ThrusterStatus)
                else CODEC.encode_controller_status(expected)
            )
        else:
            assert CODEC.decode(frame) == expected
            encoded = (
                CODEC.encode_arm(expected.arm)
                if isinstance(expected, ArmCommand)
                else CODEC.encode_setpoint(expected)
            )
        assert (encoded.arbitration_id, bytes(encoded.data)) == (
            frame.arbitration_id,
            bytes(frame.data),
        )
    for frame, kind in zip(frames[len(GOLDEN) :], GOLDEN_REJECTS, strict=True):
        result = CODEC.decode(frame)
        assert isinstance(result, CanRejected) and result.kind is kind
        assert result.arbitration_id == frame.arbitration_id and result.raw == bytes(frame.data)


def std(ident: int, data: bytes, **kw: object) -> can.Message:
    return can.Message(arbitration_id=ident, is_extended_id=False, data=data, **kw)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("msg", "kind"),
    [
        (
            can.Message(arbitration_id=0x201, is_extended_id=True, data=b"\0" * 4),
            ErrorKind.EXTENDED_ID,
        ),
        (std(0x201, b"", is_remote_frame=True, dlc=4), ErrorKind.NOT_DATA_FRAME),
        (std(0x201, b"\0" * 4, is_fd=True), ErrorKind.NOT_DATA_FRAME),
        (std(0x201, b"\0" * 4, is_error_frame=True), ErrorKind.NOT_DATA_FRAME),
        (std(0x201, b"\0" * 8), ErrorKind.WRONG_DLC),
        (std(0x209, b"\0" * 4), ErrorKind.UNKNOWN_ID),
        (std(0x281, b"\0" * 8), ErrorKind.UNKNOWN_ID),  # a status is not a command
        (std(0x200, bytes.fromhex("02005AA5")), ErrorKind.BAD_VALUE),
        (std(0x201, bytes.fromhex("02000000")), ErrorKind.BAD_VALUE),
    ],
)
def test_rejected_frames(msg: can.Message, kind: ErrorKind) -> None:
    result = CODEC.decode(msg)
    assert isinstance(result, CanRejected) and result.kind is kind


def test_thruster_count_limits_the_setpoints_accepted() -> None:
    codec = ThrusterCanCodec(thruster_count=2)
    frame = CODEC.encode_setpoint(SetpointCommand(3, SetpointMode.THRUST, 1.0, 0, 0))
    result = codec.decode(frame)
    assert isinstance(result, CanRejected) and result.kind is ErrorKind.UNKNOWN_ID
    with pytest.raises(ValueError, match="defines 8 thrusters"):
        ThrusterCanCodec(thruster_count=9)


@given(
    st.integers(1, 6),
    st.sampled_from(SetpointMode),
    st.floats(-327.68, 327.67),
    st.integers(-128, 127),
    st.integers(0, 100),
)
def test_setpoint_round_trip(
    n: int, mode: SetpointMode, thrust: float, level: int, counter: int
) -> None:
    frame = CODEC.encode_setpoint(SetpointCommand(n, mode, thrust, level, counter))
    decoded = CODEC.decode(frame)
    assert isinstance(decoded, SetpointCommand)
    assert (decoded.thruster, decoded.mode, decoded.speed_level) == (n, mode, level)
    assert decoded.counter == counter % 16
    assert abs(decoded.thrust_n - thrust) <= 0.005 + 1e-9
    out = set(decoded.out_of_range)
    assert ("thrust_n" in out) == (not -50.0 <= decoded.thrust_n <= 50.0)
    assert ("speed_level" in out) == (not -3 <= level <= 3)


@given(
    st.integers(1, 6),
    st.floats(-20000, 20000),
    st.floats(-5, 50),
    st.floats(-5, 50),
    st.floats(-100, 100),
    st.integers(0, 0x3F),
    st.integers(0, 1000),
)
def test_status_round_trip_within_resolution(
    n: int, rpm: float, amps: float, volts: float, temp: float, faults: int, counter: int
) -> None:
    status = ThrusterStatus(n, rpm, amps, volts, temp, ThrusterFault(faults), counter)
    decoded = CODEC.decode_status(CODEC.encode_status(status))
    assert isinstance(decoded, ThrusterStatus)

    def clip(x: float, lo: float, hi: float) -> float:
        return min(max(x, lo), hi)

    assert abs(decoded.rpm - clip(rpm, -10000, 10000)) <= 0.5
    assert abs(decoded.current_a - clip(amps, 0, 40.95)) <= 0.005 + 1e-9
    assert abs(decoded.voltage_v - clip(volts, 0, 40.95)) <= 0.005 + 1e-9
    assert abs(decoded.temperature_c - clip(temp, -64, 63.5)) <= 0.25 + 1e-9
    assert (decoded.thruster, decoded.faults, decoded.counter) == (
        n,
        ThrusterFault(faults),
        counter % 16,
    )


@given(
    st.booleans(),
    st.booleans(),
    st.lists(st.integers(0, 10**6), min_size=4, max_size=4),
    st.integers(0, 99),
)
def test_controller_status_round_trip_saturates(
    armed: bool, tripped: bool, counts: list[int], counter: int
) -> None:
    status = ControllerStatus(armed, tripped, *counts, counter=counter)
    decoded = CODEC.decode_status(CODEC.encode_controller_status(status))
    assert isinstance(decoded, ControllerStatus)
    limits = (65535, 65535, 65535, 255)
    got = (
        decoded.unknown_id_count,
        decoded.malformed_count,
        decoded.clamped_count,
        decoded.watchdog_trip_count,
    )
    assert got == tuple(min(c, m) for c, m in zip(counts, limits, strict=True))
    assert (decoded.armed, decoded.watchdog_tripped, decoded.counter) == (
        armed,
        tripped,
        counter % 16,
    )


frames = st.builds(
    lambda ident, ext, remote, fd, data: can.Message(
        arbitration_id=ident if ext else ident & 0x7FF,
        is_extended_id=ext,
        is_remote_frame=remote and not fd,
        is_fd=fd,
        data=b"" if remote and not fd else data,
        dlc=len(data),
    ),
    st.one_of(st.integers(0x1FE, 0x290), st.integers(0, 0x1FFFFFFF)),
    st.booleans(),
    st.booleans(),
    st.booleans(),
    st.binary(max_size=8),
)


@given(frames)
def test_any_frame_decodes_or_is_a_typed_error(msg: can.Message) -> None:
    result = CODEC.decode(msg)
    assert isinstance(result, (SetpointCommand, ArmCommand, CanRejected))
    status = CODEC.decode_status(msg)
    assert isinstance(status, (ThrusterStatus, ControllerStatus, CanRejected))


@given(st.binary(min_size=4, max_size=4))
def test_random_bytes_never_arm(data: bytes) -> None:
    result = CODEC.decode(std(0x200, data))
    if isinstance(result, ArmCommand):
        assert data[2:4] == bytes.fromhex("5AA5") and data[0] in (0, 1)


@given(st.integers(1, 6), st.binary(min_size=4, max_size=4))
def test_random_setpoint_bytes(n: int, data: bytes) -> None:
    result = CODEC.decode(std(0x200 + n, data))
    if isinstance(result, CanRejected):
        assert result.kind is ErrorKind.BAD_VALUE and data[0] & 0x03 > 1
    else:
        assert isinstance(result, SetpointCommand) and math.isfinite(result.thrust_n)


def test_a_frame_decoded_again_gives_the_same_signals_in_a_dict_of_its_own() -> None:
    """The codec remembers what it decoded (a steady setpoint repeats its bytes): the same
    frame gives the same signals as cantools does, each time in a fresh dict, and a frame
    whose bytes changed is decoded anew."""
    codec = ThrusterCanCodec()
    db = load_db()
    sp = SetpointCommand(1, SetpointMode.THRUST, 12.5, 0, 3)
    msg = codec.encode_setpoint(sp)
    first = codec.read(msg)
    first_signals = dict(first.signals or {})
    assert first_signals == db.decode_message(msg.arbitration_id, bytes(msg.data), False)
    assert isinstance(first.signals, dict)
    first.signals["Thrust"] = -99.0  # a caller that changes its copy changes nothing else
    again = codec.read(msg)
    assert again.signals == first_signals and again.command == first.command
    other = codec.read(codec.encode_setpoint(SetpointCommand(1, SetpointMode.THRUST, -3.0, 0, 4)))
    assert isinstance(other.command, SetpointCommand) and other.command.thrust_n == -3.0
    assert other.signals is not None and other.signals["Counter"] == 4
