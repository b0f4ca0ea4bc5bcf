"""Devices: a protocol codec + a transport + the model or sensor it fronts.

One life cycle for every device (python-can's ``BusABC`` shape: the base owns the loop, a
device writes only its hooks):

* **open**: the constructor opens what the device needs and hands each resource to
  :meth:`Device.own` (a pty, a bus, a socket: anything with ``service(t_ns)`` and ``close()``);
* **per tick**, in this order (the emulator calls them; nothing blocks):

  - :meth:`Device.poll` — the template: :meth:`Device.receive` reads what is ready on each input
    and logs it as it crossed the bus, yielding what it decoded; a :class:`Rejected` item is
    counted and logged (:meth:`Device.rejected`: at most a few events per second, the counts
    keep the tally), anything else goes to :meth:`Device.handle`; then
    :meth:`Device.after_input` (a watchdog, say); a device that names its input descriptors
    (:meth:`Device.input_fds`) is polled only on ticks when they had events;
  - :meth:`Device.on_reading` — for each new reading of a sensor the device lists in
    :attr:`Device.sensors` (the plant has stepped; ``ctx.truth()`` is the tick's truth);
  - :meth:`Device.service` — the template: :meth:`Device.emit` (the device's own output), then
    every owned resource's ``service(t_ns)`` (paced output leaves its line);

* **close**: :meth:`Device.close` closes what the device owns, in reverse order of opening; it
  is idempotent, and a device never closed warns (``ResourceWarning``) when it is collected.

Nothing here raises out of the tick for bad input: that is what :class:`Rejected` is for.
"""

from __future__ import annotations

import contextlib
import warnings
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, TypeVar

from hilbridge.devices.endpoints import Endpoint
from hilbridge.log.bus_schemas import printable
from hilbridge.log.deferred import writer
from hilbridge.log.schemas import LogLevel
from hilbridge.model.truth import Truth
from hilbridge.protocols.errors import ErrorKind, Rejected
from hilbridge.scenarios.timeline import FaultTimeline
from hilbridge.transports.bus_model import FaultModel
from hilbridge.transports.poller import Poller
from hilbridge.units import NS_PER_S

#: at most this many bad-input events per device per second reach /events (the rest are counted)
BAD_INPUT_EVENTS_PER_S = 5

#: the jobs a tick can run (:class:`TickJobs`' bits): the emulator's own — a device's input
#: handled, readings handed over, the recorder pumped, a scenario's fault edge — and from
#: JOB_DEVICE_0 on one bit per device (:attr:`Device.job_bit`), set when it sends a report,
#: a message, a sentence or a packet (its output job, not the paced bytes of earlier ones)
JOB_INPUT, JOB_READINGS, JOB_PUMP, JOB_FAULTS = 1, 2, 4, 8
JOB_DEVICE_0 = 16


class Sink(Protocol):
    """What a device (and the emulator) writes to: the recorder's interface — a
    :class:`~hilbridge.log.recorder.Recorder` in one process, or a
    :class:`~hilbridge.log.sink.RecorderLink` to the recorder process."""

    def channel(self, topic: str, schema_name: str) -> int: ...

    def write(
        self, channel_id: int, log_time_ns: int, message: Any, publish_time_ns: int | None = None
    ) -> None: ...

    def event(
        self,
        log_time_ns: int,
        level: LogLevel,
        message: str,
        name: str = "hilbridge",
        file: str = "",
        line: int = 0,
        publish_time_ns: int | None = None,
    ) -> None: ...

    def add_metadata(self, name: str, values: Mapping[str, str]) -> None: ...

    def pump(self) -> int:
        """Hand what was written to the recorder (a no-op in one process); bytes handed."""
        ...

    @property
    def backlog(self) -> int:
        """Bytes written but not yet handed to the recorder (0 in one process)."""
        ...


class Port(Protocol):
    """A resource a device owns: output to move each tick, and a close."""

    def service(self, t_ns: int) -> Any: ...

    def close(self) -> None: ...


class Parser(Protocol):
    """A stream decoder: bytes in (in any pieces), whole items or :class:`Rejected` out."""

    def feed(self, data: bytes) -> Iterable[Any]: ...


class SerialInput(Protocol):
    """The input side of a serial line (a :class:`~hilbridge.transports.pty.PtyPort`)."""

    def read(self, t_ns: int) -> bytes: ...


class FaultLine(Protocol):
    """What a scenario's bus fault acts on: the line's injected-fault model."""

    def swap_faults(self, model: FaultModel | None) -> FaultModel | None:
        """Put ``model`` on the line; returns the one it replaces (to put back later)."""
        ...


class Suspendable(Protocol):
    """A port that can go away and come back (a USB adapter pulled and plugged in)."""

    def suspend(self) -> None: ...

    def resume(self) -> None: ...


class TickJobs:
    """Which jobs ran in the tick under way (``JOB_*`` bits, or-ed in as they run; the emulator
    clears it before each tick): a tick's *phase mix*, what the overrun rule compares it with
    (:func:`hilbridge.runtime.stats.classify_overrun`)."""

    __slots__ = ("mask",)

    def __init__(self) -> None:
        self.mask = 0


@dataclass
class DeviceContext:
    """What the emulator hands every device."""

    recorder: Sink
    #: the wall clock (ns since the epoch): MCAP publish_time of what crosses a bus
    wall_ns: Callable[[], int]
    #: the truth of the current tick (valid after the plant stepped: in on_reading, service)
    truth: Callable[[], Truth]
    #: the thrust command per thruster now in force (N), and the thruster names
    thrust_command: Callable[[], tuple[float, ...]]
    thruster_names: tuple[str, ...] = ()
    #: where the devices' links live
    run_dir: Path = field(default_factory=Path)
    #: polls every registered descriptor once per tick, or None (every read is tried)
    poller: Poller | None = None
    #: the run's seed: each device draws its own named streams from it (hilbridge.seeding)
    seed: int = 0
    #: the scenario's faults on the run's timeline, or None
    faults: FaultTimeline | None = None
    #: a group given read and write on every pty (else they are owner-only)
    pty_group: int | None = None
    #: put the vehicle back at rest at its start (an autopilot's link whose autopilot
    #: restarted); model time and the log go on
    reset_vehicle: Callable[[], None] = lambda: None
    #: the jobs of the tick under way (a device with periodic output or-s its bit in)
    jobs: TickJobs = field(default_factory=TickJobs)

    def active_faults(self) -> FaultTimeline | None:
        """The scenario's faults if one is in force now, else None (the usual, fast case)."""
        f = self.faults
        return f if f is not None and f.active else None


P = TypeVar("P", bound=Port)


class Device(ABC):
    """One emulated device (module docstring). Subclasses open their resources with
    :meth:`own` and implement :meth:`endpoint` and the hooks they need."""

    #: the sensors whose readings this device receives (by sensor name, e.g. "compass")
    sensors: tuple[str, ...] = ()

    def __init__(self, name: str, ctx: DeviceContext) -> None:
        self.name = name
        self.ctx = ctx
        self.counts: dict[str, int] = {}
        self._bad_window_s = -1
        self._bad_in_window = 0
        self._owned = contextlib.ExitStack()
        self._ports: list[Port] = []
        self._write_bytes: Callable[..., None] | None = None
        self.closed = False
        #: this device's bit in the tick's jobs (:class:`TickJobs`; the emulator assigns it)
        self.job_bit = 0

    # --- opening -------------------------------------------------------------------------

    def own(self, port: P) -> P:
        """Take ``port``: it is serviced every tick after :meth:`emit` and closed with the
        device (in reverse order of opening). Returns it."""
        self._owned.callback(port.close)
        self._ports.append(port)
        return port

    def on_close(self, callback: Callable[[], Any]) -> None:
        """Run ``callback`` when the device closes (in reverse order with what it owns)."""
        self._owned.callback(callback)

    # --- the tick: templates -------------------------------------------------------------

    def poll(self, t_ns: int) -> None:
        """Drain and handle whatever arrived, without blocking (never raises for bad input)."""
        if self.closed:
            return
        for item in self.receive(t_ns):
            if isinstance(item, Rejected):
                self.rejected(item, t_ns)
            else:
                self.handle(item, t_ns)
        self.after_input(t_ns)

    def service(self, t_ns: int) -> None:
        """The device's own output, then every owned port's paced output."""
        if self.closed:
            return
        self.emit(t_ns)
        for port in self._ports:
            port.service(t_ns)

    def service_gate(self) -> Any:
        """A port whose ``tx_queue`` and ``reply_queue`` (:class:`~hilbridge.transports.pty.
        PtyPort`'s, read-only) both empty mean :meth:`service` would do nothing, and so does
        an empty ``reply_queue`` before the port's ``release_ns`` (no queued byte can leave
        yet): the emulator then skips the call. None (the default): service is called every
        tick. Asked once, at the emulator's start: the answer is fixed for the run."""
        return None

    def worked(self) -> None:
        """Note in the tick's jobs that this device sent output of its own in it (a report, a
        message, a sentence, a packet): the tick's phase mix (:class:`TickJobs`)."""
        self.ctx.jobs.mask |= self.job_bit

    # --- the hooks -----------------------------------------------------------------------

    def receive(self, t_ns: int) -> Iterable[Any]:
        """Read what is ready, log it, and yield what it decodes to (items or Rejected)."""
        return ()

    def handle(self, item: Any, t_ns: int) -> None:  # noqa: B027 (optional hook)
        """One decoded input item (a command, a frame, a message)."""

    def rejected(self, item: Rejected, t_ns: int) -> None:
        """Bad input: counted and logged (:meth:`bad_input`)."""
        self.bad_input(t_ns, str(item.kind), f"{item.detail}: {item.raw!r}")

    def after_input(self, t_ns: int) -> None:  # noqa: B027 (optional hook)
        """Called every tick after the input was handled."""

    def on_reading(self, sensor: str, reading: Any, t_ns: int) -> None:  # noqa: B027 (hook)
        """A new reading of one of :attr:`sensors`, handed over at model time ``t_ns``."""

    def emit(self, t_ns: int) -> None:  # noqa: B027 (optional hook)
        """The device's own periodic output (before its ports move their queued bytes)."""

    @abstractmethod
    def endpoint(self) -> Endpoint:
        """How a client connects (an entry of ``endpoints.json``)."""

    def input_fds(self) -> tuple[int, ...] | None:
        """The descriptors on the run's poller that carry all of this device's input, or None
        (the default): poll it every tick. Given them, the emulator calls :meth:`poll` only
        on a tick where one of them had an event at the tick's one ``poll(2)``, or had one
        at the tick before (a pty's hang-up that ended: a client came, which a read without
        input notes) — :meth:`after_input` then runs only on those ticks too. ``()``: a
        device that takes no input at all."""
        return None

    def fault_line(self) -> FaultLine | None:
        """The line a scenario's ``bus.latency|jitter|loss`` acts on (None: it has none)."""
        return None

    def port_line(self) -> Suspendable | None:
        """The port a scenario's ``bus.port_close`` takes away (None: it has none)."""
        return None

    # --- shared ----------------------------------------------------------------------------

    def read_line(
        self, port: SerialInput, parser: Parser, channel: int, t_ns: int
    ) -> Iterable[Any]:
        """A serial input's template step: what the line carried by ``t_ns``, logged to
        ``channel`` as it arrived, then decoded by ``parser``."""
        data = port.read(t_ns)
        if not data:
            return ()
        self.log_bytes(channel, t_ns, data)
        self.count("bytes_in", len(data))
        return parser.feed(data)

    def log_bytes(
        self, channel: int, t_ns: int, data: bytes, wire: tuple[int, int] | None = None
    ) -> None:
        """Log bytes that crossed a serial line (``hilbridge.SerialBytes``): hex for replay,
        text for reading, and for output the times its first and last bit are on the wire."""
        # the message itself is made by the recorder process if it can (log.deferred)
        write = self._write_bytes
        if write is None:
            write = self._write_bytes = writer(self.ctx.recorder, "write_serial_bytes")
        write(channel, t_ns, data, wire, self.ctx.wall_ns())

    def note(self, t_ns: int, message: str, level: LogLevel = LogLevel.WARNING) -> None:
        """An /events line in the device's name."""
        self.ctx.recorder.event(
            t_ns,
            level,
            f"{self.name}: {message}",
            name=self.name,
            publish_time_ns=self.ctx.wall_ns(),
        )

    def injected_fault(self, t_ns: int, message: str) -> None:
        """Log a fault the bridge profile injected (a dropped or delayed frame or sentence)."""
        self.count("injected_faults")
        self.note(t_ns, f"injected: {message}")

    def count(self, key: str, n: int = 1) -> None:
        self.counts[key] = self.counts.get(key, 0) + n

    def bad_input(self, t_ns: int, kind: str, detail: str) -> None:
        """Count a bad input and log it to /events — at most a few per second, so a client
        flooding garbage cannot flood the log; the counts keep the full tally."""
        self.count(f"bad_{kind}")
        second = t_ns // NS_PER_S
        if second != self._bad_window_s:
            self._bad_window_s, self._bad_in_window = second, 0
        self._bad_in_window += 1
        if self._bad_in_window <= BAD_INPUT_EVENTS_PER_S:
            self.note(t_ns, f"{kind}: {detail}")
        elif self._bad_in_window == BAD_INPUT_EVENTS_PER_S + 1:
            self.note(t_ns, "more bad input this second (counted, not logged one by one)")

    def counters(self) -> dict[str, int]:
        return dict(self.counts)

    # --- closing ---------------------------------------------------------------------------

    def close(self) -> None:
        """Close what the device owns, in reverse order of opening (idempotent)."""
        if self.closed:
            return
        self.closed = True
        self._owned.close()

    def __enter__(self) -> Device:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        if not getattr(self, "closed", True):
            warnings.warn(
                f"{type(self).__name__} {getattr(self, 'name', '?')!r} was never closed",
                ResourceWarning,
                stacklevel=2,
            )


class UnexpectedInput:
    """The parser of a device that takes no input (a sensor that only talks): whatever
    arrives is one :class:`Rejected` per read, described by its length and first bytes."""

    def feed(self, data: bytes) -> list[Rejected]:
        return [
            Rejected(ErrorKind.UNEXPECTED_INPUT, f"{len(data)} bytes {printable(data[:32])}", data)
        ]
