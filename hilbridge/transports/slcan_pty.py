"""hilbridge as an slcan (Lawicel CAN232/CANUSB) adapter on a pseudo-terminal.

The onboard side opens ``<run dir>/can0`` exactly as it would open a USB-serial CAN adapter:
``can.Bus(interface="slcan", channel=<path>, bitrate=500000)`` in python-can, or
``slcand -o -s6 <path> slcan0`` on Linux for a SocketCAN netdev. The adapter answers the
client's commands (``\\r`` OK, ``\\a`` error; ``t``/``T`` acknowledged with ``z\\r``/``Z\\r``
as the CANUSB does), passes the frames it is given to send onto the bus once the channel is
open (``O``), and forwards the bus's frames to the client (with a millisecond time stamp after
``Z1``). Bytes leave at the speed of a USB-serial link, not a 115 200 baud UART
(``USB_SERIAL_BAUD``).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import can

from hilbridge.protocols.errors import ErrorKind, Rejected
from hilbridge.protocols.slcan import (
    ERROR,
    OK,
    TX_ACK_EXTENDED,
    TX_ACK_STANDARD,
    CloseChannel,
    EmptyCommand,
    GetSerialNumber,
    GetStatusFlags,
    GetVersion,
    OpenChannel,
    SetBitrate,
    SetBitTiming,
    SetTimestamps,
    SlcanParser,
    SlcanStatus,
    Transmit,
    encode_frame,
    encode_serial_number,
    encode_status_flags,
    encode_version,
)
from hilbridge.transports.pty import PtyPort

#: an FTDI-class USB-serial link: fast enough that the CAN bus, not the serial line, limits
USB_SERIAL_BAUD = 3_000_000
#: what ``V`` and ``N`` answer
HARDWARE_VERSION, SOFTWARE_VERSION = 10, 10  # "V1010": hardware 1.0, software 1.0
SERIAL_NUMBER = "HB01"

RawHook = Callable[[str, bytes, int], None]


class SlcanPtyTransport:
    """A CAN transport whose other end is an slcan client on a pty."""

    def __init__(
        self, link: Path, bitrate: int, *, poller: Any = None, group: int | None = None
    ) -> None:
        self.spec = "slcan-pty"
        self.bitrate = bitrate
        self.port = PtyPort(link, USB_SERIAL_BAUD, poller=poller, group=group)
        #: whether :meth:`poll` would read nothing and change nothing now: the tick's poll saw
        #: no event on the pty and a client is there. The pty's own
        #: :meth:`~hilbridge.transports.pty.PtyPort.idle_input`, bound once: the thruster
        #: controller asks it at every tick, through no frame of this transport's
        self.idle_input: Callable[[], bool] = self.port.idle_input
        self.parser = SlcanParser()
        #: the client's channel (``O`` opens it, ``C`` closes it): frames pass only while open
        self.open = False
        self.listen_only = False
        self.timestamps = False
        self.client_bitrate: float | None = None
        self.errors: list[Rejected] = []
        self.notes: list[str] = []
        self.frames_in = 0
        self.frames_out = 0
        self.dropped_closed = 0
        #: called with ("rx" | "tx", bytes, t_ns) for every byte on the serial side
        self.on_raw: RawHook | None = None
        self.on_fault: Any = None  # the adapter injects no faults (TimedCanTransport does)
        self.closed = False

    @property
    def is_open(self) -> bool:
        return self.open

    def has_client(self) -> bool:
        self.port.read_probe()
        return self.port.connected

    def poll(self, t_ns: int, max_frames: int = 256) -> list[can.Message]:
        data = self.port.read(t_ns)
        if not data:
            return []
        if self.on_raw is not None:
            self.on_raw("rx", data, t_ns)
        frames: list[can.Message] = []
        for item in self.parser.feed(data):
            if isinstance(item, Rejected):
                self.errors.append(item)
                self._reply(ERROR, t_ns)
                continue
            reply = self._handle(item, frames, t_ns)
            self._reply(reply, t_ns)
        self.frames_in += len(frames)
        return frames

    def _handle(self, cmd: Any, frames: list[can.Message], t_ns: int) -> bytes:
        if isinstance(cmd, Transmit):
            if not self.open or self.listen_only:
                self.errors.append(
                    Rejected(ErrorKind.BAD_VALUE, "frame sent while the channel is closed", b"")
                )
                return ERROR
            frames.append(cmd.message)
            return TX_ACK_EXTENDED if cmd.message.is_extended_id else TX_ACK_STANDARD
        if isinstance(cmd, EmptyCommand):
            return OK
        if isinstance(cmd, SetBitrate | SetBitTiming):
            if self.open:
                return ERROR  # Lawicel: the bit rate is set with the channel closed
            self.client_bitrate = cmd.bitrate
            if abs(cmd.bitrate - self.bitrate) > 0.01 * self.bitrate:
                self.notes.append(
                    f"client set {cmd.bitrate:.0f} bit/s; the bus runs at {self.bitrate} bit/s"
                )
            return OK
        if isinstance(cmd, OpenChannel):
            if self.open:
                return ERROR
            self.open, self.listen_only = True, cmd.listen_only
            return OK
        if isinstance(cmd, CloseChannel):
            if not self.open:
                return ERROR
            self.open = False
            return OK
        if isinstance(cmd, GetVersion):
            return encode_version(HARDWARE_VERSION, SOFTWARE_VERSION)
        if isinstance(cmd, GetSerialNumber):
            return encode_serial_number(SERIAL_NUMBER)
        if isinstance(cmd, GetStatusFlags):
            flags = SlcanStatus(0)
            if self.port.dropped_overflow:
                flags |= SlcanStatus.DATA_OVERRUN
            return encode_status_flags(flags)
        if isinstance(cmd, SetTimestamps):
            if self.open:
                return ERROR
            self.timestamps = cmd.enabled
            return OK
        return ERROR  # pragma: no cover - every command type is handled above

    def _reply(self, data: bytes, t_ns: int) -> None:
        self.port.write(data, t_ns)
        if self.on_raw is not None:
            self.on_raw("tx", data, t_ns)

    def send(self, msg: can.Message, t_ns: int) -> bool:
        """Deliver a bus frame to the client (only while its channel is open)."""
        if not self.open:
            self.dropped_closed += 1
            return False
        stamp = (t_ns // 1_000_000) if self.timestamps else None
        self._reply(encode_frame(msg, stamp), t_ns)
        self.frames_out += 1
        return True

    def service(self, t_ns: int) -> None:
        port = self.port
        if port.tx_queue or port.reply_queue:  # most ticks, nothing queued
            port.service(t_ns)

    def endpoint(self) -> dict[str, Any]:
        return {
            "kind": "can",
            "interface": "slcan",
            "channel": self.port.path,
            "bitrate": self.bitrate,
        }

    def counters(self) -> dict[str, int]:
        return {
            "frames_in": self.frames_in,
            "frames_out": self.frames_out,
            "dropped_channel_closed": self.dropped_closed,
            **self.port.counters(),
        }

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self.port.close()
