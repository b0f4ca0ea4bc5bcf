"""One physics step and everything the log and the sensors see of it — the same code for
``hilbridge sim`` (a mission as fast as possible) and the emulator's tick (real time, the fast
clock, or in lockstep with an autopilot), so that the batch and the live run cannot drift apart.

A step, at model time t_k (DESIGN.md's data flow, below the devices):

1. the plant integrates from t_k to t_k+1 with the thrust command in force (a scenario's
   thruster faults already applied to it by :meth:`PhysicsStep.command`); a contact of the hull
   with a wall, the floor or the seabed starting or ending goes to ``/events``;
2. the truth at t_k goes to ``/truth/state`` (every ``truth_every``-th step) and the pose to
   ``/truth/pose`` (at ``pose_rate_hz``);
3. every sensor whose deadline has come is sampled from that truth; a scenario's sensor faults
   act on the readings; each reading is logged to ``/sensors/<name>`` (and its extra forms), and
   the readings that devices asked for are returned to the caller, who hands them on.

Publish time: the wall clock when one is given (the emulator: when the data crossed), else the
log time (a batch run has no wall time worth logging).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

from hilbridge.devices.base import Sink
from hilbridge.events import log_contact_events
from hilbridge.log.deferred import writer
from hilbridge.log.scene import DEFAULT_POSE_RATE_HZ, WORLD_FRAME, log_scene
from hilbridge.log.schemas import POSE_SCHEMA_NAME, STATE_SCHEMA_NAME
from hilbridge.log.topics import POSE_TOPIC, STATE_TOPIC
from hilbridge.log.truth_format import pose_format, truth_format
from hilbridge.model.frames import quaternion_from_euler
from hilbridge.model.plant import Plant
from hilbridge.model.truth import Truth
from hilbridge.model.vehicle import Vehicle
from hilbridge.scenarios.timeline import FaultTimeline
from hilbridge.sensors.suite import Delivery, SensorSuite
from hilbridge.units import NS_PER_S

#: ``_new(Truth, fields)``: the named tuple made without its Python-level ``__new__``
_new = tuple.__new__


class PhysicsStep:
    """The plant, its sensors and their log (module docstring)."""

    def __init__(
        self,
        plant: Plant,
        sensors: SensorSuite,
        recorder: Sink,
        *,
        truth_every: int = 1,
        pose_rate_hz: float = DEFAULT_POSE_RATE_HZ,
        wall_ns: Callable[[], int] | None = None,
        faults: FaultTimeline | None = None,
        deliver: Iterable[str] = (),
    ) -> None:
        if truth_every < 1:
            raise ValueError(f"truth_every must be >= 1, got {truth_every}")
        self.plant = plant
        self.sensors = sensors
        self.recorder = recorder
        self.truth_every = truth_every
        self.faults = faults
        self._wall = wall_ns
        self.deliver_to(deliver)
        # the truth's and the pose's JSON formatted by the recorder process, if it can
        self._write_fmt = writer(recorder, "write_format")
        self._write = recorder.write
        #: a recorder process's write_format for the hot sensors' JSON too (the ADXL202 at
        #: every step); None for a sink that would format it here anyway
        self._write_form = (
            recorder.write_format  # type: ignore[attr-defined]
            if getattr(recorder, "formats_off_loop", False)
            else None
        )
        self._truth_ch = recorder.channel(STATE_TOPIC, STATE_SCHEMA_NAME)
        self._truth_fmt = truth_format(len(plant.names))
        self._sensor_ch = {
            topic: recorder.channel(topic, schema) for topic, schema in sensors.channels()
        }
        self._pose_every = (
            max(1, round(NS_PER_S / pose_rate_hz / plant.dt_ns)) if pose_rate_hz > 0 else 0
        )
        self._pose_ch = recorder.channel(POSE_TOPIC, POSE_SCHEMA_NAME) if self._pose_every else 0
        self._pose_fmt = pose_format(WORLD_FRAME)

    @classmethod
    def of(
        cls,
        vehicle: Vehicle,
        dt_ns: int,
        seed: int,
        recorder: Sink,
        *,
        stagger: bool = True,
        **kwargs: object,
    ) -> PhysicsStep:
        """The plant and the sensors of ``vehicle``, logged to ``recorder`` with the scene
        (the frames and the water's boundaries) at t = 0. ``stagger``: sensor i starts i
        steps late, so that sensors of equal rates do not all fall due in the same real-time
        tick (the emulator's; a batch run, which has no ticks to spread, starts them all at
        t = 0)."""
        plant = Plant(vehicle, dt_ns, seed)
        sensors = SensorSuite.from_profile(vehicle, seed, stagger_ns=dt_ns if stagger else 0)
        step = cls(plant, sensors, recorder, **kwargs)  # type: ignore[arg-type]
        log_scene(recorder, vehicle.environment.profile, step.wall())
        return step

    def deliver_to(self, names: Iterable[str]) -> None:
        """Return the readings of these sensors from each step (the devices subscribing)."""
        self.deliver = frozenset(names)
        # readings made as objects: those a device needs, and all of them when a scenario's
        # faults may act on them (the rest log their JSON the fast way)
        self.readings = frozenset(self.sensors.sensors) if self.faults else self.deliver

    def wall(self) -> int | None:
        """The publish time of what is logged now (None: the log time)."""
        return None if self._wall is None else self._wall()

    def command(self, command_n: Sequence[float]) -> tuple[float, ...]:
        """The thrust command for the next step (N per thruster), with a scenario's thruster
        faults (dead, weak, stuck thrusters) applied; returns it saturated."""
        faults = self.faults
        if faults is not None and faults.active:
            command_n = faults.command(self.plant.names, tuple(command_n))
        return self.plant.set_command(command_n)

    def __call__(self, t_ns: int, dt_ns: int | None = None) -> list[Delivery]:
        """Step the plant from ``t_ns`` (by ``dt_ns``, default its own step) and log what it
        and the sensors saw; the readings the devices asked for, in sampling order."""
        self.advance(t_ns, dt_ns)
        return self.observe(t_ns)

    def advance(self, t_ns: int, dt_ns: int | None = None) -> None:
        """The first half of a step (the emulator times the halves apart): the plant
        integrates from ``t_ns``."""
        plant, faults = self.plant, self.faults
        if faults is not None and faults.active:  # a scenario's current step or gust
            plant.current_offset = faults.current_offset(t_ns)
        plant.step(dt_ns)

    def observe(self, t_ns: int) -> list[Delivery]:
        """The second half: what the step from ``t_ns`` did, logged (contacts, truth, pose),
        and the sensors due sampled; the readings the devices asked for."""
        plant = self.plant
        wall = None if self._wall is None else self._wall()
        if plant.contact.events:  # a contact or proximity episode started or ended
            log_contact_events(self.recorder, plant.contact, wall)
        k = plant.k - 1
        s = plant.last_state
        nu_dot: tuple[float, ...] | None = None  # ν̇ at t_k: the record's, the sensors' too
        if k % self.truth_every == 0:
            nu_dot = plant.last_derivative[6:]
            self._write_fmt(
                self._truth_ch,
                t_ns,
                self._truth_fmt,
                (
                    t_ns / NS_PER_S,
                    *s,
                    *nu_dot,
                    *plant.last_thrust,
                    *plant.last_tau,
                    *plant.last_current,
                ),
                wall,
            )
        if self._pose_every and k % self._pose_every == 0:
            sec, nsec = divmod(t_ns, NS_PER_S)
            q = quaternion_from_euler(s[3], s[4], s[5])
            pose = (sec, nsec, s[0], s[1], s[2], *q)
            self._write_fmt(self._pose_ch, t_ns, self._pose_fmt, pose, wall)
        sensors = self.sensors
        if sensors.next_due_ns > t_ns:
            return []
        if not self.readings:  # _sample's first case, without its call (every step of a sim)
            sensors.sample_due(
                plant.last_truth(),
                self.readings,
                self._write,
                self._sensor_ch,
                wall,
                self._write_form,
            )
            return []
        # plant.last_truth() written in, with the record's ν̇ (no call, one slice fewer)
        truth: Truth = _new(
            Truth,
            (
                plant.last_t_ns,
                s[:6],
                s[6:],
                plant.last_derivative[6:] if nu_dot is None else nu_dot,
                plant.last_thrust,
                plant.command,
                plant.last_current,
            ),
        )
        faults = self.faults
        if faults is None or not faults.active:  # the emulator's usual step: no fault acting
            out = sensors.sample_hot(
                truth,
                self.readings,
                self.deliver,
                self._write,
                self._write_fmt,
                self._sensor_ch,
                wall,
            )
            if out is not None:
                return out
        return self._sample(truth, wall)

    def _sample(self, truth: Truth, wall: int | None) -> list[Delivery]:
        write, faults, deliver = self.recorder.write, self.faults, self.deliver
        if faults is not None and not faults.active:
            faults = None
        channels, sensors = self._sensor_ch, self.sensors
        if not self.readings:  # no reading needed as an object: all logged as JSON, in order
            sensors.sample_due(truth, self.readings, write, channels, wall)
            return []
        out: list[Delivery] = []
        # a Sample unpacked, not read field by field (an ADXL202 reading every step)
        for topic, t, data, name, reading in sensors.sample_due(truth, self.readings):
            if reading is None:  # nobody needs it as an object: its JSON, logged
                write(channels[topic], t, data, wall)
                continue
            if faults is not None:
                faulty = faults.reading(name, reading)
                if faulty is None:  # a sensor that has dropped out says nothing
                    continue
                reading = faulty
            form = getattr(reading, "json_form", None)
            if form is None:
                write(channels[topic], t, reading.to_json(), wall)
            else:  # the same bytes, formatted by the recorder process (the ADXL202's 1 kHz)
                fmt, values = form()
                self._write_fmt(channels[topic], t, fmt, values, wall)
            if name in sensors.with_extras:  # the sonar's LaserScan
                for extra, form in sensors.extras(name, reading):
                    write(channels[extra], t, form.to_json(), wall)
            if name in deliver:
                repeat = faults.repeats(name) if faults is not None else 1
                out.append((name, reading, repeat))
        return out

    def final(self, t_ns: int) -> None:
        """Log the state reached by the last step at ``t_ns`` (a batch run's last sample: no
        step follows it)."""
        plant = self.plant
        s, d = plant.state, plant.derivative_now()
        if self.sensors.next_due_ns <= t_ns:
            truth = Truth(
                t_ns, s[:6], s[6:], d[6:], plant.thrust, plant.command, plant.last_current
            )
            self._sample(truth, self.wall())
        self.recorder.write(
            self._truth_ch,
            t_ns,
            self._truth_fmt
            % (t_ns / NS_PER_S, *s, *d[6:], *plant.thrust, *plant.tau, *plant.last_current),
            self.wall(),
        )
        if self._pose_every and (plant.k % self._pose_every == 0):
            sec, nsec = divmod(t_ns, NS_PER_S)
            q = quaternion_from_euler(s[3], s[4], s[5])
            self.recorder.write(
                self._pose_ch,
                t_ns,
                self._pose_fmt % (sec, nsec, s[0], s[1], s[2], *q),
                self.wall(),
            )
