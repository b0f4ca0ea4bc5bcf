"""The thruster driver on python-can's ``virtual`` bus, against a listener that decodes the
frames with cantools from the DBC (docs/protocols.md §2) — no hilbridge code on either side."""

from __future__ import annotations

import json
import statistics
import time
import uuid
from itertools import pairwise
from pathlib import Path
from typing import Any

import can
import cantools
import pytest

from firmware_stubs.thruster_driver import ThrusterDriver, load_can_endpoint

DBC = Path(__file__).resolve().parents[2] / "profiles" / "can" / "thrusters.dbc"


def listen(bus: can.BusABC, db: Any, seconds: float) -> list[tuple[float, dict[str, Any]]]:
    out = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        m = bus.recv(timeout=0.05)
        if m is not None:
            msg = db.get_message_by_frame_id(m.arbitration_id)
            out.append(
                (m.timestamp, {"name": msg.name, **msg.decode(m.data, decode_choices=False)})
            )
    return out


@pytest.fixture
def buses():  # type: ignore[no-untyped-def]
    channel = f"fw-{uuid.uuid4().hex}"
    driver = ThrusterDriver.open("virtual", channel, 500000, DBC)
    listener = can.Bus(interface="virtual", channel=channel)
    db = cantools.database.load_file(str(DBC))
    yield driver, listener, db
    driver.close()
    listener.shutdown()


def test_arms_feeds_setpoints_and_rolls_counters(buses) -> None:  # type: ignore[no-untyped-def]
    driver, listener, db = buses
    driver.arm()
    driver.set_surge(18.86)  # HT1 + HT2 share it
    driver.start()
    frames = listen(listener, db, 1.5)
    driver.set_surge(-5.61)
    frames += listen(listener, db, 0.5)
    driver.stop()
    while (m := listener.recv(timeout=0)) is not None:  # what was sent before stop() returned
        frames.append(
            (
                m.timestamp,
                {
                    "name": db.get_message_by_frame_id(m.arbitration_id).name,
                    **db.decode_message(m.arbitration_id, m.data, decode_choices=False),
                },
            )
        )
    assert listen(listener, db, 0.3) == []  # stopped: nothing more is sent

    names = [f["name"] for _, f in frames]
    assert frames[0][1] == {"name": "THRUSTER_ARM", "Command": 1, "Magic": 0xA55A}
    assert set(names[1:]) == {"THRUSTER_1_SETPOINT", "THRUSTER_2_SETPOINT"}
    sp1 = [(t, f) for t, f in frames if f["name"] == "THRUSTER_1_SETPOINT"]
    sp2 = [f for _, f in frames if f["name"] == "THRUSTER_2_SETPOINT"]
    assert all(f["Mode"] == 0 and f["SpeedLevel"] == 0 for _, f in sp1)
    thrusts = [f["Thrust"] for _, f in sp1]
    # each thruster gets half; the change is sent at once and then held
    k = next(i for i, v in enumerate(thrusts) if v != pytest.approx(9.43))
    assert all(v == pytest.approx(9.43) for v in thrusts[:k])
    assert all(v == pytest.approx(-2.805, abs=0.006) for v in thrusts[k:])
    assert [f["Thrust"] for f in sp2] == thrusts
    # the rolling counter: +1 modulo 16 per message, through every value
    counters = [f["Counter"] for _, f in sp1]
    assert counters[0] == 0
    assert all(b == (a + 1) % 16 for a, b in pairwise(counters))
    assert set(counters) == set(range(16))
    # fed at about 20 Hz: well inside the 0.5 s watchdog, not a burst
    gaps = [b[0] - a[0] for a, b in pairwise(sp1[:k])]
    assert 0.03 < statistics.median(gaps) < 0.1, gaps


def test_speed_level_mode_and_disarm(buses) -> None:  # type: ignore[no-untyped-def]
    driver, listener, db = buses
    driver.set_speed_level({1: -3, 2: 3})
    driver.disarm()
    frames = [f for _, f in listen(listener, db, 0.3)]
    assert frames == [
        {"name": "THRUSTER_1_SETPOINT", "Mode": 1, "Counter": 0, "Thrust": 0.0, "SpeedLevel": -3},
        {"name": "THRUSTER_2_SETPOINT", "Mode": 1, "Counter": 0, "Thrust": 0.0, "SpeedLevel": 3},
        {"name": "THRUSTER_ARM", "Command": 0, "Magic": 0xA55A},
    ]
    with pytest.raises(ValueError, match="THRUSTER_9_SETPOINT"):
        driver.set_thrust({9: 1.0})


def test_set_thrust_says_when_each_frame_went(buses) -> None:  # type: ignore[no-untyped-def]
    """Each thruster's frame time, taken just before its frame is handed to the bus: in the
    order sent, inside the call (the onboard log times a command by them)."""
    driver, listener, db = buses
    before = time.monotonic()
    at = driver.set_thrust({3: 1.0, 1: 2.0, 2: -1.0})
    after = time.monotonic()
    assert list(at) == [3, 1, 2]
    assert before <= at[3] <= at[1] <= at[2] <= after
    names = [f["name"] for _, f in listen(listener, db, 0.3)]
    assert names == ["THRUSTER_3_SETPOINT", "THRUSTER_1_SETPOINT", "THRUSTER_2_SETPOINT"]
    assert set(driver.set_surge(4.0)) == {1, 2}


def test_status_frames_are_decoded(buses) -> None:  # type: ignore[no-untyped-def]
    driver, listener, db = buses
    driver.start()
    assert not driver.wait_armed(0.2)  # nobody said so yet
    ctrl = db.get_message_by_name("CONTROLLER_STATUS")
    st1 = db.get_message_by_name("THRUSTER_1_STATUS")
    signals = {s.name: 0 for s in st1.signals}
    listener.send(
        can.Message(
            arbitration_id=st1.frame_id,
            is_extended_id=False,
            data=st1.encode({**signals, "Rpm": -2010, "Current": 1.5, "FaultWatchdog": 1}),
        )
    )
    listener.send(
        can.Message(
            arbitration_id=ctrl.frame_id,
            is_extended_id=False,
            data=ctrl.encode({s.name: 0 for s in ctrl.signals} | {"Armed": 1, "Counter": 9}),
        )
    )
    listener.send(can.Message(arbitration_id=0x300, is_extended_id=False, data=b"\x00"))
    assert driver.wait_armed(2.0)
    end = time.monotonic() + 2.0
    while driver.undecodable == 0 and time.monotonic() < end:
        time.sleep(0.01)
    status = driver.status()
    assert status["CONTROLLER_STATUS"]["Counter"] == 9
    assert status["THRUSTER_1_STATUS"]["Rpm"] == -2010
    assert status["THRUSTER_1_STATUS"]["Current"] == pytest.approx(1.5)
    assert status["THRUSTER_1_STATUS"]["FaultWatchdog"] == 1
    assert driver.undecodable == 1  # 0x300 is not in the DBC


def test_endpoint_entries(tmp_path: Path) -> None:
    ep = {
        "devices": {
            "thrusters": {
                "kind": "can",
                "interface": "virtual",
                "channel": "x",
                "bitrate": 500000,
                "dbc": str(DBC),
            },
            "compass": {"kind": "serial", "path": "/dev/null", "baud": 9600},
        }
    }
    f = tmp_path / "endpoints.json"
    f.write_text(json.dumps(ep))
    assert load_can_endpoint(f).interface == "virtual"
    with pytest.raises(ValueError, match="not a CAN endpoint"):
        load_can_endpoint(f, "compass")
    with pytest.raises(ValueError, match="no device 'gps'"):
        load_can_endpoint(ep, "gps")
    with pytest.raises(ValueError, match="cannot read"):
        load_can_endpoint(tmp_path / "missing.json")
