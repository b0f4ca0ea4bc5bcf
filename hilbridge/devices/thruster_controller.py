"""The thruster controller, on CAN (the DBC) or on a serial line of its own.

Both variants share :class:`~hilbridge.devices.thruster_logic.ThrusterControllerLogic` (arming,
clamping, the watchdog) and differ only in how commands arrive and status leaves. Status comes
from the thruster feedback sensor (rpm, current per thruster) at ``status_rate_hz``.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from typing import Any

import can

from hilbridge.devices.base import Device, DeviceContext, FaultLine, Suspendable
from hilbridge.devices.endpoints import CanEndpoint, SerialEndpoint
from hilbridge.devices.thruster_logic import Happening, ThrusterControllerLogic
from hilbridge.log.bus_schemas import CAN_FRAME_SCHEMA_NAME, SERIAL_BYTES_SCHEMA_NAME
from hilbridge.log.schemas import LogLevel
from hilbridge.log.topics import (
    CAN_RX_TOPIC,
    CAN_TX_TOPIC,
    CHANNEL_CLOSED,
    CHANNEL_OPENED,
    serial_topic,
)
from hilbridge.model.thrusters import ThrusterBank
from hilbridge.profiles.bridge import ThrusterController
from hilbridge.protocols import thruster_serial
from hilbridge.protocols.errors import ErrorKind, Rejected
from hilbridge.protocols.thruster_can import CanRejected, ThrusterCanCodec
from hilbridge.protocols.thruster_messages import ControllerStatus, ThrusterFault, ThrusterStatus
from hilbridge.scenarios.profile import FaultKind
from hilbridge.transports.can import CanTransport
from hilbridge.transports.pty import PtyPort
from hilbridge.transports.timed_can import TimedCanTransport
from hilbridge.units import NS_PER_S

#: [assumption] the controller's supply: a 24 V battery, sagging 0.05 V per ampere drawn
SUPPLY_V, SUPPLY_OHM = 24.0, 0.05
#: [assumption] motor temperature: the tank water (22 °C) plus 1 °C per ampere
WATER_C, KELVIN_PER_A = 22.0, 1.0


class _ControllerBase(Device):
    """The controller's logic and its status reports; the wire is the subclass's."""

    sensors = ("thrusters",)

    def __init__(
        self, name: str, ctx: DeviceContext, bank: ThrusterBank, settings: ThrusterController
    ) -> None:
        super().__init__(name, ctx)
        self.logic = ThrusterControllerLogic(
            bank, round(settings.watchdog_timeout_s * NS_PER_S), settings.armed_at_start
        )
        self.status_period_ns = round(NS_PER_S / settings.status_rate_hz)
        # a round starts status_offset_s into each period: on ticks of its own
        # (docs/protocols.md, "When each periodic job runs")
        self._next_status_ns = round(settings.status_offset_s * NS_PER_S) % self.status_period_ns
        self._counter = 0
        self._rpm: tuple[float, ...] = (0.0,) * bank.count
        self._current: tuple[float, ...] = (0.0,) * bank.count
        self._pending: list[ThrusterStatus | ControllerStatus] = []

    def command(self, t_ns: int) -> tuple[float, ...]:
        """The thrust setpoints now in force (the emulator's thrust source): the logic's
        :attr:`~hilbridge.devices.thruster_logic.ThrusterControllerLogic.thrust_n`."""
        return self.logic.thrust_n

    def on_reading(self, sensor: str, reading: Any, t_ns: int) -> None:
        self._rpm, self._current = tuple(reading.rpm), tuple(reading.current_a)

    # --- the Device hooks: what both wires share ------------------------------------------

    def handle(self, cmd: Any, t_ns: int) -> None:
        if not self._silent():  # a hung controller hears nothing
            self._log(t_ns, self.logic.handle(cmd, t_ns))

    def after_input(self, t_ns: int) -> None:
        happened = self.logic.check_watchdog(t_ns)  # every tick; most ticks nothing
        if happened:
            self._log(t_ns, happened)

    def emit(self, t_ns: int) -> None:
        if not self._pending and t_ns < self._next_status_ns:
            return  # most ticks: no round due and none under way (_next_report: None)
        report = self._next_report(t_ns)
        if report is not None:
            self.worked()
            self.report(report, t_ns)

    def report(self, status: ThrusterStatus | ControllerStatus, t_ns: int) -> None:
        """Send one status report on the wire."""
        raise NotImplementedError

    # --- helpers ---------------------------------------------------------------------------

    def _log(self, t_ns: int, happenings: list[Happening]) -> None:
        for h in happenings:
            level = LogLevel.WARNING if h.level == "warning" else LogLevel.INFO
            self.note(t_ns, h.message, level)

    def _silent(self) -> bool:
        """A scenario's controller.silent: the controller neither listens nor reports."""
        faults = self.ctx.faults
        return faults is not None and faults.find(FaultKind.CONTROLLER_SILENT) is not None

    def _extra_faults(self, i: int) -> ThrusterFault:
        """A scenario's thruster.fault_bit on thruster i: those bits set in its status."""
        faults = self.ctx.active_faults()
        if faults is None:
            return ThrusterFault.NONE
        hit = faults.find(FaultKind.THRUSTER_FAULT_BIT, self.logic.bank.names[i])
        return ThrusterFault(int(hit[1].value or 0) & 0x3F) if hit else ThrusterFault.NONE

    def _statuses(self) -> list[ThrusterStatus]:
        # made on the tick a report round falls due (with MAVLink's 10 Hz messages): the
        # supply voltage once, the scenario's faults looked up only while one is in force
        current, rpm, counter, faults = self._current, self._rpm, self._counter, self.logic.faults
        voltage = SUPPLY_V - SUPPLY_OHM * sum(abs(a) for a in current)
        active = self.ctx.active_faults() is not None
        out = []
        for i in range(self.logic.n):
            amps = abs(current[i])
            f = faults[i] | self._extra_faults(i) if active else faults[i]
            temperature = WATER_C + KELVIN_PER_A * amps
            out.append(ThrusterStatus(i + 1, rpm[i], amps, voltage, temperature, f, counter))
        return out

    def _status_due(self, t_ns: int) -> bool:
        if t_ns < self._next_status_ns:
            return False
        self._next_status_ns += self.status_period_ns
        self._counter = (self._counter + 1) % 16
        return True

    def _next_report(self, t_ns: int) -> ThrusterStatus | ControllerStatus | None:
        """The report to send in this tick. A report round (each thruster's status, then the
        controller's) is snapshot when due and sent one message per tick, as a controller
        cycling through its thrusters does — and so that no single tick encodes all seven."""
        if self._status_due(t_ns):
            self._pending = [*self._statuses(), self.logic.controller_status(self._counter)]
            self._pending.reverse()
        if self._silent():
            self._pending.clear()
            return None
        return self._pending.pop() if self._pending else None


class CanThrusterController(_ControllerBase):
    """The controller as a CAN node, speaking ``profiles/can/thrusters.dbc``."""

    def __init__(
        self,
        ctx: DeviceContext,
        bank: ThrusterBank,
        transport: CanTransport,
        codec: ThrusterCanCodec,
        settings: ThrusterController,
        name: str = "thrusters",
    ) -> None:
        super().__init__(name, ctx, bank, settings)
        self.transport = self.own(transport)
        self.codec = codec
        rec = ctx.recorder
        self._rx = rec.channel(CAN_RX_TOPIC, CAN_FRAME_SCHEMA_NAME)
        self._tx = rec.channel(CAN_TX_TOPIC, CAN_FRAME_SCHEMA_NAME)
        # an adapter with a serial side (slcan) logs its bytes too, as they crossed its pty
        self._raw: dict[str, int] = {}
        transport.on_raw = self._log_raw
        transport.on_fault = lambda direction, d, msg: self.injected_fault(
            d.t_ns, f"{direction} 0x{msg.arbitration_id:X}: {d.message()}"
        )
        #: the client's channel as last logged (a python-can bus is open from the start)
        self._channel_open = transport.is_open
        #: whether a poll would find nothing (an slcan pty without input, no frame delayed
        #: by faults); None for a bus that cannot tell (python-can's: every tick is read)
        self._idle_input = getattr(transport, "idle_input", None)

    def _log_raw(self, direction: str, data: bytes, t_ns: int) -> None:
        channel = self._raw.get(direction)
        if channel is None:  # the first bytes that way: the adapter's link names the topic
            link = self.transport.endpoint()["channel"].rsplit("/", 1)[-1]
            topic = serial_topic(link, direction)
            channel = self._raw[direction] = self.ctx.recorder.channel(
                topic, SERIAL_BYTES_SCHEMA_NAME
            )
        self.log_bytes(channel, t_ns, data)

    def _frame_record(
        self,
        msg: can.Message,
        t_ns: int,
        error: str | None,
        described: tuple[str | None, Mapping[str, Any] | None] = (None, None),
    ) -> dict[str, Any]:
        name, signals = described
        return {
            "t": t_ns / NS_PER_S,
            "id": msg.arbitration_id,
            "extended": msg.is_extended_id,
            "remote": msg.is_remote_frame,
            "dlc": msg.dlc,
            "data": bytes(msg.data).hex(),
            "name": name,
            "signals": None if signals is None else dict(signals),
            "error": error,
        }

    # --- the Device hooks ------------------------------------------------------------------

    def poll(self, t_ns: int) -> None:
        idle = self._idle_input
        if idle is not None and idle():  # most ticks: no frame, no line, only the watchdog
            logic = self.logic
            # after_input, written in: the watchdog's call only once it can trip
            if t_ns > logic.watchdog_due_ns and not self.closed:
                happened = logic.check_watchdog(t_ns)
                if happened:
                    self._log(t_ns, happened)
            return
        super().poll(t_ns)

    def service(self, t_ns: int) -> None:
        # Device.service (emit, then the bus's paced output), without the emit call on the
        # ticks with no status round due or under way: most of them
        if self.closed:
            return
        if self._pending or t_ns >= self._next_status_ns:
            self.emit(t_ns)
        self.transport.service(t_ns)

    def receive(self, t_ns: int) -> Iterator[Any]:
        tr = self.transport
        frames = tr.poll(t_ns)
        if tr.errors or tr.notes:  # rare: nothing copied on the other ticks
            errors, notes = list(tr.errors), list(tr.notes)
            tr.errors.clear()
            tr.notes.clear()
            yield from errors  # the adapter's: input it could not make a frame of
            for note in notes:
                self.note(t_ns, note)
        if tr.is_open != self._channel_open:  # the client sent O or C (slcan)
            self._channel_open = tr.is_open
            self.note(t_ns, CHANNEL_OPENED if tr.is_open else CHANNEL_CLOSED, LogLevel.INFO)
        if not frames:
            return
        wall = self.ctx.wall_ns()
        for msg in frames:
            self.count("frames_in")
            received = self.codec.read(msg)
            cmd = received.command
            if isinstance(cmd, Rejected):
                record = self._frame_record(msg, t_ns, f"{cmd.kind}: {cmd.detail}")
            else:
                record = self._frame_record(msg, t_ns, None, (received.name, received.signals))
            self.ctx.recorder.write(self._rx, t_ns, record, wall)
            yield cmd

    def rejected(self, item: Rejected, t_ns: int) -> None:
        if item.kind is ErrorKind.UNKNOWN_ID:
            self.logic.unknown_id_count += 1
        else:
            self.logic.malformed_count += 1
        if isinstance(item, CanRejected):  # a frame the DBC refuses
            head = f"0x{item.arbitration_id:X} [{item.dlc}] {item.raw.hex()}"
            self.bad_input(t_ns, str(item.kind), f"{head}: {item.detail}")
        else:  # the adapter's serial side: a line it could not make a frame of
            self.bad_input(t_ns, f"slcan {item.kind}", f"{item.detail}: {item.raw!r}")

    def report(self, status: ThrusterStatus | ControllerStatus, t_ns: int) -> None:
        if isinstance(status, ThrusterStatus):
            msg = self.codec.encode_status(status)
        else:
            msg = self.codec.encode_controller_status(status)
        if self.transport.send(msg, t_ns):
            self.count("frames_out")
            described = self.codec.describe(msg) or (None, None)
            record = self._frame_record(msg, t_ns, None, described)
            self.ctx.recorder.write(self._tx, t_ns, record, self.ctx.wall_ns())
        else:
            self.count("frames_not_sent")

    def endpoint(self) -> CanEndpoint:
        ep = self.transport.endpoint()
        return CanEndpoint(
            ep["interface"], ep["channel"], ep["bitrate"], str(self.codec.dbc_path.resolve())
        )

    def fault_line(self) -> FaultLine | None:
        tr = self.transport
        return tr if isinstance(tr, TimedCanTransport) else None

    def counters(self) -> dict[str, int]:
        return {**self.counts, **self.transport.counters()}


class SerialThrusterController(_ControllerBase):
    """The same controller on a serial line (docs/protocols.md, thruster serial protocol)."""

    def __init__(
        self,
        ctx: DeviceContext,
        bank: ThrusterBank,
        port: PtyPort,
        settings: ThrusterController,
        name: str = "thrusters",
    ) -> None:
        super().__init__(name, ctx, bank, settings)
        self.port = self.own(port)
        self.parser = thruster_serial.ThrusterSerialParser(bank.count)
        self._rx = ctx.recorder.channel(serial_topic(name, "rx"), SERIAL_BYTES_SCHEMA_NAME)
        self._tx = ctx.recorder.channel(serial_topic(name, "tx"), SERIAL_BYTES_SCHEMA_NAME)

    def receive(self, t_ns: int) -> Iterable[Any]:
        data = self.port.read(t_ns)
        if not data:
            return ()
        self.log_bytes(self._rx, t_ns, data)
        return self.parser.feed(data)

    def rejected(self, item: Rejected, t_ns: int) -> None:
        self.logic.malformed_count += 1
        super().rejected(item, t_ns)

    def report(self, status: ThrusterStatus | ControllerStatus, t_ns: int) -> None:
        if isinstance(status, ThrusterStatus):
            out = thruster_serial.encode_status(status)
        else:
            out = thruster_serial.encode_controller_status(status)
        self.log_bytes(self._tx, t_ns, out, self.port.write(out, t_ns))

    def endpoint(self) -> SerialEndpoint:
        return SerialEndpoint(self.port.path, self.port.baud, "hilbridge-thruster-serial")

    def fault_line(self) -> FaultLine | None:
        return self.port

    def port_line(self) -> Suspendable | None:
        return self.port
