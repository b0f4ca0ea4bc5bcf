"""Batch simulation: a mission on a vehicle, as fast as possible, logged to MCAP.

Each step is the emulator's own (:class:`hilbridge.runtime.step.PhysicsStep`: the same plant,
sensors and log), driven by the mission instead of devices. It runs the unrolled model
(:mod:`hilbridge.model.fast`) at a fixed step and writes the
ground truth of every step (or every ``truth_every``-th) to ``/truth/state``, every sensor's
readings at its own rate to ``/sensors/<name>`` (:mod:`hilbridge.sensors`), the pose to
``/truth/pose`` (``foxglove.PoseInFrame``, for MCAP viewers, with ``/tf`` and
``/scene/boundaries`` once: :mod:`hilbridge.log.scene`), each mission segment to
``/mission/command`` and notable moments to ``/events`` (``foxglove.Log``): among them each
start and end of a contact of the hull with a wall, the floor or the seabed, and of a
proximity warning (:mod:`hilbridge.model.contact`). A run with a contact ends with a warning
naming the first: the mission would leave the tank (or go through the seabed).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from hilbridge.devices.base import Sink
from hilbridge.log.scene import DEFAULT_POSE_RATE_HZ
from hilbridge.log.schemas import COMMAND_SCHEMA_NAME, LogLevel
from hilbridge.log.topics import COMMAND_TOPIC
from hilbridge.mission import MissionCursor, MissionPlan, log_command_change, seconds_to_ns
from hilbridge.model.contact import ContactEvent
from hilbridge.model.vehicle import Vehicle
from hilbridge.runtime.step import PhysicsStep
from hilbridge.units import NS_PER_S

#: uncompressed bytes per MCAP chunk, inline or in the recorder process: the same chunks, so
#: the same file, either way
CHUNK_SIZE = 1 << 20
#: bytes the loop may hold for the recorder process before it waits for the pipe
MAX_BACKLOG = 4 << 20

#: steps between two pumps of the recorder (a power of two: a mask test in the loop)
PUMP_EVERY = 1024
_PUMP_MASK = PUMP_EVERY - 1

Progress = Callable[[float, float, float], None]  # (fraction done, model time s, steps/s)


@dataclass(frozen=True)
class SimResult:
    steps: int
    duration_s: float
    wall_s: float
    final_eta: tuple[float, ...]
    final_nu: tuple[float, ...]
    #: the first contact of the hull with a boundary (None: the mission stayed in the water)
    first_contact: ContactEvent | None = None
    #: how many contact episodes there were
    contacts: int = 0

    @property
    def steps_per_s(self) -> float:
        return self.steps / self.wall_s if self.wall_s > 0 else math.inf

    def bounds_warning(self) -> str | None:
        """One line naming the first contact, or None without one."""
        c = self.first_contact
        if c is None:
            return None
        more = f" ({self.contacts} contacts in all)" if self.contacts > 1 else ""
        return (
            f"the mission leaves the water's bounds: the hull hit the {c.boundary} at "
            f"t = {c.t_ns / NS_PER_S:.3f} s{more}"
        )


def _fly(
    step: PhysicsStep,
    plan: MissionPlan,
    recorder: Sink,
    n_steps: int,
    dt_ns: int,
    progress: Progress | None,
    stop: Callable[[], bool] | None = None,
) -> int:
    """``n_steps`` steps of the plan's thrust commands, then the state the last one reached;
    the steps flown (fewer if ``stop()`` said so, asked at each pump: every 1024 steps)."""
    names = plan.thruster_names
    command_ch = recorder.channel(COMMAND_TOPIC, COMMAND_SCHEMA_NAME)
    cursor = MissionCursor(plan)

    def commands(t_ns: int) -> None:
        for index, segment in cursor.advance(t_ns):
            command = step.command(segment.command_n if segment is not None else cursor.command_n)
            log_command_change(recorder, command_ch, t_ns, index, segment, command, names)

    # the step's two halves called as PhysicsStep.__call__ calls them (one frame less a step);
    # without a scenario's faults its first half is the plant's step alone: called directly
    advance, observe = step.advance, step.observe
    plant_step = step.plant.step if step.faults is None else None
    # a recorder process's link ships each PUMP_EVERY steps' records in one batch (and waits
    # there while its pipe is full); an inline recorder's pump does nothing
    pump = recorder.pump
    wall0 = last_report = time.perf_counter()
    for k in range(n_steps):
        t_ns = k * dt_ns
        if t_ns >= cursor.next_change_ns:
            commands(t_ns)
        if plant_step is not None:
            plant_step()
        else:
            advance(t_ns)
        observe(t_ns)
        if not k & _PUMP_MASK:
            pump()
            if stop is not None and stop():  # a signal: end here, the log finished cleanly
                n_steps = k + 1
                break
        if progress is not None and k % 4096 == 0:
            now = time.perf_counter()
            if now - last_report >= 1.0:
                last_report = now
                progress(k / n_steps, t_ns / NS_PER_S, k / (now - wall0))
    end_ns = n_steps * dt_ns
    if end_ns >= cursor.next_change_ns:  # a change at the very end (a mission's last stop)
        commands(end_ns)
    step.final(end_ns)  # the state the last step reached: no step after it
    pump()
    return n_steps


def open_log(path: str, metadata: Mapping[str, Mapping[str, str]], *, process: bool = False) -> Any:
    """The recorder ``hilbridge sim`` writes ``path`` with (a context manager).

    By default the :class:`~hilbridge.log.recorder.Recorder` in this process. ``process=True``
    (``--log-process``): a recorder process (:class:`~hilbridge.log.sink.RecorderLink`), the
    loop only shipping raw records, the JSON, compression and writing on another core. It is
    lossless (the loop waits while the pipe is full: the fast clock outruns any writer) and
    ends chunks by size alone, as the inline Recorder does, so that both write the same file.
    If the recorder process dies, the next pump raises
    :class:`~hilbridge.errors.RecorderError` saying how (its exit status and stderr). A
    killed sim (even SIGKILL) closes the pipe; the recorder then finishes the file with what
    it was sent. The loop is pinned to the last allowed CPU and the recorder process to the
    others, as ``hilbridge run`` places them (:func:`hilbridge.runtime.affinity.plan_placement`):
    left to the scheduler, the two swap cores and the loop's thread needs 42 us of CPU a step
    against 30 us pinned (the 41 s experiment, ``benchmarks/bench_sweep.py --seconds 41``:
    0.28x the fast path's steps/s unpinned, 0.39x pinned, 0.29x inline). It is not the default
    yet: with the other core busy (a sweep's workers) it was slower than inline (0.18x against
    0.29x, measured unpinned). A process allowed a single core (``taskset``, a cgroup)
    writes inline either way: a recorder sharing the loop's only core would only add its
    work to the loop's.
    """
    import os

    from hilbridge.errors import RecorderError
    from hilbridge.log.recorder import Recorder
    from hilbridge.log.sink import RecorderLink

    if not process or len(os.sched_getaffinity(0)) < 2:
        return Recorder(path, metadata=metadata, chunk_size=CHUNK_SIZE)

    from hilbridge.runtime.affinity import helper_preexec, pin_self, plan_placement

    def died(why: str) -> None:
        raise RecorderError(f"{path}: {why}")

    placement = plan_placement()  # two CPUs at least: checked above
    link = RecorderLink(
        path,
        metadata=metadata,
        flush_interval_s=math.inf,
        max_backlog=MAX_BACKLOG,
        chunk_size=CHUNK_SIZE,
        on_failure=died,
        lossless=True,
        # the recorder keeps up with the loop (lossless: the loop waits for it): not niced
        preexec_fn=helper_preexec(placement.helper_cpus, nice=0) if placement else None,
    )
    if placement is not None:
        pin_self(placement.loop_cpus)
    return link


def simulate(
    vehicle: Vehicle,
    plan: MissionPlan,
    recorder: Sink,
    *,
    dt_s: float = 1e-3,
    seed: int = 0,
    duration_s: float | None = None,
    truth_every: int = 1,
    pose_rate_hz: float = DEFAULT_POSE_RATE_HZ,
    progress: Progress | None = None,
    stop: Callable[[], bool] | None = None,
) -> SimResult:
    """Run ``plan`` from rest at the origin for ``duration_s`` (default: the mission's length).

    ``stop()``, asked every 1024 steps, ends the run early (``hilbridge sim``'s signals: SIGINT,
    SIGTERM, SIGHUP are handled, not raised, so that no record is cut in half); the result
    and the log then cover the steps flown."""
    if dt_s <= 0:
        raise ValueError(f"dt must be > 0 s, got {dt_s}")
    if truth_every < 1:
        raise ValueError(f"truth_every must be >= 1, got {truth_every}")
    dt_ns = seconds_to_ns(dt_s)
    end_ns = plan.duration_ns if duration_s is None else seconds_to_ns(duration_s)
    n_steps = -(-end_ns // dt_ns)
    variant = f" {plan.variant}" if plan.variant else ""
    recorder.event(
        0,
        LogLevel.INFO,
        f"sim: {plan.name}{variant} on "
        f"{vehicle.profile.vehicle.name}, dt {dt_ns / NS_PER_S} s, seed {seed}",
    )
    step = PhysicsStep.of(
        vehicle,
        dt_ns,
        seed,
        recorder,
        stagger=False,  # no real-time ticks to spread the sensors over: all start at t = 0
        truth_every=truth_every,
        pose_rate_hz=pose_rate_hz,
    )
    plant = step.plant
    wall0 = time.perf_counter()
    planned = n_steps
    n_steps = _fly(step, plan, recorder, n_steps, dt_ns, progress, stop)
    contact = plant.contact
    wall = time.perf_counter() - wall0
    result = SimResult(
        n_steps,
        n_steps * plant.dt_s,
        wall,
        plant.state[:6],
        plant.state[6:],
        contact.first_contact,
        contact.contacts,
    )
    end_ns = n_steps * dt_ns
    warning = result.bounds_warning()
    if warning is not None:
        recorder.event(end_ns, LogLevel.WARNING, f"sim: {warning}", name="contact")
    if n_steps < planned:
        recorder.event(end_ns, LogLevel.WARNING, f"sim: stopped after {n_steps} of {planned} steps")
    else:
        recorder.event(end_ns, LogLevel.INFO, f"sim: done, {n_steps} steps")
    return result
