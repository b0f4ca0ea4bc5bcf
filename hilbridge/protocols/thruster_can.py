"""The thruster controller on CAN: ``profiles/can/thrusters.dbc`` through cantools.

The DBC is the only source of the frames: their identifiers, extended flag, DLC and signal
layout all come from the database (as cantools' ``tester.py`` takes them), found by message
name — ``THRUSTER_ARM`` and ``THRUSTER_<n>_SETPOINT`` sent by ``PC104`` (the onboard computer),
``CONTROLLER_STATUS`` and ``THRUSTER_<n>_STATUS`` sent by ``THRUSTER_CTRL``. The number of
thrusters is the number of setpoint messages the DBC defines (eight in the shipped one); a
vehicle with fewer accepts only the first ones. Nothing here packs bits; the table is in
``docs/protocols.md``.

Every received frame goes through one check (:meth:`ThrusterCanCodec._lookup`: a classic data
frame, an identifier the receiving side knows with the DBC's extended flag, the DBC's DLC)
before its signals are decoded, once. :meth:`ThrusterCanCodec.read` is the controller's receive
side: a frame → the typed command with the signals it carried, or a :class:`CanRejected`;
it never raises.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can
import cantools
from cantools.database.can import Database, Message, Signal

from hilbridge.profiles.paths import shipped_profiles_dir
from hilbridge.protocols.errors import ErrorKind, Rejected
from hilbridge.protocols.thruster_messages import (
    ARM_MAGIC,
    COUNTER_MODULO,
    ArmCommand,
    ControllerStatus,
    SetpointCommand,
    SetpointMode,
    ThrusterFault,
    ThrusterStatus,
)

ARM = "THRUSTER_ARM"
CONTROLLER_STATUS = "CONTROLLER_STATUS"
_SETPOINT = re.compile(r"THRUSTER_(\d+)_SETPOINT")
_STATUS = re.compile(r"THRUSTER_(\d+)_STATUS")

#: status fault signal ↔ flag
_FAULT_SIGNALS: dict[str, ThrusterFault] = {
    "FaultWatchdog": ThrusterFault.WATCHDOG_TIMEOUT,
    "FaultClamped": ThrusterFault.SETPOINT_CLAMPED,
    "FaultNotArmed": ThrusterFault.NOT_ARMED,
    "FaultOvercurrent": ThrusterFault.OVERCURRENT,
    "FaultOverTemperature": ThrusterFault.OVER_TEMPERATURE,
    "FaultNoResponse": ThrusterFault.NO_RESPONSE,
}

#: decoded frames remembered (ThrusterCanCodec._lookup), forgotten all at once when full
_DECODED_MAX = 1024

_FAULT_BITS = tuple((name, int(flag)) for name, flag in _FAULT_SIGNALS.items())


def default_dbc_path() -> Path:
    """Absolute path of the shipped ``thrusters.dbc`` (what a client hands to cantools)."""
    return (shipped_profiles_dir() / "can" / "thrusters.dbc").resolve()


def setpoint_name(thruster: int) -> str:
    return f"THRUSTER_{thruster}_SETPOINT"


def status_name(thruster: int) -> str:
    return f"THRUSTER_{thruster}_STATUS"


@dataclass(frozen=True, slots=True)
class CanRejected(Rejected):
    """A frame the controller rejects; ``raw`` is its data, ``arbitration_id`` its id and
    ``dlc`` its data length code (which a remote frame has without data)."""

    arbitration_id: int
    dlc: int


_ErrorFn = Callable[[ErrorKind, str], CanRejected]


def _limits(signal: Signal) -> tuple[float, float]:
    if signal.minimum is None or signal.maximum is None:
        raise ValueError(f"DBC signal {signal.name} has no [min|max]")
    return float(signal.minimum), float(signal.maximum)


def _raw_limits(signal: Signal) -> tuple[float, float]:
    """The physical values the signal's bits can carry at all."""
    if signal.is_signed:
        lo, hi = -(2 ** (signal.length - 1)), 2 ** (signal.length - 1) - 1
    else:
        lo, hi = 0, 2**signal.length - 1
    a, b = lo * signal.scale + signal.offset, hi * signal.scale + signal.offset
    return min(a, b), max(a, b)


def _numbers(values: Mapping[str, Any]) -> dict[str, float]:
    """The numeric signal values (choices are not decoded)."""
    return {k: float(v) for k, v in values.items() if isinstance(v, int | float)}


def _clip(value: float, limits: tuple[float, float]) -> float:
    return min(max(value, limits[0]), limits[1])


@dataclass(frozen=True, slots=True)
class Received:
    """A frame as the controller received it: what it commands (or why it was rejected) and,
    when it is a frame of the DBC, its message name and signal values as cantools decodes them
    (for the log)."""

    command: SetpointCommand | ArmCommand | CanRejected
    name: str | None = None
    signals: Mapping[str, Any] | None = None


@dataclass(frozen=True, slots=True)
class _Entry:
    message: Message
    #: the thruster the message is about (1…n), or 0 for the arm / controller messages
    thruster: int


def _numbered(db: Database, pattern: re.Pattern[str]) -> dict[int, Message]:
    return {
        int(m.group(1)): message
        for message in db.messages
        if (m := pattern.fullmatch(message.name)) is not None
    }


class ThrusterCanCodec:
    """Encode and decode the thruster controller's frames with the DBC.

    ``thruster_count`` (default: as many as the DBC defines) limits which setpoints the
    controller accepts: a setpoint for a thruster beyond it is an unknown identifier.
    """

    def __init__(self, dbc_path: Path | str | None = None, thruster_count: int | None = None):
        self.dbc_path = Path(dbc_path) if dbc_path is not None else default_dbc_path()
        db = cantools.database.load_file(str(self.dbc_path))
        if not isinstance(db, Database):
            raise ValueError(f"{self.dbc_path} is not a CAN database")
        self.db = db
        setpoints, statuses = _numbered(db, _SETPOINT), _numbered(db, _STATUS)
        defined = len(setpoints)
        if (
            not defined
            or set(setpoints) != set(range(1, defined + 1))
            or set(statuses) != set(setpoints)
        ):
            raise ValueError(
                f"{self.dbc_path}: needs THRUSTER_1…n_SETPOINT and THRUSTER_1…n_STATUS messages, "
                f"has setpoints {sorted(setpoints)} and statuses {sorted(statuses)}"
            )
        count = defined if thruster_count is None else thruster_count
        if not 1 <= count <= defined:
            raise ValueError(
                f"{self.dbc_path}: defines {defined} thrusters; thruster_count must be "
                f"1-{defined}, got {count}"
            )
        self.thruster_count = count
        self._arm = db.get_message_by_name(ARM)
        self._controller = db.get_message_by_name(CONTROLLER_STATUS)
        self._setpoints = {n: setpoints[n] for n in range(1, count + 1)}
        self._statuses = {n: statuses[n] for n in range(1, count + 1)}
        #: what the controller receives, and what it sends (what PC104 receives), by identifier
        self._commands = {self._arm.frame_id: _Entry(self._arm, 0)} | {
            m.frame_id: _Entry(m, n) for n, m in self._setpoints.items()
        }
        self._reports = {self._controller.frame_id: _Entry(self._controller, 0)} | {
            m.frame_id: _Entry(m, n) for n, m in self._statuses.items()
        }
        #: (id, data) → the signals cantools decoded from them: a steady setpoint, or a
        #: status that has not changed, is decoded once (copies are handed out)
        self._decoded: dict[tuple[int, bytes], dict[str, Any]] = {}
        #: message name → its signals' [min, max] (a status frame's clipping, looked up once)
        self._signal_limits: dict[str, dict[str, tuple[float, float]]] = {}
        sp = self._setpoints[1]
        self.thrust_limits_n = _limits(sp.get_signal_by_name("Thrust"))
        lo, hi = _limits(sp.get_signal_by_name("SpeedLevel"))
        self.speed_level_limits = (int(lo), int(hi))

    # -- the one check of a received frame -------------------------------------------------

    def _lookup(
        self, msg: can.Message, known: dict[int, _Entry], what: str
    ) -> tuple[_Entry, dict[str, Any]] | CanRejected:
        """The frame's DBC entry and its signals (decoded once), or why it is not one of
        ``known``."""
        data = bytes(msg.data)
        ident = msg.arbitration_id

        def error(kind: ErrorKind, detail: str) -> CanRejected:
            return CanRejected(kind, detail, data, ident, msg.dlc)

        if msg.is_error_frame or msg.is_remote_frame or msg.is_fd:
            return error(ErrorKind.NOT_DATA_FRAME, "not a classic CAN data frame")
        entry = known.get(ident)
        if entry is not None and msg.is_extended_id != entry.message.is_extended_frame:
            size = "29" if entry.message.is_extended_frame else "11"
            return error(ErrorKind.EXTENDED_ID, f"{entry.message.name} has a {size}-bit identifier")
        if entry is None:
            if msg.is_extended_id and not any(e.message.is_extended_frame for e in known.values()):
                return error(ErrorKind.EXTENDED_ID, "29-bit identifier; the DBC uses 11-bit ones")
            return error(ErrorKind.UNKNOWN_ID, f"0x{ident:03X} is not {what}")
        message = entry.message
        if msg.dlc != message.length or len(data) != message.length:
            return error(
                ErrorKind.WRONG_DLC, f"{message.name} has DLC {message.length}, got {msg.dlc}"
            )
        key = (ident, data)  # the checks above passed: the id names the message
        values = self._decoded.get(key)
        if values is None:
            got = message.decode(data, decode_choices=False, scaling=True)
            if not isinstance(got, dict):
                raise TypeError("cantools returned a multiplexed container")
            values = got
            if len(self._decoded) >= _DECODED_MAX:
                self._decoded.clear()
            self._decoded[key] = values
        return entry, dict(values)

    # -- controller receive side ---------------------------------------------------------

    def read(self, msg: can.Message) -> Received:
        """A frame from the bus → the command it carries (or why it was rejected), with its
        decoded signals."""
        found = self._lookup(msg, self._commands, "a command to THRUSTER_CTRL")
        if isinstance(found, CanRejected):
            return Received(found)
        entry, raw = found
        data = bytes(msg.data)

        def error(kind: ErrorKind, detail: str) -> CanRejected:
            return CanRejected(kind, detail, data, msg.arbitration_id, msg.dlc)

        values = _numbers(raw)
        command: SetpointCommand | ArmCommand | CanRejected
        if entry.thruster == 0:
            command = self._decode_arm(values, error)
        else:
            command = self._decode_setpoint(entry.thruster, values, error)
        return Received(command, entry.message.name, raw)

    def decode(self, msg: can.Message) -> SetpointCommand | ArmCommand | CanRejected:
        """A frame from the bus → the command it carries, or why it was rejected."""
        return self.read(msg).command

    def describe(self, msg: can.Message) -> tuple[str, Mapping[str, Any]] | None:
        """The DBC message name and signals of a frame either side sends, or None."""
        for known in (self._reports, self._commands):
            found = self._lookup(msg, known, "")
            if not isinstance(found, CanRejected):
                return found[0].message.name, found[1]
        return None

    @staticmethod
    def _decode_arm(values: dict[str, float], error: _ErrorFn) -> ArmCommand | CanRejected:
        if values["Magic"] != ARM_MAGIC:
            return error(ErrorKind.BAD_VALUE, f"Magic is {int(values['Magic'])}, not {ARM_MAGIC}")
        command = values["Command"]
        if command not in (0, 1):
            return error(ErrorKind.BAD_VALUE, f"Command {int(command)} is neither 0 nor 1")
        return ArmCommand(arm=command == 1)

    def _decode_setpoint(
        self, thruster: int, values: dict[str, float], error: _ErrorFn
    ) -> SetpointCommand | CanRejected:
        mode = int(values["Mode"])
        if mode not in (SetpointMode.THRUST, SetpointMode.SPEED_LEVEL):
            return error(ErrorKind.BAD_VALUE, f"Mode {mode} is undefined")
        thrust = round(float(values["Thrust"]), 2)
        level = int(values["SpeedLevel"])
        out: list[str] = []
        lo, hi = self.thrust_limits_n
        if not lo <= thrust <= hi:
            out.append("thrust_n")
        if not self.speed_level_limits[0] <= level <= self.speed_level_limits[1]:
            out.append("speed_level")
        return SetpointCommand(
            thruster=thruster,
            mode=SetpointMode(mode),
            thrust_n=thrust,
            speed_level=level,
            counter=int(values["Counter"]),
            out_of_range=tuple(out),
        )

    # -- controller send side ------------------------------------------------------------

    def encode_status(self, status: ThrusterStatus) -> can.Message:
        """``THRUSTER_<n>_STATUS``; values outside the DBC's ranges are clipped to them."""
        message = self._numbered_message(self._statuses, status.thruster)
        values: dict[str, float] = {
            "Rpm": status.rpm,
            "Current": status.current_a,
            "Voltage": status.voltage_v,
            "Temperature": status.temperature_c,
            "Counter": status.counter % COUNTER_MODULO,
        }
        faults = int(status.faults)  # plain ints: Flag's & costs microseconds a signal
        for name, bit in _FAULT_BITS:
            values[name] = 1 if faults & bit else 0
        return self._frame(message, values)

    def encode_controller_status(self, status: ControllerStatus) -> can.Message:
        """``CONTROLLER_STATUS``; the counters saturate at their field's maximum."""
        values: dict[str, float] = {
            "Armed": int(status.armed),
            "WatchdogTripped": int(status.watchdog_tripped),
            "Counter": status.counter % COUNTER_MODULO,
            "UnknownIdCount": status.unknown_id_count,
            "MalformedCount": status.malformed_count,
            "ClampedCount": status.clamped_count,
            "WatchdogTripCount": status.watchdog_trip_count,
        }
        return self._frame(self._controller, values)

    def _numbered_message(self, messages: dict[int, Message], thruster: int) -> Message:
        message = messages.get(thruster)
        if message is None:
            raise ValueError(f"thruster {thruster} is not 1-{self.thruster_count}")
        return message

    @staticmethod
    def _message(message: Message, data: bytes) -> can.Message:
        return can.Message(
            arbitration_id=message.frame_id,
            is_extended_id=message.is_extended_frame,
            data=data,
            timestamp=0.0,
        )

    def _frame(self, message: Message, values: dict[str, float]) -> can.Message:
        limits = self._signal_limits.get(message.name)
        if limits is None:  # the first frame of this message: its signals checked in full
            limits = {name: _limits(message.get_signal_by_name(name)) for name in values}
            clipped = {name: _clip(value, limits[name]) for name, value in values.items()}
            data = message.encode(clipped, scaling=True, strict=True)
            self._signal_limits[message.name] = limits
            return self._message(message, data)
        # the same signals every time, clipped to the ranges strict encoding checks: only
        # the (costly, per-signal) check is skipped, never a value it would refuse. _clip
        # written out (a report round clips 60 values on the tick its frames leave)
        clipped = {}
        for name, value in values.items():
            lo, hi = limits[name]
            x = lo if lo > value else value  # max(value, lo)
            clipped[name] = hi if hi < x else x  # min(x, hi)
        return self._message(message, message.encode(clipped, scaling=True, strict=False))

    # -- the other side (tests, tools, replay) --------------------------------------------

    def encode_setpoint(self, command: SetpointCommand) -> can.Message:
        """``THRUSTER_<n>_SETPOINT`` as PC104 sends it. Values outside the DBC range but
        representable in the signal's bits are sent as given (to exercise clamping);
        unrepresentable ones raise ValueError."""
        message = self._numbered_message(self._setpoints, command.thruster)
        values: dict[str, float] = {
            "Mode": int(command.mode),
            "Counter": command.counter % COUNTER_MODULO,
            "Thrust": command.thrust_n,
            "SpeedLevel": command.speed_level,
        }
        for name in ("Thrust", "SpeedLevel"):
            lo, hi = _raw_limits(message.get_signal_by_name(name))
            if not lo <= values[name] <= hi:
                raise ValueError(f"{name} {values[name]} cannot be represented")
        return self._message(message, message.encode(values, scaling=True, strict=False))

    def encode_arm(self, arm: bool) -> can.Message:
        """``THRUSTER_ARM`` with the magic value."""
        data = self._arm.encode({"Command": int(arm), "Magic": ARM_MAGIC}, strict=True)
        return self._message(self._arm, data)

    def decode_status(self, msg: can.Message) -> ThrusterStatus | ControllerStatus | CanRejected:
        """A status frame (as PC104 reads it) → the typed status, or why it is not one."""
        found = self._lookup(msg, self._reports, "a THRUSTER_CTRL status")
        if isinstance(found, CanRejected):
            return found
        entry, raw = found
        v = _numbers(raw)
        if entry.thruster == 0:
            return ControllerStatus(
                armed=bool(v["Armed"]),
                watchdog_tripped=bool(v["WatchdogTripped"]),
                unknown_id_count=int(v["UnknownIdCount"]),
                malformed_count=int(v["MalformedCount"]),
                clamped_count=int(v["ClampedCount"]),
                watchdog_trip_count=int(v["WatchdogTripCount"]),
                counter=int(v["Counter"]),
            )
        faults = ThrusterFault.NONE
        for name, flag in _FAULT_SIGNALS.items():
            if v[name]:
                faults |= flag
        return ThrusterStatus(
            thruster=entry.thruster,
            rpm=float(v["Rpm"]),
            current_a=round(float(v["Current"]), 2),
            voltage_v=round(float(v["Voltage"]), 2),
            temperature_c=float(v["Temperature"]),
            faults=faults,
            counter=int(v["Counter"]),
        )
