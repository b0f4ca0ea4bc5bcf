"""``hilbridge replay LOG --mode playback``: a recorded run's device output, onto virtual devices.

Every byte a serial device sent, every CAN frame the controller sent and every MAVLink packet
goes out again on the same kind of device (a pty at ``<run dir>/<device>``, the slcan adapter
on ``<run dir>/can0`` or the recorded CAN spec, UDP to the recorded MAVLink address) at its
recorded model time, scaled by ``speed``, against one anchored start time, so periods never
drift over a long log. The bytes are the recorded bytes. Serial output is paced at the device's
baud rate (scaled with the speed). Nothing is answered — a recording cannot answer a new
question — but whatever the onboard software sends is logged to a new MCAP.

Playback starts when a client has opened every pty device (serial ports and the slcan adapter;
a UDP destination cannot be asked whether anyone listens), so that no client misses the start
of the log — or, with ``start_delay_s``, that long after the devices are up, whoever is there.
"""

from __future__ import annotations

import ipaddress
import json
import socket
import sys
import time
from abc import abstractmethod
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can

from hilbridge import __version__
from hilbridge.devices.base import Device, DeviceContext, Sink
from hilbridge.devices.endpoints import (
    ArduPilotJsonEndpoint,
    CameraEndpoint,
    CanEndpoint,
    Endpoint,
    Endpoints,
    MavlinkLinkEndpoint,
    ModemEndpoint,
    Px4HilEndpoint,
    SerialEndpoint,
)
from hilbridge.errors import ReplayError
from hilbridge.log.bus_schemas import (
    CAN_FRAME_SCHEMA_NAME,
    MAVLINK_SCHEMA_NAME,
    SERIAL_BYTES_SCHEMA_NAME,
)
from hilbridge.log.reader import open_log
from hilbridge.log.schemas import LogLevel
from hilbridge.log.topics import (
    CAN_RX_TOPIC,
    CAN_TX_TOPIC,
    MAVLINK_RX_TOPIC,
    MAVLINK_TX_TOPIC,
    serial_topic,
)
from hilbridge.model.truth import Truth
from hilbridge.protocols.errors import Rejected
from hilbridge.runtime.clock import RealtimeClock, resolve_wait
from hilbridge.runtime.emulator import write_endpoints
from hilbridge.runtime.scheduler import Scheduler
from hilbridge.transports.can import CanTransport, open_can
from hilbridge.transports.poller import Poller
from hilbridge.transports.pty import PtyPort
from hilbridge.transports.udp import UdpPort
from hilbridge.units import NS_PER_S


class ScaledClock:
    """Model time runs ``speed`` times faster than the monotonic clock, from one anchor."""

    realtime = False  # model time is not the wall's (unless speed is 1: not worth a case)

    def __init__(self, speed: float) -> None:
        if speed <= 0:
            raise ValueError(f"speed must be > 0, got {speed}")
        self.speed = speed
        self._rt = RealtimeClock(wait=resolve_wait())  # $HILBRIDGE_WAIT, as hilbridge run

    def restart(self) -> None:
        self._rt.restart()

    def now_ns(self) -> int:
        return round(self._rt.now_ns() * self.speed)

    def wait_until(self, deadline_ns: int) -> int:
        return round(self._rt.wait_until(round(deadline_ns / self.speed)) * self.speed)

    def wall_ns(self) -> int:
        return self._rt.wall_ns()


@dataclass(order=True)
class _Out:
    t_ns: int
    order: int
    device: str
    payload: Any


def _no_truth() -> Truth:
    """Playback replays bytes: it has no plant, and none of its devices asks for a truth."""
    raise ReplayError("playback has no model truth")


class _PlaybackDevice(Device):
    """A device that says again what a recorded one said (and logs what it is told)."""

    @abstractmethod
    def play(self, payload: Any, t_ns: int) -> None:
        """Send one recorded output at model time ``t_ns``."""

    def has_client(self) -> bool:
        """Whether someone has the device open (a UDP destination cannot be asked: True)."""
        return True


class _SerialOut(_PlaybackDevice):
    def __init__(self, name: str, ctx: DeviceContext, port: PtyPort, fmt: str) -> None:
        super().__init__(name, ctx)
        self.port, self.format = self.own(port), fmt
        self._rx = ctx.recorder.channel(serial_topic(name, "rx"), SERIAL_BYTES_SCHEMA_NAME)
        self._tx = ctx.recorder.channel(serial_topic(name, "tx"), SERIAL_BYTES_SCHEMA_NAME)

    def play(self, data: bytes, t_ns: int) -> None:
        self.log_bytes(self._tx, t_ns, data, self.port.write(data, t_ns))

    def receive(self, t_ns: int) -> Iterable[Any]:
        data = self.port.read(t_ns)
        if data:
            self.log_bytes(self._rx, t_ns, data)
        return ()

    def has_client(self) -> bool:
        self.port.read_probe()
        return self.port.connected

    def endpoint(self) -> SerialEndpoint:
        return SerialEndpoint(self.port.path, self.port.baud, self.format)


class _CanOut(_PlaybackDevice):
    def __init__(self, name: str, ctx: DeviceContext, transport: CanTransport, dbc: str) -> None:
        super().__init__(name, ctx)
        self.transport, self.dbc = self.own(transport), dbc
        self._rx = ctx.recorder.channel(CAN_RX_TOPIC, CAN_FRAME_SCHEMA_NAME)
        self._tx = ctx.recorder.channel(CAN_TX_TOPIC, CAN_FRAME_SCHEMA_NAME)

    @staticmethod
    def record(msg: can.Message, t_ns: int) -> dict[str, Any]:
        return {
            "t": t_ns / NS_PER_S,
            "id": msg.arbitration_id,
            "extended": msg.is_extended_id,
            "remote": msg.is_remote_frame,
            "dlc": msg.dlc,
            "data": bytes(msg.data).hex(),
        }

    def play(self, msg: can.Message, t_ns: int) -> None:
        if self.transport.send(msg, t_ns):
            self.ctx.recorder.write(self._tx, t_ns, self.record(msg, t_ns), self.ctx.wall_ns())
        else:
            self.count("frames_not_sent")

    def receive(self, t_ns: int) -> Iterable[Any]:
        for msg in self.transport.poll(t_ns):
            self.ctx.recorder.write(self._rx, t_ns, self.record(msg, t_ns), self.ctx.wall_ns())
        errors = list(self.transport.errors)
        self.transport.errors.clear()
        return errors

    def rejected(self, item: Rejected, t_ns: int) -> None:
        self.bad_input(t_ns, f"slcan {item.kind}", item.detail)

    def has_client(self) -> bool:
        return self.transport.has_client()

    def endpoint(self) -> CanEndpoint:
        ep = self.transport.endpoint()
        return CanEndpoint(ep["interface"], ep["channel"], ep["bitrate"], self.dbc)


class _MavlinkOut(_PlaybackDevice):
    """Raw recorded packets to the recorded UDP address (``udpout:host:port``)."""

    def __init__(self, name: str, ctx: DeviceContext, url: str) -> None:
        super().__init__(name, ctx)
        kind, _, rest = url.partition(":")
        if kind != "udpout":
            raise ReplayError(f"MAVLink playback sends to udpout: addresses; the log's is {url}")
        host, _, port = rest.rpartition(":")
        ip = socket.gethostbyname(host)
        local = "127.0.0.1" if ipaddress.ip_address(ip).is_loopback else "0.0.0.0"
        self.udp = self.own(UdpPort(local, 0, (ip, int(port)), poller=ctx.poller, max_reads=64))
        self.url = url
        self._rx = ctx.recorder.channel(MAVLINK_RX_TOPIC, MAVLINK_SCHEMA_NAME)
        self._tx = ctx.recorder.channel(MAVLINK_TX_TOPIC, MAVLINK_SCHEMA_NAME)

    def play(self, packet: tuple[bytes, dict[str, Any]], t_ns: int) -> None:
        raw, rec = packet
        if not self.udp.send(raw):
            self.count("send_errors")
            return
        self.ctx.recorder.write(self._tx, t_ns, {**rec, "t": t_ns / NS_PER_S}, self.ctx.wall_ns())

    def receive(self, t_ns: int) -> Iterable[Any]:
        for data, _sender in self.udp.read():
            self.ctx.recorder.write(
                self._rx,
                t_ns,
                {"t": t_ns / NS_PER_S, "msgid": -1, "name": "RAW", "data": data.hex()},
                self.ctx.wall_ns(),
            )
        return ()

    def endpoint(self) -> MavlinkLinkEndpoint:
        return MavlinkLinkEndpoint("udpin:" + self.url.partition(":")[2], transport=self.url)


def _schedule(log_path: Path, names: set[str], serial: set[str]) -> list[_Out]:
    """Everything the devices sent, in time order."""
    log = open_log(log_path)
    topics = [f"/bus/serial/{n}/tx" for n in sorted(serial)]
    if "thrusters" in names:
        topics.append(CAN_TX_TOPIC)
    if "mavlink" in names:
        topics.append(MAVLINK_TX_TOPIC)
    out: list[_Out] = []
    for i, m in enumerate(log.iter_messages(topics)):
        d = m.data
        if m.topic == CAN_TX_TOPIC:
            payload: Any = can.Message(
                arbitration_id=d["id"],
                is_extended_id=d["extended"],
                is_remote_frame=d["remote"],
                dlc=d["dlc"],
                data=bytes.fromhex(d["data"]),
            )
            out.append(_Out(m.log_time_ns, i, "thrusters", payload))
        elif m.topic == MAVLINK_TX_TOPIC:
            rec = {k: d[k] for k in ("msgid", "name", "data") if k in d}
            out.append(_Out(m.log_time_ns, i, "mavlink", (bytes.fromhex(d["data"]), rec)))
        elif "wire_start_ns" in d:  # bytes without wire times never reached the line (lost)
            out.append(_Out(m.log_time_ns, i, m.topic.split("/")[3], bytes.fromhex(d["data"])))

    out.sort()
    return out


def _recorded(log_path: Path, devices: list[str] | None) -> tuple[dict[str, Endpoint], set[str]]:
    """The log's recorded endpoints, and the names of the devices to play."""
    meta = open_log(log_path).metadata()
    if "endpoints" not in meta:
        raise ReplayError(f"{log_path}: not a `hilbridge run` log (no endpoints metadata)")
    recorded = Endpoints.from_json(json.loads(meta["endpoints"]["json"])).devices
    names = set(recorded) if not devices else set(devices)
    unknown = names - set(recorded)
    if unknown:
        raise ReplayError(
            f"{log_path}: no device {sorted(unknown)} in the log "
            f"(devices: {', '.join(sorted(recorded))})"
        )
    return recorded, names


def not_replayed(name: str, ep: Endpoint) -> str:
    """Why playback leaves the recorded device ``name`` out (it re-emits what the vehicle's
    own devices sent: serial bytes, CAN frames, MAVLink packets)."""
    if isinstance(ep, ModemEndpoint):
        return (
            f"a modem relays what its two ends send each other ({ep.modem} link; the log has "
            f"it on /modem/{name}/packets) and a recording is neither end"
        )
    if isinstance(ep, CameraEndpoint):
        return (
            "the log holds the camera's images at its log rate (/sensors/stereo/*), "
            "not the stream it served"
        )
    if isinstance(ep, ArduPilotJsonEndpoint | Px4HilEndpoint):
        return "a lockstep autopilot link answers the autopilot's frames; a recording cannot"
    return f"playback re-emits serial, CAN and MAVLink output, not {ep.kind} endpoints"


def _tell_stderr(name: str, why: str) -> None:
    print(f"hilbridge replay: not replaying {name}: {why}", file=sys.stderr, flush=True)


def link_names(log_path: Path | str, devices: list[str] | None = None) -> set[str]:
    """The names playback makes in its run directory (to claim it before anything opens)."""
    recorded, names = _recorded(Path(log_path), devices)
    out = set()
    for name in names:
        ep = recorded[name]
        if isinstance(ep, SerialEndpoint):
            out.add(name)
        elif isinstance(ep, CanEndpoint) and ep.interface == "slcan":
            out.add("can0")
    return out


def wait_for_clients(
    devs: dict[str, _PlaybackDevice],
    *,
    start_delay_s: float | None,
    should_stop: Callable[[], bool] | None,
    poller: Poller,
    on_waiting: Callable[[list[str]], None] | None = None,
    poll_s: float = 0.001,
) -> None:
    """Hold the start until a client has every pty device open, or for ``start_delay_s``.

    Meanwhile the devices are polled at model time 0 (an slcan client's set-up commands are
    logged, a serial client's bytes too), so nothing a client does before the start is lost.
    """
    deadline = None if start_delay_s is None else time.monotonic() + start_delay_s
    told = False
    while should_stop is None or not should_stop():
        if deadline is not None:
            if time.monotonic() >= deadline:
                return
        else:
            missing = [n for n, d in sorted(devs.items()) if not d.has_client()]
            if not missing:
                return
            if not told and on_waiting is not None:
                on_waiting(missing)
                told = True
        poller.poll()
        for d in devs.values():
            d.poll(0)
            d.service(0)
        time.sleep(poll_s)


def playback(
    log_path: Path | str,
    recorder: Sink,
    *,
    speed: float = 1.0,
    run_dir: Path,
    devices: list[str] | None = None,
    endpoints_path: Path | None = None,
    clock: Any = None,
    on_ready: Any = None,
    should_stop: Any = None,
    start_delay_s: float | None = None,
    on_waiting: Callable[[list[str]], None] | None = None,
    progress: Callable[[float], None] | None = None,
    on_skipped: Callable[[str, str], None] = _tell_stderr,
) -> int:
    """Play ``log_path`` back; returns how many recorded outputs were sent. ``should_stop()``
    is asked every tick (a signal handler's flag). It starts when every pty device has a
    client, or ``start_delay_s`` after the devices are up (:func:`wait_for_clients`);
    ``on_waiting`` hears which devices it waits for; ``progress`` how much of the log has been
    played (a fraction, about once a second of wall time). Each recorded device it does not
    replay is told to ``on_skipped(name, why)`` (one line on stderr by default) and logged to
    ``/events``."""
    log_path = Path(log_path)
    recorded, names = _recorded(log_path, devices)
    clock = clock or ScaledClock(speed)
    poller = Poller()
    ctx = DeviceContext(
        recorder=recorder,
        wall_ns=clock.wall_ns,
        truth=_no_truth,
        thrust_command=lambda: (),
        run_dir=run_dir,
        poller=poller,
    )
    devs: dict[str, _PlaybackDevice] = {}
    run_dir.mkdir(mode=0o700, parents=True, exist_ok=True)  # claimed by the caller (run_dir.py)
    try:
        for name in sorted(names):
            ep = recorded[name]
            if isinstance(ep, SerialEndpoint):
                port = PtyPort(run_dir / name, ep.baud, poller=poller)
                devs[name] = _SerialOut(name, ctx, port, ep.format)
            elif isinstance(ep, CanEndpoint):
                spec = "slcan-pty" if ep.interface == "slcan" else f"{ep.interface}:{ep.channel}"
                transport = open_can(spec, run_dir, ep.bitrate, poller=poller)
                devs[name] = _CanOut(name, ctx, transport, ep.dbc)
            elif isinstance(ep, MavlinkLinkEndpoint):
                devs[name] = _MavlinkOut(name, ctx, ep.transport)
        for name in sorted(names - set(devs)):
            why = not_replayed(name, recorded[name])
            on_skipped(name, why)
            recorder.event(
                0,
                LogLevel.INFO,
                f"replay: not replaying {name}: {why}",
                publish_time_ns=clock.wall_ns(),
            )
        serial = {n for n, d in devs.items() if isinstance(d, _SerialOut)}
        queue = _schedule(log_path, set(devs), serial)
        endpoints = Endpoints(
            {n: d.endpoint() for n, d in devs.items()},
            run={"replay_of": str(log_path.resolve()), "speed": speed},
        ).to_json()
        if endpoints_path is not None:
            write_endpoints(endpoints_path, endpoints)
        recorder.add_metadata("endpoints", {"json": json.dumps(endpoints)})
        if on_ready is not None:
            on_ready(endpoints)
        wait_for_clients(
            devs,
            start_delay_s=start_delay_s,
            should_stop=should_stop,
            poller=poller,
            on_waiting=on_waiting,
        )
        end = queue[-1].t_ns if queue else 0
        state = {"i": 0, "ticks": 0}
        dev_list = list(devs.values())

        def tick(t_ns: int) -> None:
            if should_stop is not None and should_stop():
                scheduler.stop()
            poller.poll()
            for d in dev_list:
                d.poll(t_ns)
            i = state["i"]
            while i < len(queue) and queue[i].t_ns <= t_ns:
                item = queue[i]
                devs[item.device].play(item.payload, item.t_ns)
                i += 1
            state["i"] = i
            for d in dev_list:
                d.service(t_ns)
            recorder.pump()
            state["ticks"] += 1
            if progress is not None and state["ticks"] % 1000 == 0:  # ticks of 1 ms wall time
                progress(min(1.0, t_ns / (end + NS_PER_S)))

        # ticks of 1 ms wall time: `speed` ms of model time each
        scheduler = Scheduler(clock, max(1, round(1_000_000 * speed)), tick)

        recorder.event(
            0,
            LogLevel.INFO,
            f"replay: playback of {log_path.name} at {speed}x",
            publish_time_ns=clock.wall_ns(),
        )
        scheduler.run(end + NS_PER_S)  # one second more: the last bytes leave the line
        return state["i"]
    finally:
        for d in devs.values():
            d.close()
        if endpoints_path is not None:
            endpoints_path.unlink(missing_ok=True)


def replay_metadata(log_path: Path | str, speed: float) -> dict[str, dict[str, str]]:
    return {
        "run": {
            "command": "replay --mode playback",
            "hilbridge_version": __version__,
            "source_log": str(Path(log_path).resolve()),
            "speed": repr(speed),
        }
    }
