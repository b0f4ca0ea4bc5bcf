"""The emulator: the plant, its sensors and its devices, one tick at a time, logged to MCAP.

Per tick, in the order data flows (DESIGN.md): a scenario's fault edges → every device drains
its input (commands may change the thrust setpoints) → the thrust command goes to the plant →
one physics step with its truth, pose and sensor readings logged
(:class:`~hilbridge.runtime.step.PhysicsStep`, the step ``hilbridge sim`` takes too) → each
reading a device subscribes to is handed to it → devices let their paced output leave → the
recorder link writes what the pipe takes. Nothing here blocks.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hilbridge.devices.base import (
    JOB_DEVICE_0,
    JOB_FAULTS,
    JOB_INPUT,
    JOB_PUMP,
    JOB_READINGS,
    Device,
    Sink,
    TickJobs,
)
from hilbridge.devices.endpoints import Endpoints
from hilbridge.log.bus_schemas import TICKS_SCHEMA_NAME
from hilbridge.log.schemas import LogLevel
from hilbridge.log.topics import TICKS_TOPIC
from hilbridge.model.plant import Plant
from hilbridge.runtime.clock import Clock
from hilbridge.runtime.lockstep import FrameSource, LockstepScheduler
from hilbridge.runtime.scheduler import Overrun, Scheduler
from hilbridge.runtime.stats import PHASES, TickSummary, classify_overrun
from hilbridge.runtime.step import PhysicsStep
from hilbridge.scenarios.profile import Fault
from hilbridge.transports.poller import Poller
from hilbridge.units import NS_PER_S

#: hand the log to the recorder process every this many ticks …
PUMP_EVERY_TICKS = 5
#: … on a tick whose work so far is under this many times the usual tick's (the last
#: second's median; the pump waits for a lighter tick, for at most PUMP_MAX_TICKS): a heavy
#: tick (two MAVLink messages, a CAN status frame) does not carry the batch's marshal and
#: pipe write too. The records and their order are the same; only the batches differ.
PUMP_BUSY_FACTOR = 1.5
PUMP_MAX_TICKS = 10
#: the work under which a tick always pumps (the first second has no median yet)
PUMP_BUSY_FLOOR_NS = 60_000

FaultEdge = Callable[[str, int, Fault], None]


@dataclass
class ThrustSource:
    """Where the plant's thrust command comes from each tick (the thruster controller)."""

    command: Callable[[int], Sequence[float]]


class Emulator:
    def __init__(
        self,
        step: PhysicsStep,
        devices: Sequence[Device],
        recorder: Sink,
        clock: Clock,
        *,
        thrust_source: ThrustSource | None = None,
        poller: Poller | None = None,
        on_fault_edge: FaultEdge | None = None,
        frames: FrameSource | None = None,
    ) -> None:
        """``frames``: an autopilot's link that drives the loop in lockstep (a tick per frame,
        of the frame's length: :mod:`hilbridge.runtime.lockstep`) instead of the clock."""
        self.step = step
        self.plant: Plant = step.plant
        self.faults = step.faults
        self._on_fault_edge = on_fault_edge
        self._poller = poller
        self.devices = list(devices)
        # the tick's phase mix: the emulator's jobs and a bit per device (Device.worked), on
        # one TickJobs every device's context shares
        self._jobs = jobs = TickJobs()
        for i, dev in enumerate(self.devices):
            dev.ctx.jobs = jobs
            dev.job_bit = JOB_DEVICE_0 << i
        self.recorder = recorder
        self.clock = clock
        self.thrust_source = thrust_source
        self._ticks_ch = recorder.channel(TICKS_TOPIC, TICKS_SCHEMA_NAME)
        # input: a device that names its descriptors (Device.input_fds) is polled only on a
        # tick when one of them had an event, or had one the tick before; the first tick
        # polls every device (as if everything had had an event before it). A device's
        # descriptors are its ptys' masters and its sockets, fixed for the run: asked once.
        self._inputs = [(dev, dev.input_fds()) for dev in self.devices]
        self._always_polled = [dev for dev, fds in self._inputs if fds is None]
        # output: each device with its service gate (Device.service_gate), asked once; a
        # gated device's service is called only on a tick when the gate's port has bytes or
        # answers queued (what that service tests first), in device order as before
        self._services = [(dev, dev.service_gate()) for dev in self.devices]
        self._last_events: dict[int, int] | None = None
        self._subscribers: dict[str, list[Device]] = {}
        for dev in self.devices:
            for sensor in dev.sensors:
                self._subscribers.setdefault(sensor, []).append(dev)
        step.deliver_to(self._subscribers)
        self.scheduler: Scheduler | LockstepScheduler
        if frames is not None:
            self.scheduler = LockstepScheduler(frames, self.tick, on_second=self._on_second)
        else:
            self.scheduler = Scheduler(
                clock,
                self.plant.dt_ns,
                self.tick,
                on_second=self._on_second,
                on_overrun=self._on_overrun,
            )
        self._perf = time.perf_counter_ns
        self._since_pump = 0
        self._pump_busy_ns = PUMP_BUSY_FLOOR_NS
        self._record_phases = self.scheduler.stats.append_phases
        self.last_summary: TickSummary | None = None
        #: called after each second's summary: (t_ns, summary, missed ticks so far)
        self.second_hooks: list[Callable[[int, TickSummary, int], None]] = []

    def tick(self, t_ns: int, dt_ns: int | None = None) -> None:
        """One tick from model time ``t_ns`` (of ``dt_ns``: a lockstep frame's length; by
        default the plant's step), its phases timed (``/runtime/ticks``' phase fields)."""
        perf = self._perf
        t0 = perf()
        jobs = self._jobs
        jobs.mask = 0
        faults = self.faults
        if faults is not None and faults.next_edge_ns <= t_ns:
            jobs.mask = JOB_FAULTS
            self._fault_edges(t_ns)
        devices = self.devices
        poller = self._poller
        if poller is not None:
            poller.poll()
            events, last = poller.events, self._last_events
            self._last_events = events
        if poller is None or last is None:
            for dev in devices:
                dev.poll(t_ns)
        elif events or last:
            jobs.mask |= JOB_INPUT
            ready = events.keys() | last.keys() if last else events.keys()
            for dev, fds in self._inputs:  # in device order
                if fds is None or any(fd in ready for fd in fds):
                    dev.poll(t_ns)
        else:  # no descriptor had anything to say, now or a tick ago: most ticks
            for dev in self._always_polled:
                dev.poll(t_ns)
        step = self.step
        source = self.thrust_source
        if source is not None:
            if faults is None or not faults.active:  # step.command's usual case, written in
                self.plant.set_command(source.command(t_ns))
            else:  # a scenario's thruster faults act on the command
                step.command(source.command(t_ns))
        t1 = perf()
        step.advance(t_ns, dt_ns)
        t2 = perf()
        deliveries = step.observe(t_ns)
        t3 = perf()
        if deliveries:
            jobs.mask |= JOB_READINGS
            subscribers = self._subscribers
            for name, reading, repeat in deliveries:
                if repeat == 1:  # the usual case: no range to make per subscriber
                    for dev in subscribers[name]:
                        dev.on_reading(name, reading, t_ns)
                    continue
                for dev in subscribers[name]:
                    for _ in range(repeat):  # a sensor.wrong_rate above 1: it talks too fast
                        dev.on_reading(name, reading, t_ns)
        for dev, gate in self._services:
            # a gate's port: answers to send, or bytes queued that may leave by now (a slow
            # line's service, called every tick, found nothing gone most ticks)
            if gate is None or gate.reply_queue or (gate.tx_queue and t_ns >= gate.release_ns):
                dev.service(t_ns)
        t4 = perf()
        # one pipe write per few ticks: each write wakes the recorder process (~8 µs)
        since = self._since_pump + 1
        if since >= PUMP_EVERY_TICKS and (t4 - t0 < self._pump_busy_ns or since >= PUMP_MAX_TICKS):
            self.recorder.pump()
            since = 0
            jobs.mask |= JOB_PUMP
            t5 = perf()
        else:
            t5 = t4
        self._since_pump = since
        self._record_phases((t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4, jobs.mask))

    def _fault_edges(self, t_ns: int) -> None:
        faults = self.faults
        assert faults is not None
        for what, i, f in faults.advance(t_ns):
            self.recorder.event(
                t_ns,
                LogLevel.WARNING if what == "start" else LogLevel.INFO,
                f"scenario: fault {i} {what}s: {f.describe()} "
                f"({f.start_s:g} s + {f.duration_s:g} s)",
                name="scenario",
                publish_time_ns=self.clock.wall_ns(),
            )
            if what == "end" and not faults.active:
                self.plant.current_offset = (0.0, 0.0, 0.0)
            if self._on_fault_edge is not None:
                self._on_fault_edge(what, i, f)

    def _on_second(self, t_ns: int, summary: TickSummary) -> None:
        msg: dict[str, Any] = summary.as_dict()
        msg["t"] = t_ns / NS_PER_S
        msg["missed_total"] = self.scheduler.missed
        msg["recorder_backlog_bytes"] = self.recorder.backlog
        self.recorder.write(self._ticks_ch, t_ns, msg, self.clock.wall_ns())
        self.last_summary = summary
        self._pump_busy_ns = max(PUMP_BUSY_FLOOR_NS, round(PUMP_BUSY_FACTOR * summary.work_p50_ns))
        for hook in self.second_hooks:
            hook(t_ns, summary, self.scheduler.missed)

    def _on_overrun(self, o: Overrun) -> None:
        kind = "missed tick" if o.missed else "overrun"
        why = classify_overrun(
            o.work_ns, o.cpu_ns, o.cpu_wall_ns, o.phase_ns, o.phase_p50_ns, self.plant.dt_ns,
            o.lateness_ns,
        )  # fmt: skip
        phases = ""
        if o.phase_ns:
            phases = "; phases " + ", ".join(
                f"{n} {w / 1e3:.0f}" for n, w in zip(PHASES, o.phase_ns, strict=True)
            )
            if o.phase_p50_ns:
                phases += f" µs (phase mix 0x{o.mix:x}, its medians "
                phases += "/".join(f"{w / 1e3:.0f}" for w in o.phase_p50_ns) + ")"
            else:
                phases += " µs"
        self.recorder.event(
            o.deadline_ns,
            LogLevel.WARNING,
            f"{kind}: tick {o.tick} woke {o.lateness_ns / 1e3:.0f} µs late and "
            f"worked {o.work_ns / 1e3:.0f} µs{_on_cpu(o)} (period "
            f"{self.plant.dt_ns / 1e3:.0f} µs){phases}{_after(o)}; class {why}",
            name="scheduler",
            publish_time_ns=self.clock.wall_ns(),
        )

    def run(self, duration_s: float | None = None) -> TickSummary:
        end = None if duration_s is None else round(duration_s * NS_PER_S)
        return self.scheduler.run(end)

    def stop(self) -> None:
        self.scheduler.stop()

    def endpoints(self) -> Endpoints:
        return Endpoints({dev.name: dev.endpoint() for dev in self.devices})

    def close(self) -> None:
        """Close every device, the last opened first."""
        for dev in reversed(self.devices):
            dev.close()


def write_endpoints(path: Path, endpoints: dict[str, Any], *, group: int | None = None) -> None:
    """Write the endpoints JSON atomically (a client polling for it never reads half), mode
    0600 — 0640 for ``group`` — and never through a link planted at its name."""
    from hilbridge.errors import HilbridgeError
    from hilbridge.runtime.run_dir import write_private

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_private(path, (json.dumps(endpoints, indent=2) + "\n").encode(), group=group)
    except OSError as exc:
        raise HilbridgeError(f"{path}: cannot write the endpoints file: {exc.strerror}") from None


def _after(o: Overrun) -> str:
    """What the loop did between the tick before and this one (its lateness includes it)."""
    if not o.after:
        return ""
    what = "the second's statistics rolled" if o.after == "roll" else "a gc pass"
    return f"; after {what} ({o.after_ns / 1e3:.0f} µs)"


def _on_cpu(o: Overrun) -> str:
    """How much of an overrun tick's wall time (from before its wait's spin) its thread was
    running."""
    if o.cpu_ns < 0 or o.cpu_wall_ns <= 0:
        return ""
    off = o.cpu_wall_ns - o.cpu_ns
    span = f"{o.cpu_ns / 1e3:.0f} µs of {o.cpu_wall_ns / 1e3:.0f} µs on the CPU"
    if off > o.cpu_wall_ns // 2:
        return f", {span}: descheduled for {off / 1e3:.0f} µs"
    return f", {span}"
