"""Every enabled sensor of a vehicle, each at its own rate on integer-ns absolute deadlines.

Each sensor's next deadline is its previous one plus its period (never "now + period"), so
rates never drift. The simulation loop compares one integer, :attr:`SensorSuite.next_due_ns`,
with its time each step and builds a :class:`Truth` only when something is due; a call then
looks at the sensors due soonest (at every step the ADXL202 alone) and at the others only once
one of them can be due. A reading is
stamped with its deadline and made from the latest truth, at most one physics step later; a
sensor faster than the physics step gets one reading per deadline all the same, so its rate
and its filters stay right.

A sensor may give each reading a second form on a topic of its own: its class lists
``extra_channels`` = ((suffix, schema name), …) and ``extra_readings(reading)`` returns them in
that order, logged on ``/sensors/<name>/<suffix>`` at the reading's time (the sonar's
``foxglove.LaserScan`` for MCAP viewers). Only the reading itself goes to the sensor's devices.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numpy as np

import hilbridge.log.sensor_schemas  # noqa: F401  (registers the /sensors/* schemas)
from hilbridge.log.topics import sensor_topic
from hilbridge.model.truth import Truth
from hilbridge.model.vehicle import Vehicle
from hilbridge.profiles.environment import EnvironmentProfile
from hilbridge.seeding import stream
from hilbridge.sensors.adxl202 import Adxl202
from hilbridge.sensors.altimeter import Altimeter
from hilbridge.sensors.base import Reading, Sensor, Site
from hilbridge.sensors.compass import Compass
from hilbridge.sensors.dvl import Dvl
from hilbridge.sensors.gps import Gps
from hilbridge.sensors.imu import Imu
from hilbridge.sensors.pressure import PressureSensor
from hilbridge.sensors.sonar import Sonar
from hilbridge.sensors.thrusters import ThrusterFeedback

#: next_due_ns of a suite with no sensors
NEVER_NS = 2**63 - 1

Factory = Callable[[Any, Site, np.random.Generator, Vehicle], Sensor[Reading]]

#: sensor name → how to build it from its profile section
FACTORIES: dict[str, Factory] = {
    "adxl202": lambda p, site, rng, v: Adxl202(p, site, rng),
    "compass": lambda p, site, rng, v: Compass(p, site, rng),
    "pressure": lambda p, site, rng, v: PressureSensor(p, site, rng),
    "dvl": lambda p, site, rng, v: Dvl(p, site, rng),
    "altimeter": lambda p, site, rng, v: Altimeter(p, site, rng),
    "gps": lambda p, site, rng, v: Gps(p, site, rng),
    "thrusters": lambda p, site, rng, v: ThrusterFeedback(p, site, rng, v.thrusters),
    "sonar": lambda p, site, rng, v: Sonar(p, site, rng),
    "imu": lambda p, site, rng, v: Imu(p, site, rng),
}


def stream_name(sensor_name: str) -> str:
    """The name of a sensor's random stream: ``sensor.<name>``."""
    return f"sensor.{sensor_name}"


class _Slot:
    __slots__ = (
        "due_ns",
        "extra_names",
        "extra_readings",
        "extra_schemas",
        "extra_topics",
        "name",
        "period_ns",
        "sample_form",
        "sample_formed",
        "sample_json",
        "sensor",
        "topic",
    )

    def __init__(self, sensor: Sensor[Reading], start_ns: int) -> None:
        self.sensor = sensor
        self.name = sensor.name
        self.sample_json = sensor.sample_json  # bound once: this runs at 1 kHz
        #: (format, values) of the same JSON, for a recorder process to format (the ADXL202)
        self.sample_form: Callable[[Truth, int], tuple[str, tuple[Any, ...]]] | None = getattr(
            sensor, "sample_form", None
        )
        #: the reading and its json_form() in one call (the ADXL202: SensorSuite.sample_hot)
        self.sample_formed: Callable[[Truth, int], tuple[Any, str, tuple[Any, ...]]] | None = (
            getattr(sensor, "sample_formed", None)
        )
        self.topic = sensor_topic(sensor.name)
        self.period_ns = sensor.period_ns
        self.due_ns = start_ns
        extra = sensor.extra_channels
        #: "<name>/<suffix>" of each extra channel, and its schema
        self.extra_names = tuple(f"{sensor.name}/{suffix}" for suffix, _ in extra)
        self.extra_topics = tuple(sensor_topic(name) for name in self.extra_names)
        self.extra_schemas = tuple(schema for _, schema in extra)
        #: None for a sensor without extra channels (the usual, fast path)
        self.extra_readings: Callable[[Any], Sequence[Reading]] | None = (
            sensor.extra_readings if extra else None
        )


class Sample(NamedTuple):
    """One reading due: where it is logged and when, and either its JSON or the reading."""

    topic: str
    t_ns: int
    #: the message (JSON), or None when the caller asked for the reading itself
    data: bytes | None
    #: the sensor's name
    name: str
    #: the reading, when the caller asked for it (see :meth:`SensorSuite.sample_due`)
    reading: Reading | None


#: A reading for the devices that subscribe to its sensor: (sensor name, reading, repeat), to
#: hand over ``repeat`` times (a scenario's ``sensor.wrong_rate`` above 1 makes a sensor talk
#: too fast; else 1). A plain tuple, unpacked by its taker: one is made on the tick for every
#: reading a device takes (the ADXL202's at every step), and a named tuple's
#: ``tuple.__new__`` and deallocation cost some 900 instructions more
Delivery = tuple[str, Reading, int]


#: ``_new(Sample, fields)`` is ``Sample(*fields)`` without the named tuple's Python-level
#: ``__new__`` (one a reading, a thousand a second)
_new = tuple.__new__


class SensorSuite:
    """The sensors of one run. Pure: no I/O, no clock."""

    def __init__(
        self, sensors: Sequence[Sensor[Reading]], start_ns: int = 0, stagger_ns: int = 0
    ) -> None:
        names = [s.name for s in sensors]
        if len(set(names)) != len(names):
            raise ValueError(f"sensor names must be unique, got {names}")
        self.sensors: dict[str, Sensor[Reading]] = {s.name: s for s in sensors}
        # stagger: sensor i starts i·stagger_ns late, so that sensors of equal rates do not all
        # fall due in the same real-time tick (the bridge staggers by one physics step)
        self._slots = [_Slot(s, start_ns + i * stagger_ns) for i, s in enumerate(sensors)]
        self._with_extras = {s.sensor.name: s for s in self._slots if s.extra_readings}
        #: the sensors that have extra forms (see :meth:`extras`)
        self.with_extras = frozenset(self._with_extras)
        #: the earliest deadline of any sensor (no sensors: never)
        self.next_due_ns: int = start_ns if sensors else NEVER_NS
        # the slots due soonest after the last look at all of them, and the earliest deadline
        # of the others: a call before it looks at the hot few only (at every physics step the
        # ADXL202, not the seven sensors at tens of Hz). None hot, and the first call looks.
        self._hot: list[_Slot] = []
        #: no hot slot has extra forms (the batch path's shortcut in sample_due applies)
        self._hot_json = False
        self._cold_due_ns = start_ns

    @classmethod
    def from_profile(
        cls,
        vehicle: Vehicle,
        seed: int,
        environment: EnvironmentProfile | None = None,
        *,
        start_ns: int = 0,
        stagger_ns: int = 0,
    ) -> SensorSuite:
        """The enabled sensors of ``vehicle.profile.sensors``, each with its own random stream
        ``stream(seed, "sensor.<name>")``. ``environment`` gives the site (magnetic field,
        air pressure, seabed, geodetic origin); by default the profile defaults (Adelaide)."""
        site = Site.of(vehicle.environment, environment or vehicle.environment.profile)
        sensors = [
            FACTORIES[name](section, site, stream(seed, stream_name(name)), vehicle)
            for name, section in vehicle.profile.sensors.enabled().items()
        ]
        return cls(sensors, start_ns, stagger_ns)

    def channels(self) -> list[tuple[str, str]]:
        """(topic, schema name) of every sensor and of its extra channels, to register with
        the recorder."""
        out: list[tuple[str, str]] = []
        for slot in self._slots:
            out.append((slot.topic, slot.sensor.schema_name))
            out += zip(slot.extra_topics, slot.extra_schemas, strict=True)
        return out

    def sample_due(
        self,
        truth: Truth,
        readings: frozenset[str] = frozenset(),
        write: Callable[[int, int, bytes, int | None], None] | None = None,
        channels: dict[str, int] | None = None,
        wall: int | None = None,
        write_form: Callable[[int, int, str, tuple[Any, ...], int | None], None] | None = None,
    ) -> list[Sample]:
        """Every reading due at or before ``truth.t_ns``, sensor by sensor, in deadline order
        within a sensor, as :class:`Sample` records.

        A sensor named in ``readings`` (its devices need the reading itself, or a scenario's
        fault may change it) gives its reading, ``data`` None: the caller logs
        ``reading.to_json()`` after what it does to it, and makes its extra forms
        (:meth:`extras`). Every other sensor gives its JSON (its fast path: no reading object
        where the sensor can skip it), its extra forms as samples of their own.

        With ``write`` (a sink's ``write``) and ``channels`` (topic → channel id), that JSON is
        written at once, ``write(channels[topic], t_ns, data, wall)``, instead of returned
        (a batch run's path: no Sample made, no list walked again); only readings come back.
        With ``write_form`` too (a recorder process's ``write_format``), a hot sensor that
        offers its JSON as (format, values) hands those over instead, formatted by the
        recorder into the same bytes.
        """
        t = truth.t_ns
        cold_due = self._cold_due_ns
        if t < cold_due and self._hot_json and write is not None and not readings:
            # a batch run's usual step: only the hot slots (the ADXL202) can be due, as JSON
            earliest = cold_due
            for slot in self._hot:
                due = slot.due_ns
                if due <= t:
                    period, sample_form = slot.period_ns, slot.sample_form
                    channel = channels[slot.topic]  # type: ignore[index]
                    if write_form is not None and sample_form is not None:
                        while due <= t:
                            fmt, values = sample_form(truth, due)
                            write_form(channel, due, fmt, values, wall)
                            due += period
                    else:
                        sample_json = slot.sample_json
                        while due <= t:
                            write(channel, due, sample_json(truth, due), wall)
                            due += period
                    slot.due_ns = due
                if due < earliest:
                    earliest = due
            self.next_due_ns = earliest
            return []
        every = t >= cold_due  # a cold slot may be due: look at all of them
        out: list[Sample] = []
        new = _new
        earliest = NEVER_NS
        for slot in self._slots if every else self._hot:
            due = slot.due_ns
            if due <= t:
                topic, period, name = slot.topic, slot.period_ns, slot.name
                extra = slot.extra_readings
                if name in readings:
                    sample = slot.sensor.sample
                    while due <= t:
                        out.append(new(Sample, (topic, due, None, name, sample(truth, due))))
                        due += period
                elif extra is None:
                    sample_json = slot.sample_json
                    if write is not None:
                        channel = channels[topic]  # type: ignore[index]
                        while due <= t:
                            write(channel, due, sample_json(truth, due), wall)
                            due += period
                    else:
                        while due <= t:
                            data = sample_json(truth, due)
                            out.append(new(Sample, (topic, due, data, name, None)))
                            due += period
                else:
                    sample = slot.sensor.sample
                    while due <= t:
                        reading = sample(truth, due)
                        forms = [
                            (topic, reading),
                            *zip(slot.extra_topics, extra(reading), strict=True),
                        ]
                        if write is not None:
                            for t2, r in forms:
                                write(channels[t2], due, r.to_json(), wall)  # type: ignore[index]
                        else:
                            for t2, r in forms:
                                out.append(new(Sample, (t2, due, r.to_json(), name, None)))
                        due += period
                slot.due_ns = due
            if due < earliest:
                earliest = due
        if every:  # hot: the slots due first from now; the others wait until the earliest
            self._hot = [slot for slot in self._slots if slot.due_ns == earliest]
            self._hot_json = all(slot.extra_readings is None for slot in self._hot)
            cold = [slot.due_ns for slot in self._slots if slot.due_ns != earliest]
            self._cold_due_ns = min(cold, default=NEVER_NS)
        elif self._cold_due_ns < earliest:
            earliest = self._cold_due_ns
        self.next_due_ns = earliest
        return out

    def sample_hot(
        self,
        truth: Truth,
        readings: frozenset[str],
        deliver: frozenset[str],
        write: Callable[[int, int, bytes, int | None], None],
        write_fmt: Callable[[int, int, str, tuple[Any, ...], int | None], None],
        channels: dict[str, int],
        wall: int | None,
    ) -> list[Delivery] | None:
        """:meth:`sample_due` and the caller's logging of its readings in one, for the
        emulator's usual step: only the hot sensors can be due (at every step the ADXL202)
        and none has extra forms; None when that is not so (call :meth:`sample_due`). The
        caller has no fault acting on readings now.

        A sensor in ``readings`` gives its reading, logged at once (its ``json_form()``
        through ``write_fmt``, a sensor that offers ``sample_form``, both from one call of
        its ``sample_formed`` if it has one; else ``to_json()`` through ``write``) and, if in
        ``deliver``, returned as a :data:`Delivery`; any other logs its JSON. The same
        writes, in the same order, as :meth:`sample_due` and the caller's walk of its
        samples: no :class:`Sample` made, no list walked again."""
        t = truth.t_ns
        cold_due = self._cold_due_ns
        if t >= cold_due or not self._hot_json:
            return None
        out: list[Delivery] = []
        earliest = cold_due
        for slot in self._hot:
            due = slot.due_ns
            if due <= t:
                period, name = slot.period_ns, slot.name
                channel = channels[slot.topic]
                if name not in readings:
                    sample_json = slot.sample_json
                    while due <= t:
                        write(channel, due, sample_json(truth, due), wall)
                        due += period
                elif slot.sample_formed is not None:  # the ADXL202 at every step: one call
                    sample_formed, wanted = slot.sample_formed, name in deliver
                    while due <= t:
                        reading, fmt, values = sample_formed(truth, due)
                        write_fmt(channel, due, fmt, values, wall)  # json_form's, as below
                        if wanted:
                            out.append((name, reading, 1))
                        due += period
                else:
                    sample, formed, wanted = slot.sensor.sample, slot.sample_form, name in deliver
                    while due <= t:
                        reading = sample(truth, due)
                        if formed is None:
                            write(channel, due, reading.to_json(), wall)
                        else:  # the same bytes, formatted by the recorder process
                            fmt, values = reading.json_form()  # type: ignore[attr-defined]
                            write_fmt(channel, due, fmt, values, wall)
                        if wanted:
                            out.append((name, reading, 1))
                        due += period
                slot.due_ns = due
            if due < earliest:
                earliest = due
        self.next_due_ns = earliest
        return out

    def extras(self, name: str, reading: Reading) -> list[tuple[str, Reading]]:
        """(topic, form) of each extra form of sensor ``name``'s ``reading`` (no device
        subscribes to them); [] for most sensors."""
        slot = self._with_extras.get(name)
        if slot is None or slot.extra_readings is None:
            return []
        return list(zip(slot.extra_topics, slot.extra_readings(reading), strict=True))
