"""``hilbridge run``: bring up the bridge, print and write its endpoints, run until told to stop.

The run directory is claimed first (checked, locked for the run, cleaned of a killed run's
links: :mod:`hilbridge.runtime.run_dir`), before the recorder starts or any device opens.

SIGINT, SIGTERM and SIGHUP (the terminal closed) end the run cleanly: the loop stops after the
tick it is in, devices close (ptys and their symlinks removed), and the recorder process
finishes the MCAP file. After a SIGKILL the recorder process still finishes the file with
everything it was sent (the pipe closes); if it is killed too, everything up to its last chunk
flush — at most ``recording.flush_interval_s`` — stays readable.

If the recorder process dies, the run stops cleanly (or, with ``recording.on_recorder_death =
"continue"``, goes on unlogged, as the endpoint table says), the partial file is repaired, and
:func:`run` raises :class:`~hilbridge.errors.RecorderError` with the recorder's exit status and
stderr: the exit code is non-zero either way.
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, TextIO

from hilbridge import __version__
from hilbridge.devices.endpoints import Endpoints, FoxgloveEndpoint, Row
from hilbridge.errors import HilbridgeError, ProfileError, RecorderError
from hilbridge.log.inputs import attach_profiles
from hilbridge.log.schemas import LogLevel
from hilbridge.log.sink import RecorderLink
from hilbridge.mission import MissionPlan
from hilbridge.model.environment import Environment
from hilbridge.model.vehicle import Vehicle
from hilbridge.profiles import load_environment_profile, load_vehicle_profile
from hilbridge.profiles.bridge import BridgeProfile, load_bridge_profile
from hilbridge.profiles.defaults import DEFAULT_BRIDGE, DEFAULT_ENVIRONMENT, DEFAULT_VEHICLE
from hilbridge.profiles.environment import EnvironmentProfile
from hilbridge.runtime.affinity import (
    check_fifo,
    helper_preexec,
    pin_self,
    plan_placement,
    rt_throttle_warning,
    set_fifo,
    set_timer_slack,
)
from hilbridge.runtime.bridge import Helpers, Parts, build, side_inputs
from hilbridge.runtime.clock import Clock, Wait, make_clock, resolve_wait
from hilbridge.runtime.emulator import ThrustSource, write_endpoints
from hilbridge.runtime.lockstep import LockstepScheduler
from hilbridge.runtime.run_dir import RunDir, resolve_group
from hilbridge.runtime.signals import STOP_SIGNALS, signal_name, stop_signals
from hilbridge.runtime.stats import TickSummary
from hilbridge.scenarios.profile import ScenarioProfile
from hilbridge.timing.spec import TimingSpec
from hilbridge.transports.mavlink import load_signing_key
from hilbridge.units import NS_PER_S

__all__ = ["STOP_SIGNALS", "RunOptions", "endpoint_rows", "format_table", "run"]

OnReady = Callable[[dict[str, Any]], None]


@dataclass(frozen=True)
class RunOptions:
    vehicle: str = DEFAULT_VEHICLE
    bridge: str = DEFAULT_BRIDGE
    environment: str = DEFAULT_ENVIRONMENT
    out: str = "run.mcap"
    duration_s: float | None = None
    endpoints: str | None = None
    clock: str = "realtime"
    #: how the real-time clock waits: "hybrid" or "sleep" (None: $HILBRIDGE_WAIT, else hybrid)
    wait: str | None = None
    seed: int = 0
    run_dir: str | None = None
    #: SCHED_FIFO priority for the loop (0 = the normal scheduler)
    rt_priority: int = 0
    #: a loaded timing spec: its [ticks] limits are checked every second of the run
    timing_spec: TimingSpec | None = None
    #: a loaded fault scenario, or None
    scenario: ScenarioProfile | None = None
    #: a mission profile (shipped name or path) whose thrust replaces the controller's
    mission: str | None = None
    #: the thrust set of a stepped mission (default: its default_set)
    mission_set: str | None = None
    #: serve the run to Foxglove on this "HOST:PORT" (hilbridge.log.live), or None
    foxglove: str | None = None
    #: a group given access to the ptys (default: the bridge profile's bridge.pty_group)
    pty_group: str | None = None
    #: MAVLink 2 signing key file (default: the profile's mavlink.signing_key_file)
    mavlink_key: str | None = None
    #: "stop" or "continue" when the recorder dies (default: recording.on_recorder_death)
    on_recorder_death: Literal["stop", "continue"] | None = None
    #: present the bridge profile's camera, if it has one on (False: ``--no-camera``)
    camera: bool = True


def endpoint_rows(endpoints: dict[str, Any]) -> list[Row]:
    """(device, transport, where, format) for the table ``hilbridge run`` prints, from an
    ``endpoints.json`` object."""
    return Endpoints.from_json(endpoints).rows()


def format_table(rows: list[Row]) -> str:
    head = ("device", "transport", "connect to", "format")
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(4)]
    lines = [
        "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()
        for r in [head, *rows]
    ]
    return "\n".join(lines)


@dataclass(frozen=True)
class _Setup:
    """What is loaded and checked before the run directory is claimed."""

    vehicle: Vehicle
    env_profile: EnvironmentProfile
    bridge: BridgeProfile
    plan: MissionPlan | None
    duration_s: float | None
    mavlink_key: bytes | None
    on_recorder_death: Literal["stop", "continue"]
    group: int | None
    #: kind → the loaded profiles the run starts with, stored in its log (hilbridge.log.inputs)
    profiles: dict[str, Any]
    #: the real-time clock's wait (--wait, else $HILBRIDGE_WAIT, else hybrid)
    wait: Wait = "hybrid"


def run(
    opts: RunOptions,
    out: TextIO = sys.stdout,
    on_ready: OnReady | None = None,
    err: TextIO = sys.stderr,
) -> TickSummary:
    """Run the bridge; returns the run's tick statistics. The endpoint table and the end
    summary go to ``out``; warnings as the run goes (a busy run dir taken over, the live
    timing check, a dead recorder) to ``err``."""
    current: list[_Run] = []  # the run, once it exists: a signal stops its loop

    def stop() -> None:
        if current:
            current[0].stop()

    # from the first step on, a stop signal is noted and the start-up ends at its next step:
    # whatever it opened is closed again and the run exits cleanly (nothing left behind)
    with stop_signals(stop) as signals:
        setup = _load(opts)
        run_dir = Path(opts.run_dir).expanduser() if opts.run_dir else setup.bridge.run_dir()
        # checked and locked before anything in it is touched, before the recorder starts
        with RunDir.claim(run_dir, setup.bridge.link_names(), group=setup.group) as claimed:
            if claimed.note:
                print(f"hilbridge run: {claimed.note}", file=err, flush=True)
            current.append(_Run(opts, setup, claimed, out, err, signals))
            return current[0].run(on_ready)


def _load(opts: RunOptions) -> _Setup:
    """Every profile and option, checked before anything opens (a bad mission, key or group
    fails here)."""
    try:
        wait = resolve_wait(opts.wait)
    except ValueError as exc:
        raise HilbridgeError(str(exc)) from None
    env_profile = load_environment_profile(opts.environment)
    vehicle = Vehicle(load_vehicle_profile(opts.vehicle), Environment.from_profile(env_profile))
    bridge = load_bridge_profile(opts.bridge)
    if not opts.camera:
        bridge = bridge.without_camera()
    plan = mission = None
    if opts.mission:
        from hilbridge.mission import build_plan
        from hilbridge.profiles.mission import load_mission_profile

        mission = load_mission_profile(opts.mission)
        plan = build_plan(mission, vehicle.thrusters, variant=opts.mission_set)
    duration_s = opts.duration_s
    if duration_s is None and plan is not None:
        duration_s = plan.duration_ns / NS_PER_S  # a mission run ends with its mission
    group_name = opts.pty_group if opts.pty_group is not None else bridge.bridge.pty_group
    return _Setup(
        vehicle,
        env_profile,
        bridge,
        plan,
        duration_s,
        _signing_key(opts, bridge),
        opts.on_recorder_death or bridge.recording.on_recorder_death,
        resolve_group(group_name) if group_name else None,
        {
            "vehicle": vehicle.profile,
            "environment": env_profile,
            "bridge": bridge,
            "mission": mission,
            "scenario": opts.scenario,
            "timing": opts.timing_spec,
        },
        wait,
    )


def _signing_key(opts: RunOptions, bridge: BridgeProfile) -> bytes | None:
    """The MAVLink signing key, from --mavlink-key or the profile; refused if others can
    read it (the error names where it was given)."""
    if opts.mavlink_key:
        path: Path | None = Path(opts.mavlink_key).expanduser()
        origin, where = "--mavlink-key", ""
    else:
        path, origin, where = bridge.signing_key_path(), bridge.source, "mavlink.signing_key_file"
    if path is None:
        return None
    if not bridge.mavlink.enabled:
        raise ProfileError(origin, where, "a signing key is given but mavlink.enabled = false")
    try:
        return load_signing_key(path)
    except ValueError as exc:
        raise ProfileError(origin, where, str(exc)) from None


def _remove(path: str) -> None:
    """Remove the log of a run that did not start; an error here (a read-only mount refuses
    even to unlink a missing file) is not the one to show."""
    with contextlib.suppress(OSError):
        Path(path).unlink(missing_ok=True)


class _Run:
    """One run on a claimed run directory: start the recorder, build, announce, loop, and
    always finish (devices closed, endpoints removed, the log finished)."""

    def __init__(
        self,
        opts: RunOptions,
        setup: _Setup,
        claimed: RunDir,
        out: TextIO,
        err: TextIO,
        signals: list[int],
    ) -> None:
        self.opts, self.setup, self.claimed, self.out, self.err = opts, setup, claimed, out, err
        #: the stop signals received so far (runtime.signals.stop_signals fills it)
        self.signals = signals
        #: (why, model time) when the recorder process was found dead
        self.recorder_death: list[tuple[str, int]] = []
        self.parts: Parts | None = None
        self.clock: Clock = make_clock(opts.clock, setup.wait)
        self.endpoints_path = (
            Path(opts.endpoints) if opts.endpoints else claimed.path / "endpoints.json"
        )
        self._wrote_endpoints = False
        #: the CPUs of the recorder and the other helpers (None: anywhere; a fast clock)
        self.helper_cpus: frozenset[int] | None = None
        #: the recorder's side inputs, written by helper processes (the camera's worker)
        self.side_inputs = side_inputs(setup.vehicle, setup.bridge)

    def run(self, on_ready: OnReady | None) -> TickSummary:
        if self.opts.rt_priority:
            check_fifo(self.opts.rt_priority)  # refused before the recorder creates the log
            if self.opts.clock == "realtime" and (
                note := rt_throttle_warning(self.opts.rt_priority, self.setup.wait)
            ):
                print(f"hilbridge run: {note}", file=self.err, flush=True)
        recorder = self._start_recorder()
        announced = False
        try:
            parts = self.parts = self._build(recorder)
            endpoints = self._announce(recorder, parts)
            announced = True
            if on_ready is not None:
                on_ready(endpoints)
            summary = self._loop(recorder, parts)
        finally:
            self._finish(recorder)
            if not announced:  # a run that could not start leaves no (empty) log behind
                _remove(self.opts.out)
        if self.recorder_death:
            raise self._recorder_died(recorder)
        return summary

    def _wait_entry(self) -> dict[str, str]:
        """``{"wait": ...}`` for a real-time run's metadata (a fast clock does not wait)."""
        return {"wait": self.setup.wait} if self.opts.clock == "realtime" else {}

    # --- the steps ---------------------------------------------------------------------

    def _start_recorder(self) -> RecorderLink:
        """The recorder process (off the loop's CPU), then the loop's own placement."""
        opts, setup = self.opts, self.setup
        metadata = {
            "run": {
                "command": "run",
                "hilbridge_version": __version__,
                "vehicle": setup.vehicle.profile.source,
                "environment": setup.env_profile.source,
                "bridge": setup.bridge.source,
                "seed": str(opts.seed),
                "clock": opts.clock,
                **self._wait_entry(),
                "run_dir": str(self.claimed.path),
            }
        }
        placement = plan_placement() if opts.clock == "realtime" else None
        self.helper_cpus = placement.helper_cpus if placement else None
        recorder = RecorderLink(
            opts.out,
            metadata=metadata,
            flush_interval_s=setup.bridge.recording.flush_interval_s,
            compression=setup.bridge.recording.compression,
            preexec_fn=helper_preexec(self.helper_cpus),
            foxglove=opts.foxglove,
            on_failure=self._recorder_failed,
            side_inputs=self.side_inputs,
        )
        attach_profiles(recorder, setup.profiles)  # once, before the first message
        try:
            if placement is not None:
                pin_self(placement.loop_cpus)
                set_timer_slack()
            if opts.rt_priority:
                set_fifo(opts.rt_priority)
        except BaseException:
            recorder.close()
            _remove(opts.out)  # the run did not start: no log
            raise
        return recorder

    def _build(self, recorder: RecorderLink) -> Parts:
        """Every device, opened; a mission's thrust in place of the controller's."""
        opts, setup = self.opts, self.setup
        parts = build(
            setup.vehicle,
            setup.bridge,
            recorder,
            self.clock,
            seed=opts.seed,
            run_dir=self.claimed.path,
            scenario=opts.scenario,
            pty_group=self.claimed.group,
            mavlink_key=setup.mavlink_key,
            helpers=Helpers(
                helper_preexec(self.helper_cpus),
                {name: recorder.side_input_fd(name) for name in self.side_inputs},
            ),
        )
        for name in self.side_inputs:  # the helpers hold their own copies now
            recorder.release_side_input(name)
        if setup.plan is not None:
            from hilbridge.runtime.mission_source import MissionThrust

            mission = MissionThrust(setup.plan, recorder, self.clock.wall_ns)
            parts.emulator.thrust_source = ThrustSource(mission.command)
        for note in parts.notes:
            print(f"hilbridge run: {note}", file=self.err, flush=True)
            recorder.event(0, LogLevel.WARNING, f"run: {note}", publish_time_ns=self._wall())
        return parts

    def _announce(self, recorder: RecorderLink, parts: Parts) -> dict[str, Any]:
        """endpoints.json, the endpoint table, and the endpoints in the log."""
        opts, setup = self.opts, self.setup
        recorder.wait_started()  # from the moment the endpoints appear, a kill leaves a log
        live = recorder.live
        endpoints = Endpoints(
            parts.emulator.endpoints().devices,
            FoxgloveEndpoint.from_json(live) if live is not None else None,
            {
                "mcap": str(Path(opts.out).resolve()),
                "run_dir": str(self.claimed.path),
                "clock": opts.clock,
                **self._wait_entry(),
                "pid": os.getpid(),
                "on_recorder_death": setup.on_recorder_death,
            },
        )
        document = endpoints.to_json()
        write_endpoints(self.endpoints_path, document, group=self.claimed.group)
        self._wrote_endpoints = True
        print(format_table(endpoints.rows()), file=self.out)
        for line in endpoints.exposure():
            print(line, file=self.out)
        unlogged = ""
        if setup.on_recorder_death == "continue":
            unlogged = (
                " (if the recorder dies, the run goes on unlogged: recording.on_recorder_death"
                ' = "continue")'
            )
        print(
            f"endpoints: {self.endpoints_path}\nlog: {Path(opts.out).resolve()}{unlogged}",
            file=self.out,
            flush=True,
        )
        self._announce_autopilot(recorder, endpoints)
        recorder.add_metadata("endpoints", {"json": json.dumps(document)})
        recorder.pump()  # to the recorder now: a replay of even a killed run finds its devices
        return document

    def _announce_autopilot(self, recorder: RecorderLink, endpoints: Endpoints) -> None:
        """With an autopilot link: the autopilot's command line to start against this run."""
        from hilbridge.autopilot.commands import autopilot_command

        setup = self.setup
        command = autopilot_command(setup.bridge, setup.vehicle, setup.env_profile, endpoints)
        if command is None:
            return
        print(
            f"autopilot: the loop waits for {command.who} (lockstep: model time moves only "
            f"with its frames); start it with:\n  {command.text()}",
            file=self.out,
        )
        for note in command.notes:
            print(f"autopilot: {note}", file=self.out)
        recorder.add_metadata("autopilot", {"command": command.text(), "who": command.who})

    def _loop(self, recorder: RecorderLink, parts: Parts) -> TickSummary:
        """The run itself, with its per-second checks, until its end, a signal or the
        recorder's death."""
        emulator = parts.emulator
        if self._stopping():  # a signal (or the recorder's death) during start-up
            # after the endpoints are out (a client may have seen them): said like one in the loop
            summary = emulator.scheduler.stats.run_summary()
            self._stopped(recorder, parts, summary)
            return summary

        def check_recorder(t_ns: int, summary: TickSummary, missed: int) -> None:
            recorder.check()  # a recorder that dies between writes is noticed within a second

        emulator.second_hooks.append(check_recorder)
        if self.opts.timing_spec is not None:
            emulator.second_hooks.append(self._timing_check(recorder, self.opts.timing_spec))
        recorder.event(0, LogLevel.INFO, "run: started", publish_time_ns=self._wall())
        plan = self.setup.plan
        if plan is not None:
            recorder.event(
                0,
                LogLevel.INFO,
                f"run: thrust from mission {plan.name} {plan.variant}".rstrip()
                + f" ({plan.duration_ns / NS_PER_S:.3f} s); the thruster controller's setpoints "
                "are not applied",
                publish_time_ns=self._wall(),
            )
        summary = emulator.run(self.setup.duration_s)
        self._stopped(recorder, parts, summary)
        return summary

    def _finish(self, recorder: RecorderLink) -> None:
        """Devices closed (their links removed), endpoints.json removed, the log finished —
        each even if the one before failed."""
        try:
            if self.parts is not None:
                self.parts.emulator.close()
            if self._wrote_endpoints:  # only a run that wrote it removes it
                self.endpoints_path.unlink(missing_ok=True)
        finally:
            recorder.close()

    # --- helpers -----------------------------------------------------------------------

    def _wall(self) -> int:
        return self.clock.wall_ns()

    def stop(self) -> None:
        """End the loop after the tick it is in (a start-up not yet looping ends before it)."""
        if self.parts is not None:
            self.parts.emulator.stop()

    def _stopping(self) -> bool:
        return bool(self.signals) or (
            bool(self.recorder_death) and self.setup.on_recorder_death == "stop"
        )

    def _stopped(self, recorder: RecorderLink, parts: Parts, summary: TickSummary) -> None:
        if self.signals:
            why = f"signal {signal_name(self.signals[0])}"
        elif self.recorder_death and self.setup.on_recorder_death == "stop":
            why = "the recorder died"
        else:
            why = "duration reached"
        t_end = parts.emulator.plant.t_ns
        counters = {d.name: d.counters() for d in parts.devices}
        recorder.event(
            t_end,
            LogLevel.INFO,
            f"run: stopped ({why}); counters: {json.dumps(counters)}",
            publish_time_ns=self._wall(),
        )
        scheduler = parts.emulator.scheduler
        if isinstance(scheduler, LockstepScheduler):
            how = (
                f"{summary.ticks} autopilot frames, work p99 {summary.work_p99_ns / 1e3:.1f} µs, "
                f"{scheduler.waited_s:.1f} s waiting for the autopilot"
            )
        else:
            how = (
                f"{summary.ticks} ticks, {summary.overruns} overruns, lateness p99 "
                f"{summary.lateness_p99_ns / 1e3:.1f} µs, "
                f"max {summary.lateness_max_ns / 1e3:.1f} µs"
            )
        print(f"stopped ({why}) at t = {t_end / NS_PER_S:.3f} s: {how}", file=self.out, flush=True)

    def _timing_check(
        self, recorder: RecorderLink, spec: TimingSpec
    ) -> Callable[[int, TickSummary, int], None]:
        """The spec's [ticks] limits, checked at every second of the run."""
        from hilbridge.timing.live import LiveTicksCheck

        live = LiveTicksCheck(spec.ticks)

        def check_second(t_ns: int, summary: TickSummary, missed: int) -> None:
            for problem in live.check(t_ns, summary, missed):
                recorder.event(
                    t_ns, LogLevel.WARNING, problem, name="timing", publish_time_ns=self._wall()
                )
                print(problem, file=self.err, flush=True)

        return check_second

    def _recorder_failed(self, why: str) -> None:
        parts = self.parts
        t_ns = parts.emulator.plant.t_ns if parts is not None else 0
        self.recorder_death.append((why, t_ns))
        if self.setup.on_recorder_death == "continue":
            what = 'the run goes on without a log (recording.on_recorder_death = "continue")'
        else:
            what = "stopping the run"
        at = f"t = {t_ns / NS_PER_S:.3f} s"
        print(f"hilbridge run: {self.opts.out}: {why} at {at}; {what}", file=self.err, flush=True)
        if self.setup.on_recorder_death == "stop":
            self.stop()

    def _recorder_died(self, recorder: RecorderLink) -> RecorderError:
        why, t_ns = self.recorder_death[0]
        how = (
            "the run went on unlogged to its end"
            if self.setup.on_recorder_death == "continue"
            else "the run stopped"
        )
        at = f"t = {t_ns / NS_PER_S:.3f} s"
        return RecorderError(f"{self.opts.out}: {why} at {at}; {how}; {recorder.repair_summary()}")
