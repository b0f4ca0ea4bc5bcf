"""The vehicle's MAVLink endpoint: telemetry to a ground station, and the few requests it answers.

Telemetry (:mod:`hilbridge.devices.mavlink_telemetry`) goes out in ``service`` on integer-ns
deadlines in model time, at the bridge profile's ``rates_hz``. Answered requests:

* TIMESYNC with ``tc1 == 0``: the reply echoes ``ts1`` and carries our model time in ns as
  ``tc1`` (MAVLink's time-synchronisation protocol);
* COMMAND_LONG / COMMAND_INT: MAV_CMD_SET_MESSAGE_INTERVAL (µs; −1 disables, 0 restores the
  profile's rate), MAV_CMD_GET_MESSAGE_INTERVAL (answered with MESSAGE_INTERVAL) and
  MAV_CMD_REQUEST_MESSAGE (sent at the next service), each with a COMMAND_ACK; any other
  command is acknowledged MAV_RESULT_UNSUPPORTED;
* REQUEST_DATA_STREAM: ArduSub's stream groups, mapped to the messages we send (no ACK, as
  ArduPilot sends none).

Requests addressed to another system or component are ignored. Every answer (ACK, TIMESYNC,
MESSAGE_INTERVAL, a requested message) goes to the request's sender, not to the ground station.
Every packet in and out is logged to /mavlink/rx and /mavlink/tx (decoded fields and the raw
bytes); garbage, bad CRCs, truncated packets and unknown message ids are counted and reported
through ``bad_input``, and so, on a signed link, are unsigned and wrongly signed packets
(``unsigned``, ``wrong_signature``), which are never acted on.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable
from typing import Any

from hilbridge.devices.base import Device, DeviceContext, FaultLine
from hilbridge.devices.endpoints import MavlinkLinkEndpoint
from hilbridge.devices.mavlink_schedule import MessageSchedule
from hilbridge.devices.mavlink_telemetry import Telemetry
from hilbridge.estimation.dead_reckoning import NavConfig
from hilbridge.log.bus_schemas import MAVLINK_SCHEMA_NAME
from hilbridge.log.topics import MAVLINK_RX_TOPIC, MAVLINK_TX_TOPIC
from hilbridge.profiles.bridge import Mavlink
from hilbridge.protocols.errors import ErrorKind
from hilbridge.protocols.mavlink_telemetry import MESSAGE_IDS, MESSAGE_NAMES, clamp_int
from hilbridge.seeding import stream
from hilbridge.sensors.adxl202 import Adxl202Reading
from hilbridge.transports.bus_model import FaultModel
from hilbridge.transports.mavlink import MavlinkLink, Message, mavlink2
from hilbridge.units import NS_PER_S

#: at most this many telemetry messages are encoded in one tick
MESSAGES_PER_TICK = 2
#: messages that carry navigation states (the ones ground truth can replace)
_NAV_MESSAGES = frozenset({"ATTITUDE", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "VFR_HUD"})
_INT32_MAX = 2**31 - 1


def _message_class(name: str) -> Any:
    return getattr(mavlink2, f"MAVLink_{name.lower()}_message")


_CLASSES = {
    name: _message_class(name)
    for name in (*MESSAGE_IDS, "TIMESYNC", "COMMAND_ACK", "MESSAGE_INTERVAL")
}


def jsonable(value: Any) -> Any:
    """A decoded field as JSON takes it: bytes as hex, NaN and ±inf as null (MAVLink uses
    NaN for "unset" parameters, and the log must stay valid JSON)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, bytes | bytearray):
        return bytes(value).hex()
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, dict):
        # a message's fields are mostly plain numbers: those pass as they are, without a
        # call each (v - v is 0.0 for a finite float, NaN for NaN and ±inf)
        return {
            k: v if (t := type(v)) is int or (t is float and v - v == 0.0) else jsonable(v)
            for k, v in value.items()
        }
    return value


#: MAVLink 2's "signed" incompatibility flag, and the start byte of a MAVLink 2 packet
_IFLAG_SIGNED, _MAGIC_V2 = 0x01, 0xFD


def _bad_kind(reason: str, packet: bytes) -> str:
    if "CRC" in reason:
        return ErrorKind.BAD_CHECKSUM
    if "signature" in reason:  # refused by a signed link: say whether it was signed at all
        signed = len(packet) > 2 and packet[0] == _MAGIC_V2 and packet[2] & _IFLAG_SIGNED
        return "wrong_signature" if signed else "unsigned"
    return ErrorKind.BAD_FRAMING  # bad prefix, length, flags, a truncated packet


def _sender(msg: Message) -> Any:
    """Where a received message came from (a UDP address), or None (a stream's one peer)."""
    return getattr(msg, "sender", None)


def _msgid(param: float) -> int:
    """A message id passed as a float command parameter; −1 if it is none."""
    if not math.isfinite(param) or param != round(param) or not 0 <= param <= 0xFFFFFF:
        return -1
    return int(param)


class MavlinkEndpoint(Device):
    sensors = ("compass", "pressure", "adxl202", "dvl", "gps", "thrusters")

    def __init__(
        self,
        name: str,
        ctx: DeviceContext,
        profile: Mavlink,
        nav: NavConfig,
        *,
        start_ns: int = 0,
        signing_key: bytes | None = None,
        pty_group: int | None = None,
    ) -> None:
        super().__init__(name, ctx)
        self.profile = profile
        self.system_id = profile.system_id
        self.component_id = profile.component_id
        # ValueError: a bad name or offset
        self.schedule = MessageSchedule(profile.rates_hz, start_ns, profile.offsets_s)
        self.telemetry = Telemetry(nav, use_ground_truth=profile.use_ground_truth)
        self._rx = ctx.recorder.channel(MAVLINK_RX_TOPIC, MAVLINK_SCHEMA_NAME)
        self._tx = ctx.recorder.channel(MAVLINK_TX_TOPIC, MAVLINK_SCHEMA_NAME)
        self._requested: list[tuple[str, Any]] = []  # (message, who asked)
        self._backlog: list[str] = []
        #: injected link faults (bridge profile [mavlink.faults]); delayed messages wait here
        self.faults: FaultModel | None = None
        if profile.faults.active:
            self.faults = FaultModel(profile.faults, stream(ctx.seed, "bus.mavlink"), "mavlink")
        self._delayed: deque[tuple[int, Any, dict[str, Any], Any]] = deque()
        # a UDP link reads only when the tick's one poll(2) says it has input
        self.link = self.own(
            MavlinkLink(
                profile.url,
                system_id=profile.system_id,
                component_id=profile.component_id,
                pty_group=pty_group,
                signing_key=signing_key,
                wall_ns=ctx.wall_ns,
                poller=ctx.poller,
            )
        )
        #: a UDP link's service moves nothing (datagrams leave at once): not called per tick
        self._link_paced = self.link.paced

    # --- the Device hooks ------------------------------------------------------------------

    def receive(self, t_ns: int) -> Iterable[Any]:
        msgs = self.link.receive()
        for msg in msgs:
            self._log(self._rx, t_ns, msg, msg.to_dict())
        return msgs

    def handle(self, msg: Any, t_ns: int) -> None:
        try:
            self._handle(msg, t_ns)
        except Exception as exc:  # a request we mishandle must not stop the run
            self.bad_input(t_ns, "unhandled", f"{msg.get_type()}: {exc!r}")

    def on_reading(self, sensor: str, reading: Any, t_ns: int) -> None:
        telemetry = self.telemetry
        if isinstance(reading, Adxl202Reading):  # Telemetry.update's first case written in:
            telemetry.adxl = reading  # one at every physics step, sent at SCALED_IMU's 10 Hz
            telemetry.seen[sensor] = (t_ns, True)
        elif not telemetry.update(sensor, reading, t_ns):
            self.count("readings_ignored")

    def service(self, t_ns: int) -> None:
        # Device.service (emit, then the link's output), without the emit call on the ticks
        # with nothing due and nothing waiting: most of them
        if self.closed:
            return
        if t_ns >= self.schedule.next_due_ns or self._backlog or self._requested or self._delayed:
            self.emit(t_ns)
        if self._link_paced:
            self.link.service(t_ns)

    def emit(self, t_ns: int) -> None:
        if (
            t_ns < self.schedule.next_due_ns
            and not self._backlog
            and not self._requested
            and not self._delayed
        ):
            return  # most ticks: nothing due, nothing waiting
        # Messages whose deadlines fall in the same tick (every stream is due at t = 0, 1 s, …)
        # leave over the next ticks, a few per tick, so no tick encodes ten of them; their
        # deadlines are kept, so each stream's mean rate is exact.
        for name in self.schedule.due(t_ns):
            if name not in self._backlog:
                self._backlog.append(name)
        requested = self._requested[:MESSAGES_PER_TICK]
        del self._requested[:MESSAGES_PER_TICK]
        if requested:  # answers to REQUEST_MESSAGE, each to whoever asked
            thrust = self.ctx.thrust_command()
            truth = self.ctx.truth() if self.telemetry.use_ground_truth else None
            for name, to in requested:
                fields = self.telemetry.fields(
                    name,
                    t_ns,
                    truth=truth,
                    thrust_n=thrust,
                    unix_ns=self.ctx.wall_ns(),
                    errors_comm=self.errors_comm(),
                )
                self._send(name, fields, t_ns, to)
        due = self._backlog[:MESSAGES_PER_TICK]
        del self._backlog[:MESSAGES_PER_TICK]
        if due:
            truth = None
            if self.telemetry.use_ground_truth and not _NAV_MESSAGES.isdisjoint(due):
                truth = self.ctx.truth()
            thrust = self.ctx.thrust_command()
            for name in due:
                # the wall clock and the error tally go into SYSTEM_TIME and SYS_STATUS
                # alone: asked only for them (the 10 Hz messages' tick is the heaviest)
                fields = self.telemetry.fields(
                    name,
                    t_ns,
                    truth=truth,
                    thrust_n=thrust,
                    unix_ns=self.ctx.wall_ns() if name == "SYSTEM_TIME" else 0,
                    errors_comm=self.errors_comm() if name == "SYS_STATUS" else 0,
                )
                self._send(name, fields, t_ns)
        while self._delayed and self._delayed[0][0] <= t_ns:
            _, msg, fields, to = self._delayed.popleft()
            self._put(msg, fields, t_ns, to)

    def endpoint(self) -> MavlinkLinkEndpoint:
        return MavlinkLinkEndpoint(
            self.link.client_url(),
            self.system_id,
            self.component_id,
            self.profile.url,
            self.link.signed,
            self.profile.url if self.link.kind == "serial" else "",
            self.link.exposure() or "",
        )

    def input_fds(self) -> tuple[int, ...] | None:
        """A UDP link's socket, when the poller serves it (a stream link: every tick)."""
        return self.link.input_fds()

    def fault_line(self) -> FaultLine | None:
        return self

    def swap_faults(self, model: FaultModel | None) -> FaultModel | None:
        """A scenario's bus fault on the link (the messages this endpoint sends)."""
        old, self.faults = self.faults, model
        return old

    def counters(self) -> dict[str, int]:
        out = dict(self.counts)
        out.update({f"link_{k}": v for k, v in self.link.counts.items()})
        out["deadlines_skipped"] = self.schedule.skipped
        return out

    # --- helpers ---------------------------------------------------------------------------

    def errors_comm(self) -> int:
        """Bad inputs so far (SYS_STATUS.errors_comm)."""
        return sum(v for k, v in self.counts.items() if k.startswith("bad_"))

    def _log(self, channel: int, t_ns: int, msg: Message, fields: dict[str, Any]) -> None:
        fields.pop("mavpackettype", None)
        self.ctx.recorder.write(
            channel,
            t_ns,
            {
                "t": t_ns / NS_PER_S,
                "msgid": msg.get_msgId(),
                "name": msg.get_type(),
                "fields": jsonable(fields),
                "data": msg.get_msgbuf().hex(),  # a bytearray: its hex without a copy
            },
            self.ctx.wall_ns(),
        )

    def _send(self, name: str, fields: dict[str, Any], t_ns: int, to: Any = None) -> None:
        """Send a message (``to``: the sender of the request it answers; None: the peers)."""
        msg = _CLASSES[name](**fields)
        if self.faults is not None:  # the bridge profile's injected link faults
            d = self.faults.decide(t_ns)
            if d.is_fault:
                self.injected_fault(t_ns, f"{name}: {d.message()}")
            if d.dropped:
                return
            if d.delay_ns > 0:
                due = max(t_ns + d.delay_ns, self._delayed[-1][0] if self._delayed else 0)
                self._delayed.append((due, msg, dict(fields), to))
                return
        self._put(msg, fields, t_ns, to)  # every caller's fields are its own fresh dict

    def _put(self, msg: Any, fields: dict[str, Any], t_ns: int, to: Any = None) -> None:
        self.worked()
        self.link.send(msg, to, t_ns)
        self.count("tx")
        self._log(self._tx, t_ns, msg, fields)

    def _for_us(self, msg: Message) -> bool:
        ok = msg.target_system in (0, self.system_id) and msg.target_component in (
            0,
            self.component_id,
        )
        if not ok:
            self.count("rx_not_for_us")
        return bool(ok)

    def _handle(self, msg: Message, t_ns: int) -> None:
        kind = msg.get_type()
        self.count("rx")
        if kind == "BAD_DATA":
            data = bytes(msg.data)
            head = data[:32].hex()
            who = _sender(msg)
            sender = f" from {who[0]}:{who[1]}" if who else ""
            self.bad_input(
                t_ns, _bad_kind(msg.reason, data), f"{msg.reason}{sender} ({len(data)} B: {head})"
            )
        elif kind.startswith("UNKNOWN_"):
            self.bad_input(t_ns, ErrorKind.UNKNOWN_SENTENCE, f"unknown message id: {kind}")
        elif kind == "TIMESYNC":
            if msg.tc1 == 0:
                # tc1 = 0 marks a request: never answer with 0 (at model time 0)
                self._send("TIMESYNC", {"tc1": max(t_ns, 1), "ts1": msg.ts1}, t_ns, _sender(msg))
            else:
                self.count("timesync_replies_ignored")  # we send no requests
        elif kind in ("COMMAND_LONG", "COMMAND_INT"):
            if self._for_us(msg):
                self._command(msg, t_ns)
        elif kind == "REQUEST_DATA_STREAM":
            if self._for_us(msg):
                self._request_stream(msg, t_ns)
        else:
            self.count("rx_not_handled")

    def _command(self, msg: Message, t_ns: int) -> None:
        cmd = msg.command
        mid = _msgid(msg.param1)
        if cmd == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL:
            ok = abs(msg.param2) <= _INT32_MAX and self.schedule.set_interval_us(
                mid, msg.param2, t_ns
            )
            result = mavlink2.MAV_RESULT_ACCEPTED if ok else mavlink2.MAV_RESULT_DENIED
        elif cmd == mavlink2.MAV_CMD_GET_MESSAGE_INTERVAL:
            interval = self.schedule.interval_us(mid)
            self._send(
                "MESSAGE_INTERVAL",
                {"message_id": clamp_int(mid, 0, 0xFFFF), "interval_us": interval},
                t_ns,
                _sender(msg),
            )
            result = mavlink2.MAV_RESULT_ACCEPTED
        elif cmd == mavlink2.MAV_CMD_REQUEST_MESSAGE:
            name = MESSAGE_NAMES.get(mid)
            if name is not None and (name, _sender(msg)) not in self._requested:
                self._requested.append((name, _sender(msg)))
            result = mavlink2.MAV_RESULT_ACCEPTED if name else mavlink2.MAV_RESULT_DENIED
        else:
            result = mavlink2.MAV_RESULT_UNSUPPORTED
            self.count("commands_unsupported")
        ack = {
            "command": cmd,
            "result": result,
            "progress": 0,
            "result_param2": 0,
            "target_system": msg.get_srcSystem(),
            "target_component": msg.get_srcComponent(),
        }
        self._send("COMMAND_ACK", ack, t_ns, _sender(msg))

    def _request_stream(self, msg: Message, t_ns: int) -> None:
        if msg.start_stop not in (0, 1):
            self.count("streams_bad_start_stop")
            return
        names = self.schedule.request_stream(
            msg.req_stream_id, msg.req_message_rate, msg.start_stop == 1, t_ns
        )
        if not names:
            self.count("streams_unknown")
