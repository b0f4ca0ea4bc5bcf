"""SensorSuite: rates on absolute deadlines, determinism, independence of streams, messages
that match their schemas, and a real MCAP round trip."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hilbridge.log.reader import open_log
from hilbridge.log.recorder import Recorder
from hilbridge.log.schemas import SCHEMAS
from hilbridge.model.environment import Environment
from hilbridge.model.truth import Truth
from hilbridge.model.vehicle import Vehicle
from hilbridge.profiles import load_environment_profile
from hilbridge.profiles.sensors import SensorsProfile
from hilbridge.sensors.base import Sensor
from hilbridge.sensors.suite import SensorSuite
from tests.sensors.helpers import schema_errors, truth

MS = 1_000_000


def with_sensors(vehicle: Vehicle, **changes: object) -> Vehicle:
    sensors = replace(vehicle.profile.sensors, **changes)  # type: ignore[arg-type]
    return Vehicle(replace(vehicle.profile, sensors=sensors), vehicle.environment)


def drive(
    suite: SensorSuite, seconds: float, dt_ns: int = MS, depth: float = 1.0
) -> list[tuple[str, int, bytes]]:
    """The sim loop's use: one integer test per step, a Truth only when something is due."""
    out = []
    for k in range(round(seconds * 1e9) // dt_ns + 1):
        t_ns = k * dt_ns
        if t_ns >= suite.next_due_ns:
            tr = truth(
                t_ns,
                position=(0.0, 0.0, depth),
                nu=(0.3, 0, 0, 0, 0, 0.05),
                thrust=(5.0, 5.0, 0.0, 0.0, 0.0, 0.0),
            )
            out += [(m.topic, m.t_ns, m.data) for m in suite.sample_due(tr)]
    return out


def by_topic(messages: list[tuple[str, int, bytes]]) -> dict[str, list[tuple[int, bytes]]]:
    out: dict[str, list[tuple[int, bytes]]] = {}
    for topic, t, data in messages:
        out.setdefault(topic, []).append((t, data))
    return out


def test_every_sensor_at_its_own_rate(vehicle: Vehicle) -> None:
    topics = by_topic(drive(SensorSuite.from_profile(vehicle, 0), 2.0))
    counts = {topic: len(msgs) for topic, msgs in topics.items()}
    assert counts == {
        "/sensors/adxl202": 2001,  # 1 kHz: T2 = 125 kΩ / 125 MΩ
        "/sensors/compass": 21,
        "/sensors/pressure": 21,
        "/sensors/dvl": 11,
        "/sensors/altimeter": 11,
        "/sensors/gps": 3,
        "/sensors/thrusters": 21,
        "/sensors/sonar": 61,  # a ping every 2 · 10 m / 1500 m/s + 20 ms
        "/sensors/sonar/scan": 61,  # its foxglove.LaserScan
    }
    for msgs in topics.values():
        times = [t for t, _ in msgs]
        assert times == [k * (times[1] - times[0]) for k in range(len(times))]


def test_deadlines_do_not_drift_at_a_rate_that_does_not_divide_the_step(vehicle: Vehicle) -> None:
    assert vehicle.profile.sensors.compass is not None
    compass = replace(vehicle.profile.sensors.compass, rate_hz=7.0)
    suite = SensorSuite.from_profile(with_sensors(vehicle, compass=compass), 0)
    times = [t for t, _ in by_topic(drive(suite, 10.0))["/sensors/compass"]]
    assert times == [k * 142_857_143 for k in range(70)]  # previous due + period, exactly


def test_a_coarse_physics_step_still_gives_every_reading(vehicle: Vehicle) -> None:
    suite = SensorSuite.from_profile(vehicle, 0)
    adxl = by_topic(drive(suite, 0.1, dt_ns=5 * MS))["/sensors/adxl202"]
    assert [t for t, _ in adxl] == [k * MS for k in range(101)]


def test_next_due_is_the_earliest_deadline(vehicle: Vehicle) -> None:
    suite = SensorSuite.from_profile(with_sensors(vehicle, adxl202=None, sonar=None), 0)
    assert suite.next_due_ns == 0
    assert len(suite.sample_due(truth(0))) == 6
    assert suite.next_due_ns == 100 * MS  # compass, pressure, thrusters at 10 Hz
    assert suite.sample_due(truth(99 * MS)) == []


def test_same_seed_same_readings_other_seed_other_noise(vehicle: Vehicle) -> None:
    a = drive(SensorSuite.from_profile(vehicle, 7), 0.5)
    assert a == drive(SensorSuite.from_profile(vehicle, 7), 0.5)
    b = by_topic(drive(SensorSuite.from_profile(vehicle, 8), 0.5))
    assert by_topic(a)["/sensors/adxl202"] != b["/sensors/adxl202"]


def test_adding_a_sensor_leaves_the_others_unchanged(vehicle: Vehicle) -> None:
    without = by_topic(drive(SensorSuite.from_profile(with_sensors(vehicle, dvl=None), 3), 1.0))
    with_dvl = by_topic(drive(SensorSuite.from_profile(vehicle, 3), 1.0))
    assert "/sensors/dvl" not in without and "/sensors/dvl" in with_dvl
    assert {t: m for t, m in with_dvl.items() if t != "/sensors/dvl"} == without


def test_disabled_and_absent_sensors(vehicle: Vehicle) -> None:
    assert vehicle.profile.sensors.gps is not None
    gps = replace(vehicle.profile.sensors.gps, enabled=False)
    suite = SensorSuite.from_profile(with_sensors(vehicle, gps=gps), 0)
    assert "gps" not in suite.sensors and len(suite.sensors) == 7
    bare = Vehicle(replace(vehicle.profile, sensors=SensorsProfile()), vehicle.environment)
    empty = SensorSuite.from_profile(bare, 0)
    assert empty.channels() == [] and empty.sample_due(truth(0)) == []
    assert empty.next_due_ns > 10**18


@pytest.mark.parametrize("depth", [0.0, 5.9])  # at the surface (GPS fix); at the floor (no lock)
def test_messages_match_their_schemas(vehicle: Vehicle, depth: float) -> None:
    suite = SensorSuite.from_profile(vehicle, 0)
    schemas = dict(suite.channels())
    messages = drive(suite, 1.0, depth=depth)
    seen: dict[str, bool] = {}
    for topic, _, data in messages:
        value = json.loads(data)
        assert schema_errors(value, SCHEMAS[schemas[topic]]) == [], topic
        for flag in ("fix", "bottom_lock", "valid"):
            if flag in value:
                seen[flag] = value[flag]
    assert seen == {"fix": depth == 0.0, "bottom_lock": depth == 0.0, "valid": depth == 0.0}


def test_the_site_comes_from_the_environment_profile(vehicle: Vehicle) -> None:
    coastal = load_environment_profile("coastal_current")
    sea = Vehicle(vehicle.profile, Environment.from_profile(coastal))
    suite = SensorSuite.from_profile(sea, 0, coastal)
    dvl = suite.sensors["dvl"].sample(truth(position=(0.0, 0.0, 1.0)), 0)
    assert dvl.altitude_m == pytest.approx(20.0 - 1.2, abs=0.1)  # type: ignore[attr-defined]
    with pytest.raises(ValueError, match="not the vehicle's water"):
        SensorSuite.from_profile(vehicle, 0, coastal)  # tank water, sea-water profile


def test_recorded_to_mcap_and_read_back(vehicle: Vehicle, tmp_path: Path) -> None:
    suite = SensorSuite.from_profile(vehicle, 0)
    out = tmp_path / "sensors.mcap"
    with Recorder(out) as rec:
        channels = {topic: rec.channel(topic, schema) for topic, schema in suite.channels()}
        for topic, t_ns, data in drive(suite, 0.5):
            rec.write(channels[topic], t_ns, data)
    log = open_log(out)
    messages = list(log.iter_messages(["/sensors/adxl202", "/sensors/compass"]))
    assert sum(m.topic == "/sensors/adxl202" for m in messages) == 501
    compass = [m.data for m in messages if m.topic == "/sensors/compass"]
    assert len(compass) == 6 and compass[0]["heading_reference"] == "true"


class _Ticker(Sensor[Any]):
    """A sensor that says when it was sampled: its name and the deadline."""

    schema_name = "hilbridge.sensors.Pressure"

    def __init__(self, name: str, period: int) -> None:
        self.name = name  # type: ignore[misc]
        self.period_ns = period

    def sample(self, truth: Truth, t_ns: int) -> Any:
        raise AssertionError("the JSON path is asked for")

    def sample_json(self, truth: Truth, t_ns: int) -> bytes:
        return b"%s@%d" % (self.name.encode(), t_ns)


@settings(max_examples=60, deadline=None)
@given(
    periods=st.lists(st.integers(1, 40), min_size=1, max_size=6),
    stagger=st.integers(0, 3),
    steps=st.lists(st.integers(1, 25), min_size=1, max_size=120),
)
def test_every_deadline_once_in_order_whatever_the_rates_and_steps(
    periods: list[int], stagger: int, steps: list[int]
) -> None:
    """Against the definition: at each call at t, every deadline start + k·period ≤ t not given
    yet, sensor by sensor (in the suite's order) and in time order within one; next_due_ns the
    earliest deadline left (the suite looks at only some sensors between calls)."""
    suite = SensorSuite([_Ticker(f"s{i}", p) for i, p in enumerate(periods)], 5, stagger)
    given_until = [5 + i * stagger for i in range(len(periods))]  # each one's next deadline
    t = 0
    for step in steps:
        t += step
        expected = []
        for i, p in enumerate(periods):
            while given_until[i] <= t:
                expected.append((f"/sensors/s{i}", given_until[i], b"s%d@%d" % (i, given_until[i])))
                given_until[i] += p
        got = [(s.topic, s.t_ns, s.data) for s in suite.sample_due(truth(t))]
        assert got == expected
        assert suite.next_due_ns == min(given_until)
