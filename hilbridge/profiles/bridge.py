"""The bridge profile (``profiles/bridges/*.toml``): which devices ``hilbridge run`` brings up,
on which transports, in which wire formats, at which rates."""

from __future__ import annotations

import ipaddress
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal

from hilbridge.profiles.defaults import DEFAULT_BRIDGE
from hilbridge.profiles.loader import build, read_profile
from hilbridge.transports.bus_model import FaultProfile


def default_run_dir() -> Path:
    """``$XDG_RUNTIME_DIR/hilbridge`` where that is set, else ``<tmp>/hilbridge-<uid>``
    (the rules for using it: :mod:`hilbridge.runtime.run_dir`)."""
    from hilbridge.runtime.run_dir import default_run_dir as default

    return default()


def _positive(obj: object, *names: str) -> list[tuple[str, str]]:
    return [(n, f"must be > 0, got {getattr(obj, n)}") for n in names if getattr(obj, n) <= 0]


@dataclass(frozen=True)
class BridgeInfo:
    name: str
    description: str = ""
    #: folder for ptys' symlinks and the endpoints file; "" = $XDG_RUNTIME_DIR/hilbridge,
    #: else <tmp>/hilbridge-<uid> (docs/security.md)
    run_dir: str = ""
    physics_rate_hz: float = 1000.0
    #: a group given read and write on every pty (and read on the run directory and the
    #: endpoints file), for onboard software that runs as another user; "" = owner only
    pty_group: str = ""

    def problems(self) -> list[tuple[str, str]]:
        return _positive(self, "physics_rate_hz")


@dataclass(frozen=True)
class CanBus:
    #: slcan-pty | socketcan:<ifname> | virtual:<channel>
    transport: str = "slcan-pty"
    bitrate: int = 500_000
    #: the CAN database: shipped name in profiles/can/ or a path
    dbc: str = "thrusters"
    #: latency, jitter and loss injected on the bus (both directions; seeded by the run)
    faults: FaultProfile = FaultProfile()

    def problems(self) -> list[tuple[str, str]]:
        return _positive(self, "bitrate")


@dataclass(frozen=True)
class ThrusterController:
    enabled: bool = True
    #: which bus the controller is on: the CAN bus, or a serial port of its own
    bus: Literal["can", "serial"] = "can"
    serial_baud: int = 115_200
    #: how often the controller reports each thruster's status
    status_rate_hz: float = 10.0
    #: when in each status period a round starts (s): off the sensors' ticks at whole 100 ms
    #: and MAVLink's streams (docs/protocols.md, "When each periodic job runs")
    status_offset_s: float = 0.010
    #: setpoints that stop arriving for longer than this drive the thrusters to zero
    watchdog_timeout_s: float = 0.5
    #: start armed (a real controller starts disarmed and must be armed by the onboard side)
    armed_at_start: bool = False

    def problems(self) -> list[tuple[str, str]]:
        out = _positive(self, "serial_baud", "status_rate_hz", "watchdog_timeout_s")
        off = self.status_offset_s
        if not (off >= 0 and (self.status_rate_hz <= 0 or off * self.status_rate_hz < 1)):
            out.append(("status_offset_s", f"must be >= 0 and below the status period, got {off}"))
        return out


@dataclass(frozen=True)
class SerialDevice:
    """One sensor on a serial port of its own (a pty at ``<run dir>/<name>``)."""

    enabled: bool = True
    baud: int = 9600
    #: wire format, where the device has more than one (compass: tcm2, tcm2-nmea, hmr3000)
    format: str = ""
    #: send every n-th reading of the sensor model
    decimation: int = 1
    #: latency, jitter and loss of the line's output (whole sentences; seeded by the run)
    faults: FaultProfile = FaultProfile()

    def problems(self) -> list[tuple[str, str]]:
        return _positive(self, "baud", "decimation")


@dataclass(frozen=True)
class Mavlink:
    enabled: bool = True
    #: pymavlink connection string: udpout:host:port, udpin:host:port, tcpin:host:port, a path
    url: str = "udpout:127.0.0.1:14550"
    system_id: int = 1
    component_id: int = 1
    #: message name → rate (Hz); a ground station can change them at run time
    rates_hz: dict[str, float] = field(default_factory=dict)
    #: message name → its phase in its period (s), over the defaults that put every stream on
    #: a tick of its own (hilbridge.devices.mavlink_schedule.DEFAULT_OFFSETS_S)
    offsets_s: dict[str, float] = field(default_factory=dict)
    #: send ground truth instead of what the sensors measure (a debugging aid)
    use_ground_truth: bool = False
    #: latency, jitter and loss of the telemetry link (per message; seeded by the run)
    faults: FaultProfile = FaultProfile()
    #: MAVLink 2 signing: a file of 64 hex digits (mode 0600); "" = unsigned. Relative paths
    #: are relative to the profile's folder
    signing_key_file: str = ""

    def problems(self) -> list[tuple[str, str]]:
        out = [
            (f"rates_hz.{k}", f"must be >= 0, got {v}") for k, v in self.rates_hz.items() if v < 0
        ]
        out += [
            (f"offsets_s.{k}", f"must be >= 0, got {v}") for k, v in self.offsets_s.items() if v < 0
        ]
        if not 1 <= self.system_id <= 255:
            out.append(("system_id", f"must be 1..255, got {self.system_id}"))
        return out


#: the port each autopilot link listens on by default (instance 0): ArduPilot SITL sends its
#: servo packets to 9002 (+ 10 per instance, SITL's -I), PX4 connects to 4560 (+ 1 per instance)
AUTOPILOT_PORTS: dict[str, tuple[int, int]] = {"ardupilot-json": (9002, 10), "px4-hil": (4560, 1)}
#: each link's frame rate by default (Hz): ArduPilot's SIM_RATE_HZ as the shipped parameters set
#: it; PX4's IMU rate in SITL (IMU_INTEG_RATE 250, px4-rc.simulator): a HIL_SENSOR every 4 ms
AUTOPILOT_FRAME_RATES: dict[str, int] = {"ardupilot-json": 1000, "px4-hil": 250}
#: ``wait = "spin"``: how long the link polls for a packet before it blocks (s); SITL answers
#: within this at any speed-up, so that a spinning link blocks only while SITL is stopped
AUTOPILOT_SPIN_S = 0.002


@dataclass(frozen=True)
class Autopilot:
    """An autopilot flies the vehicle: hilbridge is the physics and the sensors of its
    simulator link, in lockstep (docs/protocols.md, "Autopilot links"). While a link is on,
    the loop runs a tick per autopilot frame, not on the clock."""

    #: "" (none), "ardupilot-json" (ArduSub / ArduPilot SITL's JSON backend) or "px4-hil"
    #: (PX4's simulator_mavlink)
    kind: Literal["", "ardupilot-json", "px4-hil"] = ""
    #: where the link listens (loopback unless another address is named)
    host: str = "127.0.0.1"
    #: 0 = the kind's default (ArduPilot 9002, PX4 4560), moved by ``instance``
    port: int = 0
    #: the autopilot's instance number (SITL's -I N): its ports move with it
    instance: int = 0
    #: what the printed autopilot command line sets as its physics rate (ArduPilot's
    #: SIM_RATE_HZ; the shipped parameter file sets the same), or PX4's HIL_SENSOR rate;
    #: 0 = the kind's default (AUTOPILOT_FRAME_RATES: ArduPilot 1000, PX4 250)
    frame_rate_hz: int = 0
    #: an ArduPilot parameter file for the vehicle (profiles/autopilots/ name or a path; ""
    #: = none), named in the printed command line
    parameters: str = ""
    #: px4-hil: what HIL_SENSOR's abs_pressure is. "water": the pressure model's reading, as
    #: the Bar30 gives it; "air": the standard atmosphere's pressure at altitude −depth (the
    #: model's depth), which PX4's air-data conversion (standard atmosphere only: PX4 issue
    #: #20073) turns back into −depth, as from Gazebo's barometer for the same airframe
    pressure_medium: Literal["water", "air"] = "water"
    #: ardupilot-json: how the link waits for SITL's next packet. "block": in the socket's
    #: read (the core is free meanwhile); "spin": polling the socket without blocking for up
    #: to AUTOPILOT_SPIN_S first (no wake-up to pay per frame, but the loop takes a whole core)
    wait: Literal["block", "spin"] = "block"

    @property
    def enabled(self) -> bool:
        return self.kind != ""

    def listen_port(self) -> int:
        if self.port:
            return self.port
        base, per_instance = AUTOPILOT_PORTS[self.kind]
        return base + per_instance * self.instance

    def frame_rate(self) -> int:
        """The frame rate (Hz): ``frame_rate_hz``, or the kind's default."""
        return self.frame_rate_hz or AUTOPILOT_FRAME_RATES[self.kind]

    def problems(self) -> list[tuple[str, str]]:
        out = []
        try:
            ipaddress.IPv4Address(self.host)
        except ValueError:
            out.append(("host", f"{self.host!r} is not an IPv4 address (e.g. 127.0.0.1)"))
        if not 0 <= self.port <= 65535:
            out.append(("port", f"must be 0..65535, got {self.port}"))
        if not 0 <= self.instance <= 99:
            out.append(("instance", f"must be 0..99, got {self.instance}"))
        if self.frame_rate_hz < 0:
            out.append(
                ("frame_rate_hz", f"must be >= 0 (0: the default), got {self.frame_rate_hz}")
            )
        if self.pressure_medium != "water" and self.kind != "px4-hil":
            out.append(("pressure_medium", f"only the px4-hil link takes it, not {self.kind!r}"))
        if self.wait not in ("block", "spin"):
            out.append(("wait", f"must be block or spin, got {self.wait!r}"))
        elif self.wait == "spin" and self.kind != "ardupilot-json":
            out.append(("wait", f"only the ardupilot-json link spins, not {self.kind!r}"))
        return out


#: a modem's name becomes a file name in the run directory (and `<name>-topside`)
_DEVICE_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*")
#: device names the bridge gives its other devices (a modem must not take one)
_RESERVED = frozenset({"thrusters", "mavlink", "can0", "endpoints.json"})


def parse_host_port(spec: str, *, allow_zero: bool) -> tuple[str, int]:
    """``HOST:PORT`` with an IPv4 address literal; ValueError says what is wrong."""
    host, sep, port = spec.rpartition(":")
    if not sep or not host:
        raise ValueError(f"must be HOST:PORT, got {spec!r}")
    try:
        ipaddress.IPv4Address(host)
    except ValueError:
        raise ValueError(f"{host!r} is not an IPv4 address (e.g. 127.0.0.1)") from None
    if not port.isdigit() or not (0 if allow_zero else 1) <= int(port) <= 65535:
        raise ValueError(f"port must be {0 if allow_zero else 1}..65535, got {port!r}")
    return host, int(port)


@dataclass(frozen=True)
class Modem:
    """A pair of modems (paper Table I): the vehicle's on a pty at ``<run dir>/<name>``, the
    topside's on a pty ``<run dir>/<name>-topside`` or a UDP socket. Link model:
    :mod:`hilbridge.links`; every key in docs/profiles.md."""

    #: rf: the link is up while the antenna is out of the water; acoustic: while the
    #: transducer is in it, with a delay of range / sound speed
    kind: Literal["rf", "acoustic"]
    enabled: bool = True
    #: the vehicle-side modem's serial line (8N1)
    baud: int = 9600
    #: "pty" (a pty at <run dir>/<name>-topside) or "udp:HOST:PORT" (a UDP socket bound
    #: there; port 0 = any free port, given in the endpoints)
    topside: str = "pty"
    #: the topside modem's serial line, when topside = "pty"
    topside_baud: int = 9600
    #: UDP topside: where output goes; "" = the address that last sent to the socket
    topside_peer: str = ""
    #: bit rate on the air (bit/s)
    bit_rate_bps: int = 9600
    #: a packet ends at this many payload bytes …
    max_packet_bytes: int = 64
    #: … or after this many character times (10 bits at the sender's baud) of silence
    idle_gap_chars: float = 3.0
    #: bytes the modem adds to every packet on the air (header, address, CRC)
    overhead_bytes: int = 0
    #: fixed time on the air per packet before the data (an acoustic preamble, RF sync)
    preamble_s: float = 0.0
    #: fixed delay per packet besides air time and propagation (the modems' processing)
    latency_s: float = 0.0
    #: probability that a packet is lost, and its growth with range (per metre)
    loss_probability: float = 0.0
    loss_probability_per_m: float = 0.0
    #: acoustic: beyond this slant range every packet is lost; 0 = no limit
    max_range_m: float = 0.0
    #: one packet on the air on the whole link at a time (acoustic modems), not per direction
    half_duplex: bool = False
    #: packets that may wait for the air per direction; one more is lost (queue_full)
    max_queue_packets: int = 16
    #: the antenna (rf) or transducer (acoustic) on the vehicle: body axes from CO (m)
    position_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: rf: how far above the surface the antenna must be; acoustic: how far below it the
    #: transducer must be, for the link to be up (m)
    surface_clearance_m: float = 0.05
    #: acoustic: speed of sound (m/s); 1488.36 = fresh water at 22 °C (Marczak 1997)
    sound_speed_m_s: float = 1488.36
    #: acoustic: the topside transducer's position in NED (m; z > 0 is under water)
    topside_position_ned_m: tuple[float, float, float] = (0.0, 0.0, 1.0)

    def problems(self) -> list[tuple[str, str]]:
        out = _positive(
            self,
            "baud",
            "topside_baud",
            "bit_rate_bps",
            "max_packet_bytes",
            "max_queue_packets",
            "sound_speed_m_s",
        )
        out += [
            (n, f"must be >= 0, got {getattr(self, n)}")
            for n in (
                "idle_gap_chars",
                "overhead_bytes",
                "preamble_s",
                "latency_s",
                "loss_probability_per_m",
                "max_range_m",
                "surface_clearance_m",
            )
            if getattr(self, n) < 0
        ]
        if not 0.0 <= self.loss_probability <= 1.0:
            out.append(("loss_probability", f"must be in [0, 1], got {self.loss_probability}"))
        if self.topside != "pty":
            scheme, _, rest = self.topside.partition(":")
            try:
                if scheme != "udp":
                    raise ValueError(f'must be "pty" or "udp:HOST:PORT", got {self.topside!r}')
                parse_host_port(rest, allow_zero=True)
            except ValueError as exc:
                out.append(("topside", str(exc)))
        if self.topside_peer:
            try:
                if self.topside == "pty":
                    raise ValueError('is for a UDP topside; topside is "pty"')
                parse_host_port(self.topside_peer, allow_zero=False)
            except ValueError as exc:
                out.append(("topside_peer", str(exc)))
        return out


@dataclass(frozen=True)
class Camera:
    """The vehicle's stereo camera (its ``[sensors.stereo_camera]``) served as MJPEG over HTTP
    by a worker process of its own (:mod:`hilbridge.vision`; docs/protocols.md §15). Off
    unless a bridge profile turns it on (the shipped ``default`` does: Table I lists it);
    ``hilbridge run --no-camera`` turns it off for one run."""

    enabled: bool = False
    #: the HTTP server's IPv4 address: loopback unless you name another (docs/security.md)
    host: str = "127.0.0.1"
    #: its TCP port; 0 = any free port (the endpoint table and endpoints.json say which)
    port: int = 0

    def problems(self) -> list[tuple[str, str]]:
        out = []
        try:
            ipaddress.IPv4Address(self.host)
        except ValueError:
            out.append(("host", f"{self.host!r} is not an IPv4 address (e.g. 127.0.0.1)"))
        if not 0 <= self.port <= 65535:
            out.append(("port", f"must be 0..65535, got {self.port}"))
        return out


@dataclass(frozen=True)
class Recording:
    #: end a chunk at least this often, so that a killed run loses at most this much
    flush_interval_s: float = 0.5
    compression: Literal["zstd", "lz4", "none"] = "zstd"
    #: log /truth/state every n-th physics tick
    truth_every: int = 1
    #: if the recorder process dies: "stop" the run (and repair the file), or "continue"
    #: without a log (said in the endpoint table); either way the exit code is non-zero
    on_recorder_death: Literal["stop", "continue"] = "stop"

    def problems(self) -> list[tuple[str, str]]:
        return _positive(self, "flush_interval_s", "truth_every")


@dataclass(frozen=True)
class BridgeProfile:
    bridge: BridgeInfo
    can: CanBus = CanBus()
    thruster_controller: ThrusterController = ThrusterController()
    serial: dict[str, SerialDevice] = field(default_factory=dict)
    mavlink: Mavlink = Mavlink()
    #: modem pairs by name (``[modems.<name>]``)
    modems: dict[str, Modem] = field(default_factory=dict)
    camera: Camera = Camera()
    #: an autopilot flies the vehicle through its simulator link (``[autopilot]``)
    autopilot: Autopilot = Autopilot()
    recording: Recording = Recording()
    source: str = field(default="", metadata={"internal": True})
    #: the bytes the profile was read from (stored in the logs it runs: hilbridge.log.inputs)
    raw: bytes = field(default=b"", repr=False, compare=False, metadata={"internal": True})

    def problems(self) -> list[tuple[str, str]]:
        out = []
        for name in self.modems:
            if not _DEVICE_NAME.fullmatch(name):
                out.append((f"modems.{name}", "name must be letters, digits, _ . - (a file name)"))
            elif name in self.serial or name in _RESERVED or name.endswith("-topside"):
                out.append((f"modems.{name}", "name is taken by another device"))
        return out

    def without_camera(self) -> BridgeProfile:
        """This profile with its camera off (``hilbridge run --no-camera``)."""
        return replace(self, camera=replace(self.camera, enabled=False))

    def run_dir(self) -> Path:
        return Path(self.bridge.run_dir).expanduser() if self.bridge.run_dir else default_run_dir()

    def link_names(self) -> set[str]:
        """The names the run makes in the run directory (each a link to a pty)."""
        out: set[str] = set()
        tc = self.thruster_controller
        if tc.enabled and tc.bus == "serial":
            out.add("thrusters")
        elif tc.enabled and self.can.transport.partition(":")[0] == "slcan-pty":
            out.add(self.can.transport.partition(":")[2] or "can0")
        out.update(n for n, s in self.serial.items() if s.enabled)
        url = self.mavlink.url
        if self.mavlink.enabled and url.startswith("pty:") and not Path(url[4:]).is_absolute():
            out.add(url[4:])
        for name, m in self.modems.items():
            if m.enabled:
                out.add(name)
                if m.topside == "pty":
                    out.add(f"{name}-topside")
        return out

    def signing_key_path(self) -> Path | None:
        """``mavlink.signing_key_file`` as a path (relative to the profile's folder)."""
        key = self.mavlink.signing_key_file
        if not key:
            return None
        path = Path(key).expanduser()
        if not path.is_absolute() and self.source:
            path = Path(self.source).parent / path
        return path


def load_bridge_profile(
    name_or_path: str | Path = DEFAULT_BRIDGE, *, data: bytes | None = None
) -> BridgeProfile:
    """Load a bridge profile by shipped name (``default``) or by path."""
    source, table, raw = read_profile("bridges", name_or_path, data)
    return replace(build(BridgeProfile, table, source), source=source, raw=raw)
