"""PX4's simulator_mavlink link, driven by pymavlink playing PX4 over a real TCP socket on
127.0.0.1 (tests/autopilot/px4_client.py, from the documented protocol): the lockstep cycle
and its freewheeling start, HIL_SENSOR against the truth, controls through the mixer, a PX4
restart, bad input, and the log."""

from __future__ import annotations

import math
import socket
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from hilbridge.log.reader import open_log
from hilbridge.model.vehicle import load_vehicle
from hilbridge.sensors.base import Site
from tests.autopilot.link_bridge import link_bridge, px4_bridge
from tests.autopilot.px4_client import Px4Client, controls16

G = 9.80665
FRAME_US = 4000  # PX4's SITL IMU rate, 250 Hz
#: PX4's controls for its BlueROV2 Heavy airframe's rotors (CA_ROTORn_A*, docs/autopilots.md):
#: rotors 0-3 all push forward (+x) for +1; rotors 4 and 7 push up, 5 and 6 down
FORWARD = [0.5, 0.5, 0.5, 0.5]
UP = [0.0, 0.0, 0.0, 0.0, 0.5, -0.5, -0.5, 0.5]

HIL_ACCEL_GYRO = 0b111111
HIL_MAG = 0b111 << 6
HIL_ABS_PRESSURE, HIL_PRESSURE_ALT, HIL_TEMPERATURE = 1 << 9, 1 << 11, 1 << 12


def _bridge(tmp: Path):  # type: ignore[no-untyped-def]
    return link_bridge(tmp, bridge=px4_bridge())


def _rotation(phi: float, theta: float, psi: float) -> np.ndarray:
    """Body → NED, ZYX Euler angles (Fossen's J1)."""
    cf, sf, ct, st, cp, sp = (
        math.cos(phi),
        math.sin(phi),
        math.cos(theta),
        math.sin(theta),
        math.cos(psi),
        math.sin(psi),
    )
    rz = np.array([[cp, -sp, 0], [sp, cp, 0], [0, 0, 1]])
    ry = np.array([[ct, 0, st], [0, 1, 0], [-st, 0, ct]])
    rx = np.array([[1, 0, 0], [0, cf, -sf], [0, sf, cf]])
    return rz @ ry @ rx


def _quaternion(phi: float, theta: float, psi: float) -> list[float]:
    """[w, x, y, z] of the same rotation (ZYX)."""
    c = [math.cos(a / 2) for a in (phi, theta, psi)]
    s = [math.sin(a / 2) for a in (phi, theta, psi)]
    return [
        c[0] * c[1] * c[2] + s[0] * s[1] * s[2],
        s[0] * c[1] * c[2] - c[0] * s[1] * s[2],
        c[0] * s[1] * c[2] + s[0] * c[1] * s[2],
        c[0] * c[1] * s[2] - s[0] * s[1] * c[2],
    ]


def test_lockstep_one_step_of_one_frame_per_answer_and_none_without(tmp_path: Path) -> None:
    with _bridge(tmp_path) as b, Px4Client(b.port) as px4:
        plant = b.emulator.plant
        px4.heartbeat()
        times = [int(px4.frame().time_usec) for _ in range(250)]
        # PX4's clock is model time from its connection: one frame in, then frame by frame
        assert times[0] == FRAME_US
        assert np.all(np.diff(times) == FRAME_US)
        # the last answer lets exactly one more frame go, then nothing moves without one
        last = px4.sensor()
        assert int(last.time_usec) == 251 * FRAME_US
        assert px4.silent("HIL_SENSOR", 0.5)
        assert plant.t_ns == 251 * FRAME_US * 1000  # 1.004 s, exact
        # an answer stamped with an older time answers nothing
        px4.controls(250 * FRAME_US)
        assert px4.silent("HIL_SENSOR", 0.3)
        assert plant.t_ns == 251 * FRAME_US * 1000
        px4.controls(int(last.time_usec))
        assert int(px4.sensor().time_usec) == 252 * FRAME_US
        counters = b.link.counters()
        assert counters["frames"] == 252
        assert counters["frames_answered"] == 251
        assert counters["controls_late"] == 1
        assert "frames_unanswered" not in counters


def test_before_its_first_answer_px4_boots_on_frames_at_real_time(tmp_path: Path) -> None:
    """PX4's docs: a "freewheeling" start, HIL_SENSOR (and so PX4's clock) going until PX4 has
    initialised and answers; thrust off."""
    with _bridge(tmp_path) as b, Px4Client(b.port) as px4:
        px4.heartbeat()
        times = [int(px4.sensor(timeout_s=5.0).time_usec) for _ in range(10)]
        assert times == [FRAME_US * (k + 1) for k in range(10)]
        assert b.emulator.plant.command == (0.0,) * 8
        # answered from here on: lockstep from the frame PX4 last saw
        px4.controls(times[-1])
        nxt = [int(px4.frame().time_usec) for _ in range(3)]
        assert nxt[0] > times[-1] and np.all(np.diff(nxt) == FRAME_US)


def test_disarmed_or_not_in_lockstep_frames_go_without_answers(tmp_path: Path) -> None:
    with _bridge(tmp_path) as b, Px4Client(b.port) as px4:
        px4.heartbeat()
        px4.frame(armed=False)
        # disarmed: an unanswered frame goes after one frame period of wall time
        times = [int(px4.sensor(timeout_s=5.0).time_usec) for _ in range(5)]
        assert np.all(np.diff(times) == FRAME_US)
        # armed in lockstep: it waits
        px4.controls(int(px4.sensor().time_usec), armed=True)
        px4.sensor()
        assert px4.silent("HIL_SENSOR", 0.3)
        # flags bit 0 clear: PX4 runs on its own clock, the frames at real time
        px4.controls(int(px4.latest("HIL_SENSOR").time_usec), lockstep=False)
        later = [int(px4.sensor(timeout_s=5.0).time_usec) for _ in range(5)]
        assert np.all(np.diff(later) == FRAME_US)
    events = [m.data["message"] for m in open_log(b.mcap).iter_messages(["/events"])]
    assert any("not in lockstep" in e for e in events)


@pytest.mark.parametrize("medium", ["water", "air"])
def test_hil_sensor_is_the_truth_through_the_sensor_models(tmp_path: Path, medium: str) -> None:
    """Accelerometer and gyro (the IMU model), magnetometer (the compass model) and absolute
    pressure (the pressure model; as the water's, or as the air's at altitude −depth) against
    the plant's truth at the HIL_SENSOR's time: in lockstep the plant waits there until the
    answer."""
    vehicle = load_vehicle("bluerov2_heavy")
    site = Site.of(vehicle.environment, vehicle.environment.profile)
    rho, g, p_atm = site.water_density_kg_m3, site.gravity_m_s2, site.atmosphere.pressure_pa
    b_ned = np.array(site.magnetic_field_ned_ut())
    port = np.array(vehicle.profile.sensors.pressure.position_m)  # type: ignore[union-attr]
    origin_alt = site.origin.altitude_m
    phi, theta, psi = math.radians(10.0), math.radians(20.0), math.radians(30.0)
    seen = {"pressure": 0, "mag": 0}
    shipped = px4_bridge()
    bridge = replace(shipped, autopilot=replace(shipped.autopilot, pressure_medium=medium))
    with link_bridge(tmp_path, bridge=bridge) as b, Px4Client(b.port) as px4:
        plant = b.emulator.plant
        plant.state = (0.0, 0.0, 2.0, phi, theta, psi) + (0.0,) * 6  # 2 m deep, tilted
        px4.heartbeat()
        px4.frame()
        for _ in range(60):
            s = px4.sensor()
            truth = plant.truth_now()  # the plant waits at the HIL_SENSOR's time
            assert truth.t_ns == int(s.time_usec) * 1000
            assert s.id == 0 and s.fields_updated & HIL_ACCEL_GYRO == HIL_ACCEL_GYRO
            r = _rotation(*truth.eta[3:6])
            # specific force: −Rᵀ·[0, 0, g] + v̇ (tolerance: the ICM-20602's bias and noise)
            f = -r.T @ np.array([0.0, 0.0, g]) + np.array(truth.nu_dot[:3])
            assert [s.xacc, s.yacc, s.zacc] == pytest.approx(f, abs=0.3)
            assert [s.xgyro, s.ygyro, s.zgyro] == pytest.approx(truth.nu[3:6], abs=0.05)
            if s.fields_updated & HIL_ABS_PRESSURE:
                seen["pressure"] += 1
                assert s.fields_updated & HIL_PRESSURE_ALT and s.fields_updated & HIL_TEMPERATURE
                depth = truth.eta[2] + (r @ port)[2]  # the Bar30's port, not CO
                if medium == "water":
                    expected_hpa = (p_atm + rho * g * depth) / 100.0
                    # the Bar30's 20 Pa noise (5 σ) and resolution: 1 hPa is 1 cm of water
                    assert s.abs_pressure == pytest.approx(expected_hpa, abs=1.0)
                    assert s.pressure_alt < -1000.0  # 2 m of water is far "below sea level"
                else:
                    # what PX4 computes from it, the standard atmosphere's altitude, is -depth
                    # (U.S. Standard Atmosphere 1976: T0 288.15 K, L 6.5 K/km, n 5.255877);
                    # 2 cm: the Bar30's noise as depth (5 σ) and float32 hPa
                    ratio = (s.abs_pressure * 100.0 / 101325.0) ** (1 / 5.255877)
                    altitude = 288.15 / 0.0065 * (1.0 - ratio)
                    assert altitude == pytest.approx(origin_alt - depth, abs=0.02)
                    assert s.pressure_alt == pytest.approx(origin_alt - depth, abs=0.02)
            if s.fields_updated & HIL_MAG:
                seen["mag"] += 1
                b_body = r.T @ b_ned / 100.0  # µT → gauss
                assert [s.xmag, s.ymag, s.zmag] == pytest.approx(b_body, abs=0.005)
            px4.controls(int(s.time_usec))
        # 60 frames of 4 ms: the Bar30 at 20 Hz, the magnetometer at 50 Hz
        assert 4 <= seen["pressure"] <= 6
        assert 11 <= seen["mag"] <= 13


def test_hil_state_quaternion_is_the_truth_and_comes_at_the_interval_px4_asks(
    tmp_path: Path,
) -> None:
    vehicle = load_vehicle("bluerov2_heavy")
    env = vehicle.environment.profile
    assert env is not None
    origin = env.geodetic_origin
    phi, theta, psi = math.radians(-5.0), math.radians(15.0), math.radians(100.0)
    with _bridge(tmp_path) as b, Px4Client(b.port) as px4:
        plant = b.emulator.plant
        plant.state = (10.0, 5.0, 1.0, phi, theta, psi) + (0.0,) * 6
        px4.heartbeat()
        px4.frame()
        px4.sensor()  # unanswered: the plant waits at its time
        state = px4.latest("HIL_STATE_QUATERNION")
        truth = plant.truth_now()
        assert int(state.time_usec) == truth.t_ns // 1000
        assert list(state.attitude_quaternion) == pytest.approx(
            _quaternion(*truth.eta[3:6]), abs=1e-6
        )
        # 10 m north, 5 m east, 1 m deep of the origin (a sphere's metres per degree: 0.3 %)
        m_per_deg = math.radians(1.0) * 6371000.0
        lat = origin.latitude_deg + truth.eta[0] / m_per_deg
        lon = origin.longitude_deg + truth.eta[1] / (
            m_per_deg * math.cos(math.radians(origin.latitude_deg))
        )
        assert state.lat == pytest.approx(lat * 1e7, abs=10)
        assert state.lon == pytest.approx(lon * 1e7, abs=10)
        assert state.alt == pytest.approx((origin.altitude_m - truth.eta[2]) * 1000, abs=2)
        # PX4 asks for it every 20 ms: one every 5th frame; -1 turns it off
        px4.set_state_interval(20000)
        ack = px4.next("COMMAND_ACK")
        assert ack.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        px4.controls(int(px4.latest("HIL_SENSOR").time_usec))
        px4.frames(3)
        px4.received.clear()
        px4.frames(50)
        states = [m for m in px4.received if m.get_type() == "HIL_STATE_QUATERNION"]
        assert len(states) == 10
        px4.set_state_interval(-1)
        px4.frames(3)
        px4.received.clear()
        px4.frames(20)
        assert not any(m.get_type() == "HIL_STATE_QUATERNION" for m in px4.received)
        assert sum(m.get_type() == "HEARTBEAT" for m in px4.received) <= 1  # 1 Hz


def test_controls_drive_the_thrusters_through_the_mixer_the_way_px4_means(
    tmp_path: Path,
) -> None:
    with _bridge(tmp_path) as b, Px4Client(b.port) as px4:
        plant = b.emulator.plant
        px4.heartbeat()
        px4.frames(250, UP)
        assert all(abs(f) > 5.0 for f in plant.command[4:])
        assert plant.command[:4] == (0.0,) * 4
        state = px4.latest("HIL_STATE_QUATERNION")
        assert state.vz < -5  # cm/s, NED: going up
    with _bridge(tmp_path / "fwd") as b, Px4Client(b.port) as px4:
        px4.heartbeat()
        px4.frames(250, FORWARD)
        state = px4.latest("HIL_STATE_QUATERNION")
        assert state.vx > 10  # cm/s: forward (heading 0: north)
        assert abs(state.vy) < 2


def test_a_new_connection_is_a_px4_restart_the_vehicle_starts_again(tmp_path: Path) -> None:
    with _bridge(tmp_path) as b:
        plant = b.emulator.plant
        with Px4Client(b.port) as px4:
            px4.heartbeat()
            px4.frames(250, FORWARD)
            assert plant.state[0] > 0.1
        with Px4Client(b.port) as px4:
            px4.heartbeat()
            first = px4.frame()
            assert int(first.time_usec) == FRAME_US  # PX4's clock starts again
            state = px4.next("HIL_STATE_QUATERNION")
            assert [state.lat, state.lon, state.vx, state.vy, state.vz] == [
                -349285000,
                1386007000,
                0,
                0,
                0,
            ]
            assert plant.command == (0.0,) * 8
            assert plant.t_ns > 250 * FRAME_US * 1000  # model time and the log go on
        assert b.link.counters()["restarts"] == 1
    events = [m.data["message"] for m in open_log(b.mcap).iter_messages(["/events"])]
    assert any("a restart; the vehicle is back at its start" in e for e in events)


def test_one_px4_at_a_time_a_second_client_is_closed(tmp_path: Path) -> None:
    with _bridge(tmp_path) as b, Px4Client(b.port) as px4:
        px4.heartbeat()
        px4.frames(5)
        with socket.create_connection(("127.0.0.1", b.port), timeout=5) as other:
            px4.frames(2)  # the loop runs on, and takes the second client meanwhile
            assert other.recv(100) == b""  # closed at once
        px4.frames(5)
        assert b.link.counters()["connections_refused"] == 1


def test_bad_input_is_counted_and_logged_never_a_crash_and_never_a_step(tmp_path: Path) -> None:
    with _bridge(tmp_path) as b, Px4Client(b.port) as px4:
        plant = b.emulator.plant
        px4.heartbeat()
        s = px4.frames(3)
        px4.sensor()  # released by the last answer
        t = plant.t_ns
        px4.send_raw(b"hello, physics")
        bad_crc = bytearray(
            mavlink.MAVLink_hil_actuator_controls_message(
                int(s.time_usec) + FRAME_US, controls16(), 128, 1
            ).pack(px4.mav)
        )
        bad_crc[-1] ^= 0xFF
        px4.send_raw(bytes(bad_crc))
        nan = controls16([float("nan")])
        px4.send(
            mavlink.MAVLink_hil_actuator_controls_message(int(s.time_usec) + FRAME_US, nan, 128, 1)
        )
        px4.send(mavlink.MAVLink_attitude_message(0, 0, 0, 0, 0, 0, 0))  # not PX4's to send
        # the NaN controls still answer the frame (PX4 waits for the next), thrust unchanged
        nxt = px4.sensor()
        assert int(nxt.time_usec) == t // 1000 + FRAME_US
        assert plant.command == (0.0,) * 8
        px4.controls(int(nxt.time_usec))
        px4.frames(3)  # and the link goes on
        counters = b.link.counters()
        assert counters["bad_bytes"] >= len(b"hello, physics") + len(bad_crc) - 1
        assert counters["controls_rejected"] == 1
        assert counters["rx_ignored"] == 1
    rx = [m.data for m in open_log(b.mcap).iter_messages(["/autopilot/rx"])]
    bad = [m for m in rx if m["name"] == "BAD_DATA"]
    assert bad and bytes.fromhex(bad[0]["data"]).startswith(b"hello, physics")
    events = [m.data["message"] for m in open_log(b.mcap).iter_messages(["/events"])]
    assert any("controls[0] = nan" in e for e in events)


def test_every_message_in_and_out_is_in_the_log(tmp_path: Path) -> None:
    with _bridge(tmp_path) as b, Px4Client(b.port) as px4:
        px4.heartbeat()
        px4.frames(100)
        px4.sensor()  # the 100th answer was taken
        sent = list(px4.received)
    with open_log(b.mcap) as log:
        topics = log.summary().topics
        assert topics["/autopilot/tx"].schema_name == "hilbridge.MavlinkMessage"
        assert topics["/autopilot/rx"].schema_name == "hilbridge.MavlinkMessage"
        assert topics["/autopilot/rx"].message_count >= 101  # HEARTBEAT, 100 answers
        tx = [m.data for m in log.iter_messages(["/autopilot/tx"])]
    # what the log says went out is what PX4 got, byte for byte
    assert [m["name"] for m in tx[: len(sent)]] == [m.get_type() for m in sent]
    assert bytes.fromhex(tx[0]["data"]) == bytes(sent[0].get_msgbuf())
    assert tx[-1]["name"] == "HIL_SENSOR" and tx[-1]["fields"]["id"] == 0


def test_every_message_out_has_the_next_sequence_number_pymavlink_counts_no_loss(
    tmp_path: Path,
) -> None:
    """MAVLink's ``seq`` goes up by one per message sent, mod 256 (mavlink.io, packet
    serialization: "used to detect packet loss"): pymavlink's own connection, playing PX4 over
    the TCP link, sees > 256 messages numbered without a gap and counts no loss."""
    from pymavlink import mavutil

    with _bridge(tmp_path) as b:
        conn = mavutil.mavlink_connection(
            f"tcp:127.0.0.1:{b.port}", source_system=1, source_component=1, autoreconnect=False
        )
        try:
            conn.mav.heartbeat_send(mavlink.MAV_TYPE_SUBMARINE, mavlink.MAV_AUTOPILOT_PX4, 0, 0, 0)
            conn.mav.command_long_send(
                0, 0, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, 5000, 0, 0, 0, 0, 0,
            )  # fmt: skip
            got: list[tuple[str, int]] = []
            sensors = 0
            while sensors < 200:
                m = conn.recv_match(blocking=True, timeout=10)
                assert m is not None, f"no message from the link after {len(got)}"
                got.append((m.get_type(), m.get_seq()))
                if m.get_type() == "HIL_SENSOR":
                    sensors += 1
                    conn.mav.hil_actuator_controls_send(
                        m.time_usec, controls16(), mavlink.MAV_MODE_FLAG_SAFETY_ARMED, 1
                    )
            loss, count, errors = conn.mav_loss, conn.mav_count, conn.mav.total_receive_errors
            percent = conn.packet_loss()
        finally:
            conn.close()
    assert len(got) > 256  # the numbers wrapped at least once
    first = got[0][1]
    assert [s for _, s in got] == [(first + k) % 256 for k in range(len(got))]
    assert first == 0  # a connection's first message
    assert {k for k, _ in got} >= {"HIL_SENSOR", "HIL_STATE_QUATERNION", "COMMAND_ACK"}
    assert (loss, count, errors, percent) == (0, len(got), 0, 0)
