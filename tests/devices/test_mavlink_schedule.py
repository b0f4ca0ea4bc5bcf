"""When each telemetry message is due: absolute deadlines, message intervals, stream groups."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mav

from hilbridge.devices.mavlink_schedule import MessageSchedule
from hilbridge.protocols.mavlink_telemetry import DEFAULT_RATES_HZ, MESSAGE_IDS, STREAM_GROUPS
from hilbridge.units import NS_PER_S
from tests.devices.mavlink_readings import MS


def run_schedule(
    s: MessageSchedule, start_ns: int, end_ns: int, step_ns: int = MS
) -> dict[str, list[int]]:
    sent: dict[str, list[int]] = {}
    for t in range(start_ns, end_ns, step_ns):
        for name in s.due(t):
            sent.setdefault(name, []).append(t)
    return sent


def test_default_rates_over_ten_seconds() -> None:
    sent = run_schedule(MessageSchedule(), 0, 10 * NS_PER_S)
    assert {n: len(ts) for n, ts in sent.items()} == {
        n: round(10 * hz) for n, hz in DEFAULT_RATES_HZ.items()
    }
    assert sent["ATTITUDE"][:3] == [20 * MS, 120 * MS, 220 * MS]  # its offset, 20 ms


def test_by_default_every_stream_has_ticks_of_its_own() -> None:
    """DEFAULT_OFFSETS_S: over a second of 1 ms ticks no two streams fall on one tick, and
    none on the sensors' ticks (whole 100 ms) or the thruster status round's (10-16 ms)."""
    sent = run_schedule(MessageSchedule(), 0, NS_PER_S)
    ticks = [t // MS for times in sent.values() for t in times]
    assert len(ticks) == len(set(ticks)) == sum(round(hz) for hz in DEFAULT_RATES_HZ.values())
    assert not [k for k in ticks if k % 100 in (0, *range(10, 17))]


def test_offsets_are_checked_and_move_a_stream_on_its_grid() -> None:
    s = MessageSchedule(offsets_s={"HEARTBEAT": 0.5, "ATTITUDE": 0.0})
    sent = run_schedule(s, 0, 2 * NS_PER_S)
    assert sent["HEARTBEAT"] == [500 * MS, 1500 * MS]
    assert sent["ATTITUDE"][:2] == [0, 100 * MS]
    with pytest.raises(ValueError, match=r"offsets_s\.ATTITUDE: must be >= 0 and below"):
        MessageSchedule(offsets_s={"ATTITUDE": 0.1})  # its period: 100 ms
    with pytest.raises(ValueError, match=r"offsets_s\.RAW_IMU: not a message we send"):
        MessageSchedule(offsets_s={"RAW_IMU": 0.0})


@given(rate_hz=st.floats(0.1, 1000.0), seconds=st.integers(1, 5))
def test_deadlines_are_absolute(rate_hz: float, seconds: int) -> None:
    s = MessageSchedule({"ATTITUDE": rate_hz}, offsets_s={"ATTITUDE": 0.0})
    end = seconds * NS_PER_S
    times = run_schedule(s, 0, end)["ATTITUDE"]
    period = s.period_of("ATTITUDE")
    last_tick = end - MS
    assert len(times) == last_tick // period + 1  # one per grid point k·period, no drift
    assert all(k * period <= t < k * period + MS for k, t in enumerate(times))


def test_a_rate_above_the_tick_rate_is_capped_and_counted() -> None:
    s = MessageSchedule({"ATTITUDE": 2000.0})
    sent = run_schedule(s, 0, NS_PER_S)
    assert len(sent["ATTITUDE"]) == 1000  # one per tick
    assert s.skipped == 999  # of the 2000 deadlines in the second: 1000 sent, 1 still due


def test_set_message_interval() -> None:
    s = MessageSchedule()
    att = MESSAGE_IDS["ATTITUDE"]
    assert s.set_interval_us(att, 500_000, NS_PER_S)
    assert s.interval_us(att) == 500_000
    assert len(run_schedule(s, NS_PER_S, 6 * NS_PER_S)["ATTITUDE"]) == 10
    assert s.set_interval_us(att, -1, 6 * NS_PER_S)
    assert s.interval_us(att) == -1
    assert "ATTITUDE" not in run_schedule(s, 6 * NS_PER_S, 7 * NS_PER_S)
    assert s.set_interval_us(att, 0, 7 * NS_PER_S)  # back to the configured 10 Hz
    assert len(run_schedule(s, 7 * NS_PER_S, 8 * NS_PER_S)["ATTITUDE"]) == 10
    assert not s.set_interval_us(27, 100_000, 0)  # RAW_IMU: not a message we send
    assert not s.set_interval_us(att, -5, 0)
    assert not s.set_interval_us(att, float("nan"), 0)
    assert s.interval_us(27) == 0


def test_request_data_stream_groups() -> None:
    s = MessageSchedule()
    names = s.request_stream(mav.MAV_DATA_STREAM_POSITION, 2.0, True, 0)
    assert set(names) == {"GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"}
    assert s.rate_hz("GLOBAL_POSITION_INT") == 2.0 and s.rate_hz("LOCAL_POSITION_NED") == 2.0
    assert s.rate_hz("ATTITUDE") == 10.0
    s.request_stream(mav.MAV_DATA_STREAM_EXTRA1, 25.0, True, 0)
    assert s.rate_hz("ATTITUDE") == 25.0
    s.request_stream(mav.MAV_DATA_STREAM_ALL, 0.0, False, 0)
    assert [n for n in MESSAGE_IDS if s.rate_hz(n)] == ["HEARTBEAT"]
    assert s.request_stream(99, 1.0, True, 0) == ()
    assert set(STREAM_GROUPS[mav.MAV_DATA_STREAM_ALL]) == set(MESSAGE_IDS) - {"HEARTBEAT"}


def test_a_bad_rate_name_is_refused() -> None:
    with pytest.raises(ValueError, match="RAW_IMU"):
        MessageSchedule({"RAW_IMU": 5.0})
