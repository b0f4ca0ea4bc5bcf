"""PX4's ``simulator_mavlink`` link as a device that drives the loop (PX4 flies the vehicle):
a TCP server PX4 connects to, HIL_SENSOR out once per frame, HIL_ACTUATOR_CONTROLS back.

PX4 is the client: its ``simulator_mavlink`` module connects to TCP 4560 + instance, sends a
HEARTBEAT, asks for HIL_STATE_QUATERNION every 5 ms (COMMAND_LONG SET_MESSAGE_INTERVAL), then
runs its lockstep scheduler on the time of each HIL_SENSOR with sensor id 0 and answers it with
HIL_ACTUATOR_CONTROLS (its clock then *is* that time, so the answer carries it). Facts and
sources: ``../shared/reference/autopilots.md``; the wire forms: :mod:`hilbridge.protocols.
px4_hil`; in words: docs/protocols.md, "PX4 link". The link is the loop's
:class:`~hilbridge.runtime.lockstep.FrameSource`:

* **frames** are of one length, 10⁹/``frame_rate_hz`` ns (250 Hz by default, PX4's SITL IMU
  rate: 4 ms), the remainder carried (:class:`FrameClock`), so model time and PX4's clock agree
  exactly. PX4's clock counts from the model time of its connection: the first HIL_SENSOR says
  one frame (4000 µs), never 0.
* :meth:`Px4HilLink.next_frame` steps when the frame may go. PX4's simulation docs
  (docs.px4.io, Simulation, "Lockstep Simulation"): the simulator sends HIL_SENSOR, PX4 runs
  one iteration and answers with HIL_ACTUATOR_CONTROLS, the simulator waits for that answer
  before it steps; the system starts with a "freewheeling" period in which the simulator sends
  HIL_SENSOR (and so runs PX4's clock) until PX4 has initialised and answers. So: the first
  frame of a connection goes at once; until PX4's first HIL_ACTUATOR_CONTROLS, one goes per
  frame period of wall time (PX4 boots at real time, thrust off). After that a frame goes when
  the answer to the last HIL_SENSOR has come (``time_usec`` at least that HIL_SENSOR's: an older
  one is applied but answers nothing). While PX4 is armed (``mode`` has
  MAV_MODE_FLAG_SAFETY_ARMED) and in lockstep (``flags`` bit 0), nothing steps without that
  answer: model time waits (a stall of 5 s is noted in ``/events``). A disarmed PX4 (its
  controls all zero) that has not answered within one frame period of wall time gets the next
  frame anyway, so that a PX4 whose outputs are sparse while disarmed cannot stall the run; it
  stays exact lockstep whenever PX4 does answer. A PX4 not in lockstep (flag clear) runs on its
  own clock: frames then go at real time, on the latest controls.
* :meth:`Px4HilLink.frame_done`, after the tick, sends what PX4 gets for the end of the step,
  HIL_SENSOR last (it is what lets PX4 run): HIL_GPS for each new fix of the GPS model (none
  while its antenna is under water), HIL_STATE_QUATERNION (the truth) at the interval PX4 asked
  for (5 ms: 200 Hz on 4 ms frames), a HEARTBEAT each second, and HIL_SENSOR: accelerometer
  and gyro from the vehicle's IMU model sampled on the truth after the step, the magnetometer
  when the compass model has a new reading, and the barometer (absolute pressure, its standard
  atmosphere altitude and the temperature, together as a barometer reports them) when the
  pressure model has one. The pressure is the water's as the sensor reads it, or with
  ``pressure_medium = "air"`` the standard atmosphere's at altitude −depth: PX4's air-data
  module turns pressure into altitude with the standard atmosphere only (PX4 issue #20073),
  so water pressure reads there as some 800 m of altitude per metre of depth.
* controls → thrust: ``controls[i]`` through the vehicle's ``[px4_mixer]``
  (:class:`~hilbridge.protocols.px4_hil.Px4Mixer`), the plant's command (:meth:`command`).

One PX4 at a time: a second connection is accepted and closed at once (noted). A PX4 that
disconnects leaves the loop waiting for the next connection; the next one is a PX4 restart: the
vehicle goes back to its start, thrust off, and PX4's clock starts again. Every MAVLink message
in and out goes to ``/autopilot/rx`` and ``/autopilot/tx`` (``hilbridge.MavlinkMessage``);
bytes that are not MAVLink are counted, logged as one ``BAD_DATA`` record per run of them and
reported (rate-limited), never a crash and never a step.
"""

from __future__ import annotations

import math
import operator
import select
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from hilbridge.autopilot.stall import StallWatch
from hilbridge.devices.base import Device, DeviceContext
from hilbridge.devices.endpoints import Px4HilEndpoint
from hilbridge.devices.mavlink_endpoint import jsonable
from hilbridge.log.bus_schemas import MAVLINK_SCHEMA_NAME
from hilbridge.log.schemas import LogLevel
from hilbridge.log.topics import AUTOPILOT_RX_TOPIC, AUTOPILOT_TX_TOPIC
from hilbridge.model.truth import Truth
from hilbridge.profiles.environment import GeodeticOrigin
from hilbridge.protocols.ardupilot_json import FrameClock, pose_ned
from hilbridge.protocols.errors import ErrorKind, Rejected
from hilbridge.protocols.px4_hil import (
    ActuatorControls,
    Px4Mixer,
    actuator_controls,
    hil_gps,
    hil_sensor,
    hil_state_quaternion,
    pressure_altitude_m,
    pressure_at_altitude_pa,
)
from hilbridge.sensors.compass import CompassReading
from hilbridge.sensors.geodesy import LocalTangentPlane
from hilbridge.sensors.gps import GpsReading
from hilbridge.sensors.imu import Imu
from hilbridge.sensors.mounting import Vec3, specific_force
from hilbridge.sensors.pressure import PressureReading
from hilbridge.transports.tcp import Address, TcpServer
from hilbridge.units import NS_PER_S, STANDARD_GRAVITY_M_S2

#: HIL_STATE_QUATERNION's interval until PX4 asks for another (it asks for 5 ms)
STATE_INTERVAL_NS = 5_000_000
#: the simulator's MAVLink ids: the vehicle's system, the IMU's component (MAV_COMP_ID_IMU)
SYSTEM_ID, COMPONENT_ID = 1, mavlink.MAV_COMP_ID_IMU
#: [assumption] the temperature a vehicle without a thermometer (no compass) reports, °C
DEFAULT_TEMPERATURE_C = 20.0
#: the sensors whose readings the link sends on
LINK_SENSORS = ("compass", "pressure", "gps")
#: the messages of every frame, whose fields are all numbers (or lists of them): logged
#: without pymavlink's to_dict (a tenth of a frame's work at 250 Hz)
NUMERIC_MESSAGES = frozenset(
    {"HIL_SENSOR", "HIL_STATE_QUATERNION", "HIL_ACTUATOR_CONTROLS", "HIL_GPS", "HEARTBEAT"}
)


def _codec() -> Any:
    """A MAVLink 2 codec of the common dialect (the HIL messages), parsing robustly."""
    mav = mavlink.MAVLink(None, srcSystem=SYSTEM_ID, srcComponent=COMPONENT_ID)
    mav.robust_parsing = True
    return mav


class _Outbox:
    """The file of the sending codec: what ``MAVLink.send`` writes is kept, to go out in one
    piece (one TCP send per frame)."""

    def __init__(self) -> None:
        self.buf = bytearray()

    def write(self, data: bytes) -> None:
        self.buf += data

    def take(self) -> bytes:
        out = bytes(self.buf)
        self.buf.clear()
        return out


def _sender() -> Any:
    """The connection's sending codec: ``MAVLink.send`` numbers each message (``seq`` + 1 mod
    256 per message: MAVLink's packet serialization, mavlink.io/en/guide/serialization.html,
    byte 4 ``seq``, "used to detect packet loss; components increment value for each message
    sent"; ``MAVLink_message.pack`` alone does not count) and writes it to an :class:`_Outbox`.
    Kept apart from the parser (``_Session.mav``, started afresh after an error), so that the
    numbering goes on whatever PX4 sends."""
    return mavlink.MAVLink(_Outbox(), srcSystem=SYSTEM_ID, srcComponent=COMPONENT_ID)


@dataclass
class _Session:
    """One PX4 connection: its clock, its codec, and where the lockstep stands."""

    peer: Address
    #: model time PX4's clock counts from (its connection)
    base_ns: int
    clock: FrameClock
    #: the parser of what PX4 sends (started afresh after an error)
    mav: Any = field(default_factory=_codec)
    #: the codec of what goes to PX4 (its sequence numbers)
    tx: Any = field(default_factory=_sender)
    #: PX4 has sent a valid MAVLink message
    started: bool = False
    heartbeats: int = 0
    controls: ActuatorControls | None = None
    #: time_usec of the last HIL_SENSOR sent (None: none yet) and whether it was answered
    sent_usec: int | None = None
    answered: bool = False
    sent_wall_s: float = 0.0
    #: HIL_STATE_QUATERNION: its interval (None: PX4 turned it off) and its next due time
    state_interval_ns: int | None = STATE_INTERVAL_NS
    state_due_ns: int = 0
    heartbeat_due_ns: int = 0


class Px4HilLink(Device):
    """The simulator side of PX4's ``simulator_mavlink``: a TCP server (loopback by default)."""

    def __init__(
        self,
        name: str,
        ctx: DeviceContext,
        mixer: Px4Mixer,
        truth_now: Callable[[], Truth],
        *,
        host: str = "127.0.0.1",
        port: int = 4560,
        frame_rate_hz: int = 250,
        imu: Imu | None = None,
        origin: GeodeticOrigin | None = None,
        gravity_m_s2: float = STANDARD_GRAVITY_M_S2,
        sensors: Iterable[str] = LINK_SENSORS,
        gps_vdop: float | None = None,
        pressure_medium: str = "water",
    ) -> None:
        """``mixer``: PX4's controls → thrust; ``truth_now``: the plant's present truth (after
        the step); ``imu``: the IMU model of HIL_SENSOR's accelerometer and gyro (None: exact,
        no errors); ``origin``: the geodetic origin of the NED frame (HIL_STATE_QUATERNION's
        position); ``sensors``: the vehicle's sensors (those of :data:`LINK_SENSORS` it has are
        sent on); ``gps_vdop``: HIL_GPS's VDOP (the GPS model reports only HDOP);
        ``pressure_medium``: abs_pressure as the water's ("water") or as the standard
        atmosphere's at altitude −depth ("air"; the bridge profile's ``pressure_medium``)."""
        if frame_rate_hz <= 0:
            raise ValueError(f"frame rate must be > 0 Hz, got {frame_rate_hz}")
        if pressure_medium not in ("water", "air"):
            raise ValueError(f"pressure medium must be water or air, got {pressure_medium!r}")
        super().__init__(name, ctx)
        self.mixer = mixer
        self.truth_now = truth_now
        self.imu = imu
        self.frame_rate_hz = frame_rate_hz
        self._period_s = 1.0 / frame_rate_hz
        self._g = gravity_m_s2
        self.origin = origin or GeodeticOrigin()
        self.plane = LocalTangentPlane.at(self.origin)
        self.pressure_medium = pressure_medium
        self.gps_vdop = gps_vdop
        have = set(sensors)
        self.sensors = tuple(s for s in LINK_SENSORS if s in have)
        self.server = self.own(TcpServer(host, port))
        rec = ctx.recorder
        self._rx_ch = rec.channel(AUTOPILOT_RX_TOPIC, MAVLINK_SCHEMA_NAME)
        self._tx_ch = rec.channel(AUTOPILOT_TX_TOPIC, MAVLINK_SCHEMA_NAME)
        self._zero = (0.0,) * len(mixer.control_of)
        self.thrust: tuple[float, ...] = self._zero
        self.session: _Session | None = None
        #: connections so far (the second and later are PX4 restarts)
        self.connections = 0
        # the sensor readings that have not gone out yet
        self._mag_ut: Vec3 | None = None
        self._pressure_pa: float | None = None
        self._temperature_c: float | None = None if "compass" in have else DEFAULT_TEMPERATURE_C
        self._fixes: list[tuple[GpsReading, Vec3]] = []
        self._stall = StallWatch(
            "no answer from PX4 for {:.0f} s: it stopped or is paused (model time waits for it)"
        )

    # --- the loop's frame source -----------------------------------------------------------

    def next_frame(self, t_ns: int, timeout_s: float) -> int | None:
        """The next frame's step (ns), once it may go (module docstring), within ``timeout_s``;
        connections and PX4's messages are taken while waiting (only from the sockets the
        poll says are readable: no read or accept that would only fail)."""
        end = time.monotonic() + timeout_s
        server = self.server
        ready = select.select(server.fds(), [], [], 0)[0]
        while True:
            if ready:
                self._take_input(t_ns, ready)
            now = time.monotonic()
            go, due = self._may_step(now)
            s = self.session
            if go and s is not None:
                if s.sent_usec is not None and not s.answered:
                    self.count("frames_unanswered")
                self._stall.resumed(self.note, t_ns)
                self.count("frames")
                return s.clock.advance(self.frame_rate_hz)
            wait = end - now
            if wait <= 0 or self.closed:
                if s is not None and s.controls is not None:
                    self._stall.waited(self.note, t_ns, timeout_s)
                return None
            if due is not None:
                wait = min(wait, max(0.0, due - now))
            # what the kernel did not take yet goes out while waiting: the answer PX4 waits for
            # may be in it (the loop's own flush comes only with the next tick)
            server.flush()
            ready = select.select(server.fds(), server.write_fds(), [], wait)[0]

    def frame_done(self, t_ns: int, dt_ns: int) -> None:
        """After the tick from ``t_ns``: what PX4 gets for the step's end, HIL_SENSOR last."""
        s = self.session
        if s is None:  # PX4 went away during the tick
            return
        truth = self.truth_now()
        t_end = truth.t_ns
        px4_ns = t_end - s.base_ns  # PX4's clock
        msgs: list[Any] = []
        for reading, velocity in self._fixes:
            msgs.append(self._gps(reading, velocity, px4_ns))
        self._fixes.clear()
        if s.state_interval_ns is not None and t_end >= s.state_due_ns:
            msgs.append(self._state(truth, px4_ns))
            s.state_due_ns += s.state_interval_ns
            if s.state_due_ns <= t_end:  # frames longer than the interval: one per frame
                s.state_due_ns = t_end + s.state_interval_ns
        if t_end >= s.heartbeat_due_ns:
            msgs.append(
                mavlink.MAVLink_heartbeat_message(
                    mavlink.MAV_TYPE_GENERIC,
                    mavlink.MAV_AUTOPILOT_INVALID,
                    0,
                    0,
                    mavlink.MAV_STATE_ACTIVE,
                    3,
                )
            )
            s.heartbeat_due_ns += NS_PER_S
        msgs.append(self._sensor(truth, px4_ns))
        self._send(msgs, t_end)
        s.sent_usec, s.answered, s.sent_wall_s = px4_ns // 1000, False, time.monotonic()

    def command(self, t_ns: int) -> tuple[float, ...]:
        """The thrust per thruster PX4's last controls ask for (N): the plant's command."""
        return self.thrust

    # --- when a frame may go -----------------------------------------------------------------

    def _may_step(self, now: float) -> tuple[bool, float | None]:
        """(the frame may go now; else the wall time at which it may without an answer, or
        None if only PX4's answer, or PX4 itself, lets it go)."""
        s = self.session
        if s is None:
            return False, None
        if s.sent_usec is None:  # the connection's first frame
            return True, None
        c = s.controls
        if c is not None and not c.lockstep:  # PX4 on its own clock: real time
            due = s.sent_wall_s + self._period_s
            return now >= due, due
        if s.answered:
            return True, None
        if c is not None and c.armed:  # lockstep and armed: only its answer
            return False, None
        due = s.sent_wall_s + self._period_s  # booting or disarmed: real time without it
        return now >= due, due

    # --- input -------------------------------------------------------------------------------

    def _take_input(self, t_ns: int, ready: list[int]) -> None:
        """Input from the descriptors in ``ready``: the client's first (a restarted PX4's old
        connection ends, EOF, before its new one is taken, which would otherwise be refused as
        a second client), then the listening socket's."""
        server = self.server
        if self.session is not None and server.client_fd in ready:
            self._read(t_ns)
        if server.fileno() not in ready:
            return
        got = server.accept()
        if got.gone is not None and self.session is not None:
            self._disconnected(t_ns)
        for peer in got.refused:
            self.count("connections_refused")
            self.note(
                t_ns,
                f"a second client from {peer[0]}:{peer[1]} was closed: one PX4 at a time "
                f"(connected: {self._peer()})",
            )
        if got.new is not None:
            self._connected(got.new, t_ns)
            self._read(t_ns)  # what it sent with its connection (its HEARTBEAT)

    def _read(self, t_ns: int) -> None:
        data, ended = self.server.read()
        if data:
            self._feed(data, t_ns)
        if ended:
            self._disconnected(t_ns)

    def _feed(self, data: bytes, t_ns: int) -> None:
        s = self.session
        assert s is not None
        try:
            msgs = s.mav.parse_buffer(data) or []
        except Exception as exc:  # robust parsing reports errors as BAD_DATA; be sure
            s.mav = _codec()  # a parser in an unknown state: start afresh
            msgs = [mavlink.MAVLink_bad_data(bytearray(data), f"parser error: {exc!r}")]
        bad, reason = bytearray(), ""
        for m in msgs:
            if m.get_type() == "BAD_DATA":
                bad += bytes(m.data)
                reason = reason or str(m.reason)
                continue
            if bad:
                self._bad(bytes(bad), reason, t_ns)
                bad, reason = bytearray(), ""
            self._log(self._rx_ch, t_ns, m)
            self._handle(m, t_ns)
        if bad:
            self._bad(bytes(bad), reason, t_ns)

    def _bad(self, data: bytes, reason: str, t_ns: int) -> None:
        """One run of bytes that are not MAVLink (or fail its CRC): counted, logged, reported."""
        self.count("bad_bytes", len(data))
        self.ctx.recorder.write(
            self._rx_ch,
            t_ns,
            {
                "t": t_ns / NS_PER_S,
                "msgid": -1,
                "name": "BAD_DATA",
                "fields": {"reason": reason, "length": len(data)},
                "data": data.hex(),
            },
            self.ctx.wall_ns(),
        )
        kind = ErrorKind.BAD_CHECKSUM if "CRC" in reason else ErrorKind.BAD_FRAMING
        self.rejected(Rejected(kind, f"{reason} ({len(data)} bytes)", data[:32]), t_ns)

    def _handle(self, m: Any, t_ns: int) -> None:
        s = self.session
        assert s is not None
        kind = m.get_type()
        self.count("rx")
        if not s.started:
            s.started = True
            self.note(
                t_ns,
                f"first message from PX4: {kind} (system {m.get_srcSystem()}, component "
                f"{m.get_srcComponent()})",
                LogLevel.INFO,
            )
        if kind == "HIL_ACTUATOR_CONTROLS":
            self._controls(m, t_ns)
        elif kind == "HEARTBEAT":
            s.heartbeats += 1
        elif kind == "COMMAND_LONG":
            self._command(m, t_ns)
        elif kind.startswith("UNKNOWN_"):
            self.count("rx_unknown_id")
        else:
            self.count("rx_ignored")

    def _controls(self, m: Any, t_ns: int) -> None:
        s = self.session
        assert s is not None
        got = actuator_controls(m)
        if isinstance(got, Rejected):
            # it still answers the frame (PX4 now waits for the next one); the thrust stays
            self.count("controls_rejected")
            self.rejected(got, t_ns)
        else:
            self._controls_changed(s.controls, got, t_ns)
            s.controls = got
            self.thrust = self.mixer.thrusts(got.controls)
        if s.sent_usec is not None and int(m.time_usec) >= s.sent_usec:
            if not s.answered:
                s.answered = True
                self.count("frames_answered")
        else:
            self.count("controls_late")  # answers an earlier HIL_SENSOR (or none)

    def _controls_changed(
        self, old: ActuatorControls | None, new: ActuatorControls, t_ns: int
    ) -> None:
        if old is None:
            self.note(
                t_ns,
                f"first HIL_ACTUATOR_CONTROLS: lockstep {'on' if new.lockstep else 'off'}, "
                f"{'armed' if new.armed else 'disarmed'}",
                LogLevel.INFO,
            )
        elif new.armed != old.armed:
            what = (
                "armed: every frame waits for its answer"
                if new.armed and new.lockstep
                else "armed"
                if new.armed
                else "disarmed: a frame unanswered for one period goes anyway"
            )
            self.note(t_ns, f"PX4 {what}", LogLevel.INFO)
        if (old is None or new.lockstep != old.lockstep) and not new.lockstep:
            self.note(
                t_ns,
                "PX4 is not in lockstep (HIL_ACTUATOR_CONTROLS.flags bit 0 clear): frames go "
                "at real time on its latest controls",
            )

    def _command(self, m: Any, t_ns: int) -> None:
        """COMMAND_LONG: PX4 asks for HIL_STATE_QUATERNION's interval; anything else is
        unsupported. Answered with COMMAND_ACK."""
        s = self.session
        assert s is not None
        result = mavlink.MAV_RESULT_UNSUPPORTED
        if (
            m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
            and m.param1 == mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION
        ):
            interval_us = m.param2  # MAVLink: -1 off, 0 the default, else µs
            result = mavlink.MAV_RESULT_ACCEPTED
            if interval_us == -1:
                s.state_interval_ns = None
            elif interval_us == 0:
                s.state_interval_ns = STATE_INTERVAL_NS
            elif interval_us > 0:  # also false for NaN
                s.state_interval_ns = max(1, round(interval_us * 1000))
            else:
                result = mavlink.MAV_RESULT_DENIED
        else:
            self.count("commands_unsupported")
        ack = mavlink.MAVLink_command_ack_message(
            m.command, result, 0, 0, m.get_srcSystem(), m.get_srcComponent()
        )
        self._send([ack], t_ns)

    # --- connections -------------------------------------------------------------------------

    def _peer(self) -> str:
        s = self.session
        return f"{s.peer[0]}:{s.peer[1]}" if s is not None else "none"

    def _connected(self, peer: Address, t_ns: int) -> None:
        self.connections += 1
        self.session = _Session(peer, t_ns, FrameClock(t_ns))
        self.session.state_due_ns = self.session.heartbeat_due_ns = t_ns
        self.thrust = self._zero
        self._mag_ut = self._pressure_pa = None
        self._fixes.clear()
        self._stall.reset()
        if self.connections > 1:
            self.count("restarts")
            self.ctx.reset_vehicle()
            self.note(
                t_ns,
                f"PX4 connected again from {peer[0]}:{peer[1]}: a restart; the vehicle is "
                "back at its start, thrust off, and PX4's clock starts again",
                LogLevel.WARNING,
            )
        else:
            self.note(
                t_ns,
                f"PX4 connected from {peer[0]}:{peer[1]}: HIL_SENSOR at real time until it "
                "answers, then in lockstep",
                LogLevel.INFO,
            )

    def _disconnected(self, t_ns: int) -> None:
        self.note(
            t_ns,
            f"PX4 ({self._peer()}) disconnected: the loop waits for it to connect again "
            "(a new connection restarts the vehicle)",
        )
        self.session = None
        self.thrust = self._zero

    # --- output ------------------------------------------------------------------------------

    def _sensor(self, truth: Truth, px4_ns: int) -> Any:
        if self.imu is not None:
            m = self.imu.measure(truth)
            gyro, accel = m[0], m[1]
        else:
            nu = truth.nu
            gyro, accel = (nu[3], nu[4], nu[5]), specific_force(truth, (0.0, 0.0, 0.0), self._g)
        mag, self._mag_ut = self._mag_ut, None
        pressure = altitude = temperature = None
        if self._pressure_pa is not None and self._temperature_c is not None:
            pressure, self._pressure_pa = self._pressure_pa, None
            altitude, temperature = pressure_altitude_m(pressure), self._temperature_c
        self.count("hil_sensor")
        return hil_sensor(
            px4_ns,
            accel_m_s2=accel,
            gyro_rad_s=gyro,
            mag_ut=mag,
            abs_pressure_pa=pressure,
            pressure_alt_m=altitude,
            temperature_c=temperature,
            sensor_id=0,
        )

    def _gps(self, reading: GpsReading, velocity: Vec3, px4_ns: int) -> Any:
        self.count("hil_gps")
        return hil_gps(
            px4_ns,
            fix=True,
            latitude_deg=reading.latitude_deg or 0.0,
            longitude_deg=reading.longitude_deg or 0.0,
            altitude_m=reading.altitude_m or 0.0,
            hdop=reading.hdop,
            vdop=self.gps_vdop,
            velocity_ned_m_s=velocity,
            satellites=reading.satellites,
        )

    def _state(self, truth: Truth, px4_ns: int) -> Any:
        """HIL_STATE_QUATERNION: attitude, body rates, position and NED velocity of the truth;
        the acceleration is CO's inertial acceleration in body axes, v̇ + ω × v (no gravity)."""
        position, velocity, quaternion = pose_ned(truth)
        lat, lon, alt = self.plane.to_geodetic(*position)
        u, v, w, p, q, r = truth.nu
        du, dv, dw = truth.nu_dot[:3]
        self.count("hil_state_quaternion")
        return hil_state_quaternion(
            px4_ns,
            quaternion_wxyz=quaternion,
            rates_rad_s=(p, q, r),
            latitude_deg=lat,
            longitude_deg=lon,
            altitude_m=alt,
            velocity_ned_m_s=velocity,
            accel_m_s2=(du + q * w - r * v, dv + r * u - p * w, dw + p * v - q * u),
        )

    def _send(self, msgs: list[Any], t_ns: int) -> None:
        """Encode ``msgs`` with the connection's sending codec (the next sequence number each:
        :func:`_sender`), log each, and write them in one piece."""
        s = self.session
        if s is None:
            return
        tx = s.tx
        for m in msgs:
            tx.send(m)
            self._log(self._tx_ch, t_ns, m)
        if not self.server.send(tx.file.take()):
            self.count("send_dropped")

    def _log(self, channel: int, t_ns: int, msg: Any) -> None:
        kind = msg.get_type()
        if kind in NUMERIC_MESSAGES:  # every frame's: numbers only, read directly
            fields = _numeric_fields(msg)
        else:  # to_dict decodes text fields; jsonable makes bytes hex and NaN null
            fields = jsonable(msg.to_dict())
            fields.pop("mavpackettype", None)
        self.ctx.recorder.write(
            channel,
            t_ns,
            {
                "t": t_ns / NS_PER_S,
                "msgid": msg.get_msgId(),
                "name": kind,
                "fields": fields,
                "data": bytes(msg.get_msgbuf()).hex(),
            },
            self.ctx.wall_ns(),
        )

    # --- the device's other hooks ---------------------------------------------------------------

    def on_reading(self, sensor: str, reading: Any, t_ns: int) -> None:
        if self.session is None:
            return
        if isinstance(reading, CompassReading):
            self._temperature_c = reading.temperature_c
            if not reading.magnetometer_out_of_range:
                self._mag_ut = reading.magnetometer_ut
        elif isinstance(reading, PressureReading):
            if self.pressure_medium == "air":  # the model's depth, as a column of air
                altitude = self.origin.altitude_m - reading.depth_m
                self._pressure_pa = pressure_at_altitude_pa(altitude)
            else:
                self._pressure_pa = reading.pressure_pa
        elif isinstance(reading, GpsReading) and reading.fix:
            # a receiver under water has no fix: PX4 gets nothing
            self._fixes.append((reading, _velocity_ned(self.ctx.truth())))

    def endpoint(self) -> Px4HilEndpoint:
        host, port = self.server.local_address()
        return Px4HilEndpoint(host, port)

    def counters(self) -> dict[str, int]:
        return {**self.counts, **{f"tcp_{k}": v for k, v in self.server.counters().items()}}


#: a numeric message type → (its field names, a getter of all their values, a getter of the
#: scalars among them, the positions of the arrays)
_NUMERIC: dict[type, tuple[list[str], Any, Any, tuple[int, ...]]] = {}


def _numeric_fields(msg: Any) -> dict[str, Any]:
    """A message of numbers (and arrays of them) as the log takes it: the fields by name,
    NaN and ±inf as null (:func:`_number`). One test of the sum for all of them first: the
    message of every frame is finite, and is then taken as it is."""
    spec = _NUMERIC.get(type(msg))
    if spec is None:
        names = list(msg.get_fieldnames())
        getter: Any = operator.attrgetter(*names) if len(names) > 1 else None
        arrays = tuple(i for i, n in enumerate(names) if type(getattr(msg, n)) is list)
        scalars = [i for i in range(len(names)) if i not in arrays]
        scalar: Any = operator.itemgetter(*scalars) if arrays and len(scalars) > 1 else None
        spec = _NUMERIC[type(msg)] = (names, getter, scalar, arrays)
    names, getter, scalar, arrays = spec
    if getter is None or (arrays and scalar is None):  # one field, or one scalar: plainly
        return {n: _number(getattr(msg, n)) for n in names}
    values = getter(msg)
    try:
        total = sum(scalar(values)) if arrays else sum(values)
        for i in arrays:
            total += sum(values[i])
        finite = math.isfinite(total)
    except (TypeError, OverflowError):  # not numbers after all, or too large for a float
        finite = False
    if not finite:  # one is NaN or infinite (or the sum overflowed): value by value
        return {n: _number(v) for n, v in zip(names, values, strict=True)}
    if arrays:
        return {n: list(v) if type(v) is list else v for n, v in zip(names, values, strict=True)}
    return dict(zip(names, values, strict=True))


def _number(value: Any) -> Any:
    """A numeric field as JSON takes it: NaN and ±inf as null (the log stays valid JSON)."""
    if type(value) is float:
        return value if math.isfinite(value) else None
    if type(value) is list:
        return [_number(v) for v in value]
    return value


def _velocity_ned(truth: Truth) -> Vec3:
    """The velocity over ground in NED (HIL_GPS's: the GPS model has no velocity error)."""
    return pose_ned(truth)[1]
