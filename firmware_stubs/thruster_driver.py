"""Onboard driver of the thruster controller on CAN (docs/protocols.md §2; the DBC
profiles/can/thrusters.dbc).

Frames are encoded and decoded with cantools from the DBC, by message name; the bus is any
python-can interface (``slcan`` on the emulator's pty, ``socketcan`` on vcan0/slcan0,
``virtual`` in one process). What §2 asks of the PC104 side:

* ``THRUSTER_ARM`` with ``Magic`` = 0xA55A and ``Command`` 1 arms, 0 disarms (the controller
  starts disarmed);
* ``THRUSTER_<n>_SETPOINT``: ``Mode`` 0 = thrust (``Thrust`` in N, ±50, 0.01 N) or 1 = speed
  level (``SpeedLevel`` −3…+3, Table VI); ``Counter`` increments modulo 16 per message — here
  one rolling counter per thruster's message;
* the watchdog zeroes the thrusters after 0.5 s (a profile value) without setpoints, so a
  background thread re-sends the current setpoints at 20 Hz (≥ 10 Hz leaves a margin of 5
  periods) until :meth:`ThrusterDriver.stop`;
* ``CONTROLLER_STATUS`` (0x280) and ``THRUSTER_<n>_STATUS`` (0x280 + n) come back, decoded to
  dicts of signal values (a receive thread keeps the latest of each).

Library use::

    channel = "/run/user/1000/hilbridge/can0"  # endpoints.json: devices.thrusters.channel
    with ThrusterDriver.open("slcan", channel, 500000, "thrusters.dbc") as drv:
        drv.arm()
        drv.set_surge(18.86)   # HT1 + HT2, 9.43 N each
        drv.start()            # feed the watchdog at 20 Hz
        ...

CLI: ``python -m firmware_stubs.thruster_driver --endpoints endpoints.json --thrust 1=4.7
--thrust 2=4.7 --duration 3`` arms, holds the setpoints for the duration, prints the status
frames it received, sets zero and disarms.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import can
import cantools

__all__ = ["ARM_MAGIC", "FEED_HZ", "CanEndpoint", "ThrusterDriver", "load_can_endpoint"]

#: §2: THRUSTER_ARM acts only with this magic
ARM_MAGIC = 0xA55A
#: setpoint rate; §2's watchdog is 0.5 s in the shipped profile, so ≥ 10 Hz is required
FEED_HZ = 20.0
#: the thrusters the paper's surge experiment drives: HT1 and HT2 (vehicle profile order)
SURGE_THRUSTERS = (1, 2)


@dataclass(frozen=True)
class CanEndpoint:
    """How to reach the controller: a python-can interface/channel, the bit rate and the DBC."""

    interface: str
    channel: str
    bitrate: int
    dbc: str


def load_can_endpoint(
    endpoints: str | Path | Mapping[str, Any], device: str = "thrusters"
) -> CanEndpoint:
    """The CAN entry ``device`` of an endpoints JSON (a file path or the parsed dict)."""
    if isinstance(endpoints, str | Path):
        try:
            data = json.loads(Path(endpoints).read_text())
        except OSError as exc:
            raise ValueError(f"cannot read endpoints file {endpoints}: {exc.strerror}") from None
        except json.JSONDecodeError as exc:
            raise ValueError(f"{endpoints}: not JSON ({exc})") from None
    else:
        data = endpoints
    devices = data.get("devices", data)
    entry = devices.get(device)
    if entry is None:
        raise ValueError(f"no device {device!r} in the endpoints (have: {', '.join(devices)})")
    if entry.get("kind") != "can":
        raise ValueError(f"device {device!r} is {entry.get('kind')!r}, not a CAN endpoint")
    try:
        return CanEndpoint(
            str(entry["interface"]), str(entry["channel"]), int(entry["bitrate"]), str(entry["dbc"])
        )
    except KeyError as exc:
        raise ValueError(f"endpoint {device!r} lacks {exc.args[0]!r}") from None


class ThrusterDriver:
    """Arm, command, watch: the PC104's thruster controller driver (protocols §2)."""

    def __init__(
        self, bus: can.BusABC, db: cantools.database.can.Database, *, feed_hz: float = FEED_HZ
    ) -> None:
        if not feed_hz > 0:
            raise ValueError(f"feed rate must be > 0 Hz, got {feed_hz}")
        self.bus = bus
        self.db = db
        self.feed_hz = feed_hz
        self._arm = db.get_message_by_name("THRUSTER_ARM")
        self._setpoint_msgs = {
            n: db.get_message_by_name(f"THRUSTER_{n}_SETPOINT")
            for n in range(1, 17)
            if f"THRUSTER_{n}_SETPOINT" in {m.name for m in db.messages}
        }
        self._lock = threading.Lock()  # guards the setpoints, counters and the bus's send side
        self._setpoints: dict[int, tuple[int, float]] = {}  # n -> (mode, value)
        self._counters = dict.fromkeys(self._setpoint_msgs, 0)
        self._status: dict[str, dict[str, Any]] = {}
        self._status_cond = threading.Condition()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        #: frames sent / received, frames received that the DBC does not know or cannot decode
        self.sent = 0
        self.received = 0
        self.undecodable = 0
        self.send_errors = 0

    @classmethod
    def open(
        cls, interface: str, channel: str, bitrate: int, dbc: str | Path, **bus_kwargs: Any
    ) -> ThrusterDriver:
        """Open a python-can bus and load the DBC. ``bus_kwargs`` go to :class:`can.Bus`."""
        db = cantools.database.load_file(str(dbc))
        if not isinstance(db, cantools.database.can.Database):
            raise ValueError(f"{dbc} is not a CAN database")
        if interface == "slcan":
            bus_kwargs.setdefault("sleep_after_open", 0)
        bus = can.Bus(interface=interface, channel=channel, bitrate=bitrate, **bus_kwargs)
        return cls(bus, db)

    @classmethod
    def from_endpoint(cls, ep: CanEndpoint, **bus_kwargs: Any) -> ThrusterDriver:
        return cls.open(ep.interface, ep.channel, ep.bitrate, ep.dbc, **bus_kwargs)

    # -- sending -----------------------------------------------------------------------------

    def _send(self, msg: Any, signals: Mapping[str, float]) -> None:
        frame = can.Message(
            arbitration_id=msg.frame_id, data=msg.encode(dict(signals)), is_extended_id=False
        )
        try:
            self.bus.send(frame, timeout=0.1)
            self.sent += 1
        except can.CanError:
            # a write timeout may come after the whole frame went out: pyserial's write checks
            # its deadline after os.write, so a thread descheduled past it (a loaded machine)
            # is told "Write timeout" for bytes the pty took. Such a frame is counted here,
            # not in ``sent``: the emulator may have received it.
            self.send_errors += 1
            raise

    def arm(self) -> None:
        """THRUSTER_ARM, Command 1 (ARM), Magic 0xA55A."""
        with self._lock:
            self._send(self._arm, {"Command": 1, "Magic": ARM_MAGIC})

    def disarm(self) -> None:
        """THRUSTER_ARM, Command 0 (DISARM): the controller drives every thruster to zero."""
        with self._lock:
            self._send(self._arm, {"Command": 0, "Magic": ARM_MAGIC})

    def set_thrust(self, thrust_n: Mapping[int, float]) -> dict[int, float]:
        """Set mode-0 thrust setpoints (N) of the given thrusters; sent now and then at 20 Hz.
        Returns when each thruster's frame went to the bus (:meth:`_send_setpoints_locked`)."""
        return self._set({n: (0, float(v)) for n, v in thrust_n.items()})

    def set_speed_level(self, levels: Mapping[int, int]) -> dict[int, float]:
        """Set mode-1 speed-level setpoints (Table VI: −3…+3); returns as :meth:`set_thrust`."""
        return self._set({n: (1, int(v)) for n, v in levels.items()})

    def set_surge(
        self, force_n: float, thrusters: Sequence[int] = SURGE_THRUSTERS
    ) -> dict[int, float]:
        """Share a total surge force equally between the horizontal thrusters (HT1, HT2);
        returns as :meth:`set_thrust`."""
        share = force_n / len(thrusters)
        return self.set_thrust(dict.fromkeys(thrusters, share))

    def _set(self, new: Mapping[int, tuple[int, float]]) -> dict[int, float]:
        for n in new:
            if n not in self._setpoint_msgs:
                raise ValueError(f"no THRUSTER_{n}_SETPOINT in the DBC")
        with self._lock:
            self._setpoints.update(new)
            return self._send_setpoints_locked(list(new))

    def send_setpoints(self) -> None:
        """Send every held setpoint once (what the feeder thread does each period)."""
        with self._lock:
            self._send_setpoints_locked(sorted(self._setpoints))

    def _send_setpoints_locked(self, which: Sequence[int]) -> dict[int, float]:
        """Send the setpoints of ``which``; returns, per thruster, ``time.monotonic()`` just
        before its frame was handed to the bus. That, not a clock read after the last frame,
        is when the controller could act on it: the frames of one call go out one by one, and
        on a loaded machine another thread holding the GIL can spread them over milliseconds."""
        sent: dict[int, float] = {}
        for n in which:
            mode, value = self._setpoints[n]
            signals = {
                "Mode": mode,
                "Counter": self._counters[n],
                "Thrust": value if mode == 0 else 0.0,
                "SpeedLevel": int(value) if mode == 1 else 0,
            }
            sent[n] = time.monotonic()
            self._send(self._setpoint_msgs[n], signals)
            self._counters[n] = (self._counters[n] + 1) % 16
        return sent

    @property
    def setpoints(self) -> dict[int, tuple[int, float]]:
        with self._lock:
            return dict(self._setpoints)

    # -- threads -----------------------------------------------------------------------------

    def start(self, *, receive: bool = True) -> None:
        """Start the watchdog feeder (and, with ``receive``, the status receiver)."""
        if self._threads:
            raise RuntimeError("driver already started")
        self._stop.clear()
        self._threads = [threading.Thread(target=self._feed, name="thruster-feed", daemon=True)]
        if receive:
            self._threads.append(
                threading.Thread(target=self._receive, name="thruster-status", daemon=True)
            )
        for t in self._threads:
            t.start()

    def stop(self, timeout_s: float = 2.0) -> None:
        """Stop the threads (the setpoints are no longer fed: the watchdog will zero them)."""
        self._stop.set()
        for t in self._threads:
            t.join(timeout_s)
        self._threads = []

    def _feed(self) -> None:
        period = 1.0 / self.feed_hz
        deadline = time.monotonic()
        while not self._stop.is_set():
            try:
                self.send_setpoints()
            except can.CanError as exc:
                print(f"thruster_driver: send failed: {exc}", file=sys.stderr)
            deadline += period
            now = time.monotonic()
            if deadline < now - period:  # fell behind (e.g. a stalled bus): do not burst
                deadline = now
            self._stop.wait(max(0.0, deadline - now))

    def _receive(self) -> None:
        while not self._stop.is_set():
            try:
                self.poll(timeout=0.05)
            except can.CanError as exc:
                print(f"thruster_driver: receive failed: {exc}", file=sys.stderr)
                self._stop.wait(0.05)

    # -- receiving ---------------------------------------------------------------------------

    def poll(self, timeout: float = 0.0) -> dict[str, Any] | None:
        """Receive one frame (up to ``timeout`` s); decoded status frames are kept.

        Returns ``{"name": …, **signals}`` for a frame the DBC knows, else ``None``.
        """
        frame = self.bus.recv(timeout=timeout)
        if frame is None or frame.is_error_frame or frame.is_remote_frame:
            return None
        self.received += 1
        try:
            msg = self.db.get_message_by_frame_id(frame.arbitration_id)
            decoded = msg.decode(bytes(frame.data), decode_choices=False)
        except (KeyError, ValueError, cantools.database.DecodeError):
            self.undecodable += 1
            return None
        if not isinstance(decoded, dict):  # a multiplexed container: not a status frame
            self.undecodable += 1
            return None
        status = {"name": msg.name, **decoded}
        with self._status_cond:
            self._status[msg.name] = status
            self._status_cond.notify_all()
        return status

    def status(self) -> dict[str, dict[str, Any]]:
        """The latest decoded frame of each message name (e.g. ``"CONTROLLER_STATUS"``)."""
        with self._status_cond:
            return {k: dict(v) for k, v in self._status.items()}

    def wait_status(self, name: str, key: str, value: float, timeout_s: float) -> bool:
        """Wait until the latest ``name`` frame has ``key == value`` (needs the receive thread)."""
        end = time.monotonic() + timeout_s
        with self._status_cond:
            while True:
                s = self._status.get(name)
                if s is not None and s.get(key) == value:
                    return True
                left = end - time.monotonic()
                if left <= 0:
                    return False
                self._status_cond.wait(left)

    def wait_armed(self, timeout_s: float = 2.0) -> bool:
        return self.wait_status("CONTROLLER_STATUS", "Armed", 1, timeout_s)

    # -- lifetime ----------------------------------------------------------------------------

    def close(self) -> None:
        self.stop()
        self.bus.shutdown()

    def __enter__(self) -> ThrusterDriver:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def _parse_thrust(text: str) -> tuple[int, float]:
    n, sep, value = text.partition("=")
    try:
        if not sep:
            raise ValueError
        return int(n), float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected N=THRUST_N (e.g. 1=4.7), got {text!r}"
        ) from None


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m firmware_stubs.thruster_driver",
        description="Arm the thruster controller, hold setpoints (fed at 20 Hz), print status.",
    )
    p.add_argument("--endpoints", type=Path, help="endpoints JSON written by `hilbridge run`")
    p.add_argument("--device", default="thrusters", help="CAN device in the endpoints JSON")
    p.add_argument("--interface", help="python-can interface (slcan, socketcan, virtual, …)")
    p.add_argument("--channel", help="python-can channel (pty path, vcan0, …)")
    p.add_argument("--bitrate", type=int, default=500000)
    p.add_argument("--dbc", type=Path, help="the thruster DBC (profiles/can/thrusters.dbc)")
    p.add_argument(
        "--thrust",
        type=_parse_thrust,
        action="append",
        default=[],
        metavar="N=NEWTONS",
        help="thrust setpoint of thruster N (repeatable)",
    )
    p.add_argument("--duration", type=float, default=2.0, help="seconds to hold (default 2)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.endpoints is not None:
            ep = load_can_endpoint(args.endpoints, args.device)
        elif args.interface and args.channel and args.dbc:
            ep = CanEndpoint(args.interface, args.channel, args.bitrate, str(args.dbc))
        else:
            build_parser().error("give --endpoints, or --interface, --channel and --dbc")
        if not 0 < args.duration <= 3600:
            raise ValueError(f"--duration must be in (0, 3600] s, got {args.duration}")
        driver = ThrusterDriver.from_endpoint(ep)
    except (ValueError, OSError, can.CanError) as exc:
        print(f"thruster_driver: {exc}", file=sys.stderr)
        return 2
    with driver:
        driver.arm()
        driver.set_thrust(dict(args.thrust) or {1: 0.0})
        driver.start()
        armed = driver.wait_armed(2.0)
        print(f"armed: {armed}")
        time.sleep(args.duration)
        driver.set_thrust(dict.fromkeys(driver.setpoints, 0.0))
        driver.disarm()
        for name, s in sorted(driver.status().items()):
            print(name, {k: v for k, v in s.items() if k != "name"})
        print(f"sent {driver.sent} frames, received {driver.received}")
    return 0 if armed else 1


if __name__ == "__main__":
    sys.exit(main())
