"""Assemble ``hilbridge run``: the physics step, every device of the bridge profile and the
emulator around them, from the profiles.

Every kind of device is built through one table, :data:`DEVICE_KINDS`: a function per kind
that reads its part of the bridge profile and returns the devices it opened. A new kind of
device adds one entry (docs/design.md, "Add a device"). Whatever was opened is closed again,
last first, if anything fails before the emulator exists.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Protocol

from hilbridge.devices.base import Device, DeviceContext, Sink
from hilbridge.devices.thruster_controller import CanThrusterController, SerialThrusterController
from hilbridge.errors import HilbridgeError, ProfileError, TransportError
from hilbridge.model.vehicle import Vehicle
from hilbridge.profiles.bridge import BridgeProfile, Modem, parse_host_port
from hilbridge.profiles.paths import resolve
from hilbridge.protocols.thruster_can import ThrusterCanCodec
from hilbridge.runtime.clock import Clock
from hilbridge.runtime.emulator import Emulator, ThrustSource
from hilbridge.runtime.lockstep import FrameSource
from hilbridge.runtime.step import PhysicsStep
from hilbridge.scenarios.profile import FaultFamily, ScenarioProfile
from hilbridge.scenarios.timeline import FaultTimeline
from hilbridge.seeding import stream
from hilbridge.transports.bus_model import FaultModel, FaultProfile
from hilbridge.transports.can import CanTransport, open_can
from hilbridge.transports.poller import Poller
from hilbridge.transports.pty import PtyPort
from hilbridge.transports.timed_can import TimedCanTransport
from hilbridge.transports.udp import UdpPort
from hilbridge.units import NS_PER_S
from hilbridge.vision.spec import CameraSpec


@dataclass
class Parts:
    """What :func:`build` made, for the caller to run and to close."""

    emulator: Emulator
    devices: list[Device]
    #: what the build left out and why (a device whose sensor the vehicle does not carry)
    notes: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class Helpers:
    """How the run starts a device's helper process (the camera's worker): ``preexec_fn``
    places it off the loop's CPU at a lower priority (:func:`~hilbridge.runtime.affinity.
    helper_preexec`), and ``side_inputs`` are the write ends of the recorder's side inputs by
    name (:meth:`~hilbridge.log.sink.RecorderLink.side_input_fd`), for a helper that logs
    into the recorder itself (see :func:`side_inputs`)."""

    preexec_fn: Callable[[], None] | None = None
    side_inputs: Mapping[str, int] = field(default_factory=dict)


@dataclass
class Build:
    """What every device kind's builder gets: the profiles, the context, the run's options."""

    vehicle: Vehicle
    bridge: BridgeProfile
    ctx: DeviceContext
    step: PhysicsStep
    mavlink_key: bytes | None = None
    notes: list[str] = field(default_factory=list)
    #: where the plant's thrust commands come from (the thruster controller), if anywhere
    thrust_source: ThrustSource | None = None
    helpers: Helpers = field(default_factory=Helpers)
    #: an autopilot's link that drives the loop in lockstep, if any
    frames: FrameSource | None = None

    def pty(self, name: str, baud: int, *, max_delay_ns: int | None = None) -> PtyPort:
        """A pty at ``<run dir>/<name>`` on the run's poller, with the run's pty group."""
        ctx = self.ctx
        return PtyPort(
            ctx.run_dir / name,
            baud,
            poller=ctx.poller,
            group=ctx.pty_group,
            max_delay_ns=max_delay_ns,
        )


Builder = Callable[[Build], list[Device]]


def _timed(transport: CanTransport, faults: FaultProfile, seed: int) -> TimedCanTransport:
    """The bus with its frames' bit times, and the profile's faults (one stream each way)."""
    if not faults.active:
        return TimedCanTransport(transport)
    return TimedCanTransport(
        transport,
        FaultModel(faults, stream(seed, "bus.can.tx"), "can tx"),
        FaultModel(faults, stream(seed, "bus.can.rx"), "can rx"),
    )


def _thruster_controller(b: Build) -> list[Device]:
    tc, ctx, bank = b.bridge.thruster_controller, b.ctx, b.vehicle.thrusters
    if not tc.enabled:
        return []
    controller: CanThrusterController | SerialThrusterController
    if tc.bus == "can":
        can_profile = b.bridge.can
        codec = ThrusterCanCodec(resolve("can", can_profile.dbc, ".dbc"), bank.count)
        bus = open_can(
            can_profile.transport,
            ctx.run_dir,
            can_profile.bitrate,
            poller=ctx.poller,
            pty_group=ctx.pty_group,
        )
        with _closed_on_error(bus):
            timed = _timed(bus, can_profile.faults, ctx.seed)
            controller = CanThrusterController(ctx, bank, timed, codec, tc)
    else:
        port = b.pty("thrusters", tc.serial_baud, max_delay_ns=round(NS_PER_S / tc.status_rate_hz))
        with _closed_on_error(port):
            controller = SerialThrusterController(ctx, bank, port, tc)
    b.thrust_source = ThrustSource(controller.command)
    return [controller]


def _serial_sensors(b: Build) -> list[Device]:
    from hilbridge.devices.serial_sensors import SERIAL_DEVICES

    sensors = b.step.sensors.sensors
    out: list[Device] = []
    for name, section in b.bridge.serial.items():
        if not section.enabled:
            continue
        make = SERIAL_DEVICES.get(name)
        if make is None:
            known = ", ".join(sorted(SERIAL_DEVICES))
            raise HilbridgeError(
                f"{b.bridge.source}: serial.{name}: no such device (devices: {known})"
            )
        if name not in sensors:  # the bridge is generic; this vehicle does not carry it
            b.notes.append(
                f"serial.{name}: not presented: the vehicle profile "
                f"{b.vehicle.profile.source} has no enabled {name} sensor"
            )
            continue
        # a sentence leaves within one period of its reading, or not at all
        port = b.pty(name, section.baud, max_delay_ns=sensors[name].period_ns * section.decimation)
        if section.faults.active:
            port.faults = FaultModel(
                section.faults, stream(b.ctx.seed, f"bus.serial.{name}"), f"serial {name}"
            )
        with _closed_on_error(port):
            try:
                out.append(make(name, b.ctx, port, section, b.vehicle))
            except ValueError as exc:  # a format the device does not have
                raise ProfileError(b.bridge.source, f"serial.{name}.format", str(exc)) from None
    return out


def _mavlink(b: Build) -> list[Device]:
    from hilbridge.devices.mavlink_endpoint import MavlinkEndpoint
    from hilbridge.estimation.dead_reckoning import NavConfig
    from hilbridge.profiles.environment import load_environment_profile

    profile = b.bridge.mavlink
    if not profile.enabled:
        return []
    vehicle = b.vehicle
    env = vehicle.environment.profile or load_environment_profile()
    dvl = vehicle.profile.sensors.dvl
    nav = NavConfig(
        max_thrust_n=vehicle.thrusters.max_thrust_n,
        origin=env.geodetic_origin,
        declination_deg=env.magnetic_field.declination_deg,
        dvl_orientation_deg=dvl.orientation_deg if dvl is not None else (0.0, 0.0, 0.0),
    )
    if profile.url.startswith("pty:") and not Path(profile.url[4:]).is_absolute():
        # pty:<name> lives in the run directory, beside the other devices' links
        profile = replace(profile, url=f"pty:{b.ctx.run_dir / profile.url[4:]}")
    try:
        endpoint = MavlinkEndpoint(
            "mavlink", b.ctx, profile, nav, signing_key=b.mavlink_key, pty_group=b.ctx.pty_group
        )
    except ValueError as exc:  # a message name or an offset the schedule refuses
        raise ProfileError(b.bridge.source, "mavlink", str(exc)) from None
    return [endpoint]


def _autopilot(b: Build) -> list[Device]:
    """``[autopilot]``: the autopilot's simulator link drives the thrusters and the loop."""
    profile = b.bridge.autopilot
    if not profile.enabled:
        return []
    if b.thrust_source is not None:
        raise ProfileError(
            b.bridge.source,
            "autopilot.kind",
            f"{profile.kind!r} drives the thrusters, and so does [thruster_controller]: "
            "turn one off (thruster_controller.enabled = false)",
        )
    from hilbridge.autopilot.build import make_link

    link = make_link(b.vehicle, profile, b.ctx, b.step, b.bridge.source)
    b.thrust_source = ThrustSource(link.command)
    b.frames = link
    return [link]


def _modem(b: Build, name: str, section: Modem) -> Device:
    """A ``[modems.<name>]`` pair: the vehicle's pty, the topside's pty or UDP socket."""
    from hilbridge.devices.modem import ModemDevice

    port = b.pty(name, section.baud)
    with _closed_on_error(port):
        top: PtyPort | UdpPort
        if section.topside == "pty":
            top = b.pty(f"{name}-topside", section.topside_baud)
        else:
            host, number = parse_host_port(section.topside[len("udp:") :], allow_zero=True)
            peer = None
            if section.topside_peer:
                peer = parse_host_port(section.topside_peer, allow_zero=False)
            try:
                top = UdpPort(host, number, peer, poller=b.ctx.poller)
            except TransportError as exc:
                raise HilbridgeError(f"{b.bridge.source}: modems.{name}.topside: {exc}") from None
        with _closed_on_error(top):
            return ModemDevice(name, b.ctx, section, port, top)


def _modems(b: Build) -> list[Device]:
    return [_modem(b, name, m) for name, m in b.bridge.modems.items() if m.enabled]


def _camera_spec(vehicle: Vehicle, bridge: BridgeProfile, seed: int) -> CameraSpec | None:
    """The camera this bridge presents: the profile turns it on and the vehicle carries one."""
    if not bridge.camera.enabled:
        return None
    return CameraSpec.of(vehicle.profile, vehicle.environment.profile, seed)


def _camera(b: Build) -> list[Device]:
    from hilbridge.devices.camera import SIDE_INPUT, CameraDevice

    if not b.bridge.camera.enabled:
        return []
    spec = _camera_spec(b.vehicle, b.bridge, b.ctx.seed)
    if spec is None:
        b.notes.append(
            f"camera: not presented: the vehicle profile {b.vehicle.profile.source} has no "
            "enabled [sensors.stereo_camera]"
        )
        return []
    helpers = b.helpers
    return [
        CameraDevice(
            "camera",
            b.ctx,
            spec,
            b.bridge.camera,
            preexec_fn=helpers.preexec_fn,
            log_fd=helpers.side_inputs.get(SIDE_INPUT),
        )
    ]


#: every kind of device, in the order they are opened (and closed in reverse: the camera,
#: whose worker takes a second to start, opens last and closes first)
DEVICE_KINDS: tuple[tuple[str, Builder], ...] = (
    ("thruster_controller", _thruster_controller),
    ("serial", _serial_sensors),
    ("mavlink", _mavlink),
    ("modems", _modems),
    ("autopilot", _autopilot),
    ("camera", _camera),
)


def side_inputs(vehicle: Vehicle, bridge: BridgeProfile) -> tuple[str, ...]:
    """The recorder side inputs this bridge's helpers write (``RecorderLink(side_inputs=)``,
    before :func:`build`): ``("camera",)`` when it presents a camera."""
    from hilbridge.devices.camera import SIDE_INPUT

    return (SIDE_INPUT,) if _camera_spec(vehicle, bridge, 0) is not None else ()


class _Closeable(Protocol):
    def close(self) -> None: ...


@contextlib.contextmanager
def _closed_on_error(*resources: _Closeable) -> Iterator[None]:
    """Close ``resources`` (last first) if the block fails: nothing opened is left behind."""
    try:
        yield
    except BaseException:
        for r in reversed(resources):
            r.close()
        raise


def _check_targets(scenario: ScenarioProfile, devices: list[Device], build: Build) -> None:
    """Every fault's target exists in this run: refused before the run, naming the fault."""
    names = {d.name for d in devices}
    sensors = set(build.step.sensors.sensors)
    thrusters = set(build.vehicle.thrusters.names)
    known_by_family = {
        FaultFamily.SENSOR: sensors | names,
        FaultFamily.THRUSTER: thrusters,
        FaultFamily.BUS: names,
    }
    for i, f in enumerate(scenario.fault):
        known = known_by_family.get(f.kind.family)
        if known is not None and f.target not in known:
            raise ProfileError(
                scenario.source,
                f"fault[{i}].target",
                f"{f.target!r} is not in this run (one of: {', '.join(sorted(known))})",
            )


def _context(
    step: PhysicsStep,
    recorder: Sink,
    clock: Clock,
    run_dir: Path,
    seed: int,
    faults: FaultTimeline | None,
    pty_group: int | None,
) -> DeviceContext:
    plant = step.plant
    return DeviceContext(
        recorder=recorder,
        wall_ns=clock.wall_ns,
        truth=plant.last_truth,
        thrust_command=lambda: plant.command,
        thruster_names=plant.names,
        run_dir=run_dir,
        poller=Poller(),
        seed=seed,
        faults=faults,
        pty_group=pty_group,
        reset_vehicle=plant.reset_vehicle,
    )


def _open_devices(b: Build, scenario: ScenarioProfile | None) -> list[Device]:
    """Every device of every kind (:data:`DEVICE_KINDS`), each closed again if a later one
    (or the scenario's check of its targets) fails."""
    devices: list[Device] = []
    with contextlib.ExitStack() as opened:
        for _kind, make in DEVICE_KINDS:
            for dev in make(b):
                devices.append(dev)
                opened.callback(dev.close)
        if scenario is not None:
            _check_targets(scenario, devices, b)
        opened.pop_all()  # built: from here on the caller closes them (Emulator.close)
    return devices


def build(
    vehicle: Vehicle,
    bridge: BridgeProfile,
    recorder: Sink,
    clock: Clock,
    *,
    seed: int,
    run_dir: Path,
    scenario: ScenarioProfile | None = None,
    pty_group: int | None = None,
    mavlink_key: bytes | None = None,
    helpers: Helpers | None = None,
) -> Parts:
    """Create every device (opening its pty, bus or socket) and the emulator around them.

    ``scenario`` puts its faults on the run's timeline. ``pty_group``: a gid given access to
    every pty (else they are owner-only); ``mavlink_key``: MAVLink 2 signing; ``helpers``:
    how helper processes start and log (else on any CPU, and a camera logs nothing). On an
    error, whatever was opened is closed again before the error propagates.
    """
    faults = FaultTimeline(scenario.fault, seed) if scenario is not None else None
    dt_ns = round(NS_PER_S / bridge.bridge.physics_rate_hz)
    step = PhysicsStep.of(
        vehicle,
        dt_ns,
        seed,
        recorder,
        truth_every=bridge.recording.truth_every,
        wall_ns=clock.wall_ns,
        faults=faults,
    )
    ctx = _context(step, recorder, clock, run_dir, seed, faults, pty_group)
    b = Build(vehicle, bridge, ctx, step, mavlink_key, helpers=helpers or Helpers())
    devices = _open_devices(b, scenario)
    on_edge = None
    if faults is not None:
        from hilbridge.scenarios.apply import edge_handler

        on_edge = edge_handler({d.name: d for d in devices}, seed)
    emulator = Emulator(
        step,
        devices,
        recorder,
        clock,
        thrust_source=b.thrust_source,
        poller=ctx.poller,
        on_fault_edge=on_edge,
        frames=b.frames,
    )
    return Parts(emulator, devices, b.notes)
