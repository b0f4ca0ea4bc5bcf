"""ArduPilot SITL's JSON physics link as a device that drives the loop (ArduSub flies the
vehicle): servo packets in, one physics step per frame, the state line out.

SITL sends one servo packet per frame and blocks until the answer comes back
(docs/protocols.md, "Autopilot links"; the wire forms are in
:mod:`hilbridge.protocols.ardupilot_json`). The link is the loop's
:class:`~hilbridge.runtime.lockstep.FrameSource`:

* :meth:`ArduPilotJsonLink.next_frame` waits for a packet. A new frame (first, next, or after
  a gap) sets the thrusters from its pulses through the vehicle's ESC map and asks for a step
  of exactly its frame period (the remainder of 10⁹/rate carried, :class:`FrameClock`). A
  resent frame (the same count: SITL got no answer) is answered again with the line already
  sent, without a step. A count that goes back (SITL restarted) puts the vehicle back at its
  start, thrust off, and SITL's time starts again from the next answer.
* :meth:`ArduPilotJsonLink.frame_done`, after the tick (every other device has had its turn
  on the same model time), answers with the state at the end of the step: position,
  velocity and attitude from the truth, gyro and specific force from the vehicle's IMU model
  sampled on that truth, and the altimeter's last range as ``rng_1``.

A datagram that is not a servo packet is counted and logged (``/autopilot/servo`` with its
bytes and the reason, and ``/events``, rate-limited), never answered and never a step.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import hilbridge.log.autopilot_schemas  # noqa: F401  (registers the /autopilot/* schemas)
from hilbridge.autopilot.stall import StallWatch
from hilbridge.devices.base import Device, DeviceContext
from hilbridge.devices.endpoints import ArduPilotJsonEndpoint
from hilbridge.log.autopilot_schemas import (
    AUTOPILOT_SERVO_SCHEMA_NAME,
    AUTOPILOT_STATE_SCHEMA_NAME,
)
from hilbridge.log.deferred import writer
from hilbridge.log.schemas import LogLevel
from hilbridge.log.topics import AUTOPILOT_SERVO_TOPIC, AUTOPILOT_STATE_TOPIC
from hilbridge.model.esc import EscMap
from hilbridge.model.truth import Truth
from hilbridge.protocols.ardupilot_json import (
    FrameClock,
    FrameKind,
    ServoPacket,
    decode_servo,
    frame_kind,
    pose_ned,
    state_line,
)
from hilbridge.protocols.errors import Rejected
from hilbridge.sensors.altimeter import AltimeterReading
from hilbridge.sensors.imu import Imu
from hilbridge.sensors.mounting import Vec3
from hilbridge.transports.udp import Address, UdpPort
from hilbridge.units import NS_PER_S, STANDARD_GRAVITY_M_S2


class ArduPilotJsonLink(Device):
    """The JSON link: a UDP server (loopback by default) that SITL sends its frames to."""

    def __init__(
        self,
        name: str,
        ctx: DeviceContext,
        esc: EscMap,
        truth_now: Callable[[], Truth],
        *,
        host: str = "127.0.0.1",
        port: int = 9002,
        imu: Imu | None = None,
        gravity_m_s2: float = STANDARD_GRAVITY_M_S2,
        altimeter: bool = False,
        spin_s: float = 0.0,
    ) -> None:
        """``esc``: the vehicle's servo channels → thrust; ``truth_now``: the plant's present
        truth (after the step); ``imu``: the IMU model the gyro and accelerometer fields come
        from (None: the exact rates and specific force, no errors); ``altimeter``: the link
        takes the altimeter's readings as ``rng_1``; ``spin_s``: how long :meth:`next_frame`
        polls the socket without blocking before it blocks (0: it blocks at once; the
        bridge's ``[autopilot] wait = "spin"``)."""
        super().__init__(name, ctx)
        self.esc = esc
        self.truth_now = truth_now
        self.imu = imu
        if spin_s < 0.0:
            raise ValueError(f"spin_s must be >= 0 s, got {spin_s}")
        self.spin_s = spin_s
        self._g = gravity_m_s2
        if altimeter:
            self.sensors = ("altimeter",)
        self.udp = self.own(UdpPort(host, port, learn="explicit"))
        rec = ctx.recorder
        self._servo_ch = rec.channel(AUTOPILOT_SERVO_TOPIC, AUTOPILOT_SERVO_SCHEMA_NAME)
        self._state_ch = rec.channel(AUTOPILOT_STATE_TOPIC, AUTOPILOT_STATE_SCHEMA_NAME)
        # /autopilot/servo's JSON is formatted by the recorder's process, off the frame
        self._write_format = writer(rec, "write_format")
        self._servo_formats: dict[tuple[int, int], str] = {}
        self.clock = FrameClock()
        self.frame_count: int | None = None
        self.thrust: tuple[float, ...] = (0.0,) * len(esc.names)
        #: the autopilot that sent the frame being answered
        self.peer: Address | None = None
        #: model time SITL's timestamps count from (moved at a restart)
        self._base_ns = 0
        self._reply: bytes | None = None
        self._rng_m: float | None = None
        self._stall = StallWatch(
            "no frame for {:.0f} s: the autopilot stopped or is paused (model time waits for it)"
        )

    # --- the loop's frame source -----------------------------------------------------------

    def next_frame(self, t_ns: int, timeout_s: float) -> int | None:
        """The next frame's step (ns), once a new frame came within ``timeout_s``; resends
        are answered while waiting. With ``spin_s`` > 0 the socket is polled without blocking
        for that long before the wait blocks (no wake-up to pay, at the cost of a busy core)."""
        end = time.monotonic() + timeout_s
        udp, spin_s = self.udp, self.spin_s
        while True:
            got = None
            if spin_s > 0.0:
                got = self._spin(udp, min(end, time.monotonic() + spin_s))
            if got is None:
                remaining = end - time.monotonic()
                if remaining <= 0 or self.closed:
                    if self.frame_count is not None:
                        self._stall.waited(self.note, t_ns, timeout_s)
                    return None
                # the answer just went out, so nothing is there yet: wait in the read itself
                got = self._wait(remaining)
            if got is not None:
                step = self._take(got[0], got[1], t_ns)
                if step is not None:
                    if self._stall.idle_s:  # it waited (a whole WAIT_S) since the last frame
                        self._stall.resumed(self.note, t_ns)
                    return step

    def _wait(self, timeout_s: float) -> tuple[bytes, Address] | None:
        """The next datagram, blocking for it up to about ``timeout_s``: one system call
        (:meth:`UdpPort.wait_receive`), not a select and then a read."""
        return self.udp.wait_receive(timeout_s)

    @staticmethod
    def _spin(udp: UdpPort, until: float) -> tuple[bytes, Address] | None:
        """One datagram, polled for without blocking until ``until`` (monotonic s)."""
        receive, now = udp.receive, time.monotonic
        while True:
            got = receive()
            if got is not None or now() >= until:
                return got

    def frame_done(self, t_ns: int, dt_ns: int) -> None:
        """Answer the frame from ``t_ns`` with the state at its end, ``t_ns + dt_ns``."""
        truth = self.truth_now()
        t_end = truth.t_ns
        if self.imu is not None:
            m = self.imu.measure(truth)
            gyro, accel = m[0], m[1]
        else:
            gyro, accel = _exact_imu(truth, self._g)
        position, velocity, quaternion = pose_ned(truth)
        line = state_line(
            t_end - self._base_ns, gyro, accel, position, velocity, quaternion, self._rng_m
        )
        self._reply = line
        self._send(line, t_end, resent=False)

    def command(self, t_ns: int) -> tuple[float, ...]:
        """The thrust per thruster the last frame's pulses ask for (N): the plant's command."""
        return self.thrust

    # --- one datagram ----------------------------------------------------------------------

    def _take(self, data: bytes, addr: Address, t_ns: int) -> int | None:
        """One datagram: the step it asks for, or None (refused, or a resend answered)."""
        packet = decode_servo(data)
        if isinstance(packet, Rejected):
            self._log_servo(
                t_ns,
                {
                    "kind": "rejected",
                    "data": packet.raw.hex(),
                    "error": f"{packet.kind}: {packet.detail}",
                },
            )
            self.rejected(packet, t_ns)
            return None
        kind = frame_kind(self.frame_count, packet.frame_count)
        self.count(_COUNTER[kind])
        # (_NEXT: the member looked up once; an Enum class's attribute costs 0.2 µs a time)
        if kind is not _NEXT and self._other_kind(kind, packet, addr, t_ns):
            return None
        self.frame_count, self.peer = packet.frame_count, addr
        self.thrust = self.esc.thrusts(packet.pwm_us)
        step = self.clock.advance(packet.frame_rate_hz)
        self._log_taken(packet, kind, self.thrust, step, t_ns)
        return step

    def _other_kind(self, kind: FrameKind, packet: ServoPacket, addr: Address, t_ns: int) -> bool:
        """A frame that is not the next: True if it is answered without a step (a resend)."""
        if kind is FrameKind.DUPLICATE:
            self._log_taken(packet, kind, (), 0, t_ns)
            if self._reply is not None:
                self.peer = addr
                self._send(self._reply, t_ns, resent=True)
            return True
        if kind is FrameKind.RESTART:
            self.ctx.reset_vehicle()
            self._base_ns, self.clock = t_ns, FrameClock(t_ns)
            self._reply = None
            self.note(
                t_ns,
                f"frame count went back from {self.frame_count} to {packet.frame_count}: the "
                "autopilot restarted; the vehicle is back at its start, thrust off",
                LogLevel.WARNING,
            )
        elif kind is FrameKind.GAP and self.frame_count is not None:
            self.count("frames_lost", packet.frame_count - self.frame_count - 1)
        elif kind is FrameKind.FIRST:
            self.note(
                t_ns,
                f"first frame from {addr[0]}:{addr[1]}: {packet.channels} channels at "
                f"{packet.frame_rate_hz} Hz",
                LogLevel.INFO,
            )
        return False

    def _send(self, line: bytes, t_ns: int, *, resent: bool) -> None:
        if self.peer is None or self.frame_count is None:
            return
        if not self.udp.send(line, self.peer):
            self.count("send_errors")
        self.count("lines_resent" if resent else "lines_out")
        self.ctx.recorder.write(
            self._state_ch,
            t_ns,
            {
                "t": t_ns / NS_PER_S,
                "frame_count": self.frame_count,
                "resent": resent,
                "line": line.decode("ascii"),
            },
            self.ctx.wall_ns(),
        )

    def _log_servo(self, t_ns: int, message: dict[str, Any]) -> None:
        """A ``/autopilot/servo`` message of these fields (``t`` added here)."""
        message["t"] = t_ns / NS_PER_S
        self.ctx.recorder.write(self._servo_ch, t_ns, message, self.ctx.wall_ns())

    def _log_taken(
        self,
        packet: ServoPacket,
        kind: FrameKind,
        thrust: tuple[float, ...],
        step_ns: int,
        t_ns: int,
    ) -> None:
        """The ``/autopilot/servo`` message of a packet taken (its fields: the schema's), its
        JSON left to the recorder (:func:`_servo_format`)."""
        pwm = packet.pwm_us
        fmt = self._servo_formats.get((len(pwm), len(thrust)))
        if fmt is None:
            fmt = self._servo_formats[len(pwm), len(thrust)] = _servo_format(len(pwm), len(thrust))
        self._write_format(
            self._servo_ch,
            t_ns,
            fmt,
            (
                packet.frame_count,
                packet.frame_rate_hz,
                kind.value,
                *pwm,
                *thrust,
                step_ns,
                t_ns / NS_PER_S,
            ),
            self.ctx.wall_ns(),
        )

    # --- the device's other hooks ------------------------------------------------------------

    def on_reading(self, sensor: str, reading: Any, t_ns: int) -> None:
        if isinstance(reading, AltimeterReading):
            self._rng_m = reading.range_m if reading.valid else None

    def endpoint(self) -> ArduPilotJsonEndpoint:
        host, port = self.udp.local_address()
        return ArduPilotJsonEndpoint(host, port)

    def counters(self) -> dict[str, int]:
        return {**self.counts, **{f"udp_{k}": v for k, v in self.udp.counters().items()}}


#: each kind of frame's counter
_COUNTER = {kind: f"frames_{kind}" for kind in FrameKind}
_NEXT = FrameKind.NEXT


def _servo_format(channels: int, thrusters: int) -> str:
    """The JSON of a servo packet's log message, as one %-format: the same fields a dict would
    give, without building one and rounding each thrust in Python per frame (``%.6f`` reads
    back as the same float as ``round(f, 6)``: both are the correctly rounded decimal)."""
    return (
        '{"frame_count":%d,"frame_rate_hz":%d,"kind":"%s","pwm_us":['
        + ",".join(["%d"] * channels)
        + '],"thrust_n":['
        + ",".join(["%.6f"] * thrusters)
        + '],"step_ns":%d,"t":%r}'
    )


def _exact_imu(truth: Truth, g: float) -> tuple[Vec3, Vec3]:
    """Gyro and specific force at CO without errors (a vehicle with no IMU model)."""
    from hilbridge.sensors.mounting import specific_force

    nu = truth.nu
    return (nu[3], nu[4], nu[5]), specific_force(truth, (0.0, 0.0, 0.0), g)
