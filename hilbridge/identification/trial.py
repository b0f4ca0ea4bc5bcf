"""One log read into what identification needs: the thrust commands and the measurements.

Sources (``--source``):

* ``truth`` — ``/truth/state`` of ``hilbridge sim`` or ``run``: η, ν, ν̇ and the produced thrust;
* ``sensor`` — the emulator's sensor models as logged beside it: ``/sensors/dvl`` (velocity over
  ground), ``/sensors/pressure`` (depth), ``/sensors/compass`` (heading, pitch, roll),
  ``/sensors/adxl202`` (specific force along x and y), ``/sensors/imu`` where the vehicle has
  one (its rates: a vehicle with a gyro);
* ``onboard`` — the onboard side's own log (``firmware_stubs.excite_runner``): ``/onboard/dvl``,
  ``/onboard/pressure``, ``/onboard/compass``, ``/onboard/accel``, on the onboard clock.

Commands come from ``/onboard/command`` (onboard: the thrust per thruster it sent, by name, or by
CAN thruster number for ``step_experiment``'s logs), else ``/mission/command`` (``sim``, ``run
--mission``), else the ``THRUSTER_<n>_SETPOINT`` frames on ``/bus/can/rx`` (``run``), each held
until the next. A trial starts from rest: identify assumes the vehicle still before its first
command, and takes its attitude and depth then from the compass and the pressure sensor.

**The vehicle's clock.** The onboard log times everything on the onboard computer's clock. On
the real vehicle the physics runs on that clock too; under ``hilbridge run`` it runs on model
time, which falls behind the wall clock when the host is overloaded (ticks run late, then catch
up), and an identification on the onboard clock would see time stretched where it fell behind.
The ADXL202's counter board is the vehicle's clock: record ``seq`` is taken at model time
seq·T2. From the arrival of each record the map onboard time → vehicle time is built (the
lower envelope of arrival − seq·T2 over 50 ms, queueing only delays a record), and every
onboard time — commands, compass, DVL, pressure — is put on it. On real hardware the map is
the identity up to the counter's crystal. A serial sensor samples at a fixed rate of its own,
and the time of its sentence's first byte, as read, scatters by the reader's own scheduling
(tens of milliseconds on a busy host: at 0.5 rad/s, 20 ms is 0.6° of heading, six times the
compass's noise); its samples are put back on their rate's grid (a straight-line fit of time
against sample number, the outliers out), which keeps the phase and loses the scatter.

The accelerometer's 1 kHz samples are averaged over 10 ms (the fit does not need 1 kHz, and the
mean of ten samples has a third of the noise); the truth is taken at 50 Hz.
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

from hilbridge.errors import AnalysisError
from hilbridge.identification.measurement import (
    AccelChannel,
    Channel,
    CompassChannel,
    DepthChannel,
    DvlChannel,
    GyroChannel,
    TruthChannel,
    wrap,
)
from hilbridge.identification.simulate import Commands
from hilbridge.log.reader import open_log
from hilbridge.log.topics import (
    CAN_RX_TOPIC,
    COMMAND_TOPIC,
    ONBOARD_ACCEL_TOPIC,
    ONBOARD_COMMAND_TOPIC,
    ONBOARD_COMPASS_TOPIC,
    ONBOARD_DVL_TOPIC,
    ONBOARD_PREFIX,
    ONBOARD_PRESSURE_TOPIC,
    STATE_TOPIC,
    sensor_topic,
)
from hilbridge.model.frames import Array
from hilbridge.model.vehicle import Vehicle
from hilbridge.sensors.adxl202 import BANDWIDTH_UF_HZ, noise_sigma_g
from hilbridge.sensors.base import Site
from hilbridge.sensors.mounting import mount_rotation
from hilbridge.units import NS_PER_S, STANDARD_GRAVITY_M_S2

SOURCES: Final = ("truth", "sensor", "onboard")
TRUTH_RATE_HZ: Final = 50.0
ACCEL_BIN_S: Final = 0.01
#: the rest before the first command over which the initial attitude and depth are taken (s)
REST_WINDOW_S: Final = 1.0

#: the window of the vehicle clock's lower envelope (s)
CLOCK_WINDOW_S: Final = 0.05
#: a fixed-rate sensor's grid is put on this percentile of its samples' lateness
LATE_FLOOR_PERCENTILE: Final = 2.0

_SETPOINT = re.compile(r"THRUSTER_(\d+)_SETPOINT")
_DEG = math.pi / 180.0


@dataclass(frozen=True)
class Series:
    """One channel's samples: times (s), values (n, k) and the nominal noise per component."""

    channel: Channel
    t: Array
    y: Array
    sigma: Array

    def __len__(self) -> int:
        return len(self.t)


@dataclass(frozen=True)
class TruthSamples:
    """The model's own state at every logged step (the ``truth`` source only)."""

    t: Array
    x: Array
    nu_dot: Array
    thrust: Array


@dataclass(frozen=True)
class Trial:
    log: str
    source: str
    commands: Commands
    series: tuple[Series, ...]
    #: the span identified (s): from the first command (at rest) to the last sample
    t0: float
    t1: float
    #: the state at t0: at rest, with the attitude and depth measured then
    x0: Array
    truth: TruthSamples | None = None

    def channel(self, name: str) -> Series | None:
        return next((s for s in self.series if s.channel.name == name), None)


def _mount(orientation_deg: tuple[float, float, float]) -> tuple[Any, ...]:
    return tuple(tuple(row) for row in mount_rotation(orientation_deg))


def sensor_channels(vehicle: Vehicle) -> dict[str, Channel]:
    """The measurement model of every sensor of the vehicle profile that identify uses."""
    sensors = vehicle.profile.sensors
    env = vehicle.environment
    site = Site.of(env, env.profile)
    g = env.gravity_m_s2
    out: dict[str, Channel] = {}
    if sensors.dvl is not None and sensors.dvl.enabled:
        d = sensors.dvl
        out["dvl"] = DvlChannel(
            "dvl", ("dvl x", "dvl y", "dvl z"), (False,) * 3, 0.0, d.position_m,
            _mount(d.orientation_deg),
        )  # fmt: skip
    if sensors.pressure is not None and sensors.pressure.enabled:
        out["depth"] = DepthChannel("depth", ("depth",), (False,), 0.0, sensors.pressure.position_m)
    if sensors.compass is not None and sensors.compass.enabled:
        c = sensors.compass
        decl = site.magnetic_field.declination_deg if c.heading_reference == "true" else 0.0
        out["compass"] = CompassChannel(
            "compass", ("heading", "pitch", "roll"), (True, True, True), 0.0, c.position_m,
            _mount(c.orientation_deg), site.magnetic_field_ned_ut(), c.hard_iron_ut,
            math.radians(decl), g,
        )  # fmt: skip
    if sensors.adxl202 is not None and sensors.adxl202.enabled:
        a = sensors.adxl202
        # a first-order filter delays what it passes by its time constant 1/(2π f_-3dB)
        delay = 1.0 / (2.0 * math.pi * BANDWIDTH_UF_HZ / a.c_x_uf)
        out["accel"] = AccelChannel(
            "accel", ("accel x", "accel y"), (False, False), delay, a.position_m,
            _mount(a.orientation_deg), (0, 1), g,
        )  # fmt: skip
    if sensors.imu is not None and sensors.imu.enabled:
        out["gyro"] = GyroChannel(
            "gyro", ("gyro x", "gyro y", "gyro z"), (False,) * 3, 0.0,
            _mount(sensors.imu.orientation_deg),
        )  # fmt: skip
    return out


def _sigmas(vehicle: Vehicle) -> dict[str, Array]:
    """Nominal noise of each channel's components, from the sensor profiles (datasheets)."""
    s = vehicle.profile.sensors
    rho_g = vehicle.environment.density_kg_m3 * vehicle.environment.gravity_m_s2
    out: dict[str, Array] = {}
    if s.dvl is not None:
        out["dvl"] = np.full(3, s.dvl.noise_constant_m_s + s.dvl.noise_fraction * 0.3 + 3e-4)
    if s.pressure is not None:
        out["depth"] = np.array([math.hypot(s.pressure.sigma_pa, s.pressure.resolution_pa) / rho_g])
    if s.compass is not None:
        c = s.compass
        out["compass"] = np.radians(
            [c.heading_sigma_tilted_deg, c.inclinometer_sigma_deg, c.inclinometer_sigma_deg]
        )
    if s.adxl202 is not None:
        a = s.adxl202
        sigma = noise_sigma_g(a.noise_density_ug_rthz, BANDWIDTH_UF_HZ / a.c_x_uf)
        out["accel"] = np.full(2, 0.5 * sigma * STANDARD_GRAVITY_M_S2)
    if s.imu is not None:
        out["gyro"] = np.full(3, math.radians(s.imu.gyro_noise_density_dps_rthz) * 10.0)
    return out


# --- reading ---------------------------------------------------------------------------------


def _topics(path: str) -> set[str]:
    return {t for t, s in open_log(path).summary().topics.items() if s.message_count}


def _read_all(path: str, topics: set[str]) -> dict[str, list[dict[str, Any]]]:
    out: dict[str, list[dict[str, Any]]] = {t: [] for t in topics}
    for m in open_log(path).iter_messages(topics):
        out[m.topic].append(m.data)
    return out


def _field(path: str, topic: str, fn: Callable[[], Any]) -> Any:
    try:
        return fn()
    except (KeyError, IndexError, TypeError, ValueError) as exc:
        raise AnalysisError(f"{path}: {topic}: a message lacks a field: {exc}") from exc


def _commands(
    path: str,
    data: dict[str, list[dict[str, Any]]],
    vehicle: Vehicle,
    meta: dict[str, Any],
    zero_if_none: bool = False,
) -> Commands:
    bank = vehicle.thrusters
    n = bank.count
    rows: list[tuple[float, Array]] = []
    if data.get(ONBOARD_COMMAND_TOPIC):
        numbers = json.loads(meta.get("onboard", {}).get("thrusters", "null") or "null")
        # (time, thruster index, thrust): a command sets the thrusters it names, each from its
        # own frame's time where the log has them (``sent_s``), and zeroes the others
        events: list[tuple[float, int, float]] = []
        for d in data[ONBOARD_COMMAND_TOPIC]:

            def changes(d: dict[str, Any] = d) -> list[tuple[float, int, float]]:
                t = float(d["t"])
                names = d.get("thruster_names")
                values = [float(v) for v in d["thrust_n"]]
                if names:
                    index = [bank.index(name) for name in names]
                elif numbers:
                    index = [int(k) - 1 for k in numbers]
                else:
                    raise KeyError("thruster_names (or the metadata's thruster numbers)")
                if len(index) != len(values):
                    raise ValueError(f"{len(values)} thrust values for {len(index)} thrusters")
                sent = d.get("sent_s")
                times = [t] * len(index) if sent is None else [float(v) for v in sent]
                if len(times) != len(index):
                    raise ValueError(f"sent_s has {len(times)} times for {len(index)} thrusters")
                named = set(index)
                return [(t, k, 0.0) for k in range(n) if k not in named] + list(
                    zip(times, index, values, strict=True)
                )

            events += _field(path, ONBOARD_COMMAND_TOPIC, changes)
        events.sort(key=lambda e: e[0])
        cmd = np.zeros(n)
        for t, k, v in events:
            cmd = cmd.copy()
            cmd[k] = v
            if rows and rows[-1][0] == t:
                rows[-1] = (t, cmd)
            else:
                rows.append((t, cmd))
    elif data.get(COMMAND_TOPIC):
        for d in data[COMMAND_TOPIC]:

            def one(d: dict[str, Any] = d) -> tuple[float, Array]:
                cmd = np.asarray(d["thrust_command"], dtype=float)
                if len(cmd) != n:
                    raise ValueError(f"{len(cmd)} thrusters, the vehicle has {n}")
                return float(d["t"]), cmd

            rows.append(_field(path, COMMAND_TOPIC, one))
    elif data.get(CAN_RX_TOPIC):
        cmd = np.zeros(n)
        for d in data[CAN_RX_TOPIC]:
            match = _SETPOINT.fullmatch(str(d.get("name", "")))
            if not match or d.get("error"):
                continue
            k = int(match.group(1)) - 1
            if not 0 <= k < n:
                continue
            sig = d.get("signals") or {}

            def value(sig: dict[str, Any] = sig) -> float:
                if int(sig.get("Mode", 0)) == 1:
                    return bank.model.thrust_at_level(int(sig["SpeedLevel"]))
                return float(sig["Thrust"])

            cmd = cmd.copy()
            cmd[k] = _field(path, CAN_RX_TOPIC, value)
            rows.append((float(d["t"]), cmd))
    if not rows and zero_if_none:
        # a run in which no client sent a command is still a run (compare: zero force)
        starts = [float(v[0]["t"]) for v in data.values() if v and "t" in v[0]]
        rows.append((min(starts, default=0.0), np.zeros(n)))
    if not rows:
        raise AnalysisError(
            f"{path}: no thrust commands ({ONBOARD_COMMAND_TOPIC}, {COMMAND_TOPIC} or "
            f"THRUSTER_<n>_SETPOINT frames on {CAN_RX_TOPIC})"
        )
    rows.sort(key=lambda r: r[0])
    return Commands(np.array([r[0] for r in rows]), np.array([r[1] for r in rows]))


def _bins(t: Array, y: Array, width: float) -> tuple[Array, Array]:
    """Means over consecutive bins of ``width`` seconds (bins with under half their samples
    dropped)."""
    if len(t) == 0:
        return t, y
    k = np.floor((t - t[0]) / width).astype(int)
    edges = np.flatnonzero(np.diff(k)) + 1
    starts = np.concatenate([[0], edges])
    counts = np.diff(np.concatenate([starts, [len(t)]]))
    tm = np.add.reduceat(t, starts) / counts
    ym = np.add.reduceat(y, starts, axis=0) / counts[:, None]
    full = counts >= 0.5 * np.max(counts)
    return tm[full], ym[full]


_SENSOR_TOPICS = {
    "sensor": {
        "dvl": sensor_topic("dvl"),
        "depth": sensor_topic("pressure"),
        "compass": sensor_topic("compass"),
        "accel": sensor_topic("adxl202"),
        "gyro": sensor_topic("imu"),
    },
    "onboard": {
        "dvl": ONBOARD_DVL_TOPIC,
        "depth": ONBOARD_PRESSURE_TOPIC,
        "compass": ONBOARD_COMPASS_TOPIC,
        "accel": ONBOARD_ACCEL_TOPIC,
    },
}


def _samples(source: str, name: str, d: dict[str, Any]) -> list[float] | None:
    """One message's values for a channel (None: no valid measurement in it)."""
    if name == "dvl":
        v = d.get("velocity_m_s")
        return None if v is None else [float(c) for c in v]
    if name == "depth":
        return [float(d["depth_m"])]
    if name == "compass":
        if source == "sensor" and d.get("inclinometer_out_of_range"):
            return None
        if source == "onboard" and not d.get("valid", True):
            return None
        if d.get("heading_deg") is None or d.get("pitch_deg") is None:
            return None
        return [float(d["heading_deg"]) * _DEG, float(d["pitch_deg"]) * _DEG,
                float(d["roll_deg"]) * _DEG]  # fmt: skip
    if name == "accel":
        if source == "onboard":
            return [float(d["accel_x"]), float(d["accel_y"])]
        return [float(c) for c in d["accel"]]
    if name == "gyro":
        return [float(c) for c in d["gyro_rad_s"]]
    raise AssertionError(name)


def _timed_samples(source: str, name: str, d: dict[str, Any]) -> tuple[float, list[float]] | None:
    """The message's time (s) and its values for a channel, or None."""
    values = _samples(source, name, d)
    return None if values is None else (float(d["t"]), values)


def read_trial(
    path: str | os.PathLike[str],
    source: str,
    vehicle: Vehicle,
    *,
    use: tuple[str, ...] = (),
    zero_if_none: bool = False,
) -> Trial:
    """Read one log for ``source``; ``vehicle`` (the prior) gives the thruster order and the
    sensors' mountings and noise. ``use``: only these channels (default every one found).
    ``zero_if_none``: a log without thrust commands has zero thrust throughout (a comparison),
    instead of an AnalysisError (an identification needs commands)."""
    p = os.fspath(path)
    if source not in SOURCES:
        raise AnalysisError(f"unknown source {source!r}; one of {', '.join(SOURCES)}")
    present = _topics(p)
    reader = open_log(p)
    meta = reader.metadata()
    wanted = {ONBOARD_COMMAND_TOPIC, COMMAND_TOPIC, CAN_RX_TOPIC} & present
    if source == "truth":
        if STATE_TOPIC not in present:
            raise AnalysisError(f"{p}: no {STATE_TOPIC}: not a hilbridge sim or run log")
        wanted.add(STATE_TOPIC)
    else:
        wanted |= set(_SENSOR_TOPICS[source].values()) & present
    data = _read_all(p, wanted)
    if ONBOARD_COMMAND_TOPIC in data and source != "onboard":
        data.pop(ONBOARD_COMMAND_TOPIC)
    if source == "onboard":
        _onto_vehicle_clock(data, vehicle)
    commands = _commands(p, data, vehicle, meta, zero_if_none)
    t0 = float(commands.t[0])
    if source == "truth":
        return _truth_trial(p, data[STATE_TOPIC], commands, t0)
    models = sensor_channels(vehicle)
    sigmas = _sigmas(vehicle)
    series: list[Series] = []
    for name, topic in _SENSOR_TOPICS[source].items():
        if name not in models or topic not in data or (use and name not in use):
            continue
        rows = []
        for d in data[topic]:
            values = _field(p, topic, partial(_timed_samples, source, name, d))
            if values is not None:
                rows.append(values)
        if len(rows) < 3:
            continue
        t = np.array([r[0] for r in rows])
        y = np.array([r[1] for r in rows])
        order = np.argsort(t, kind="stable")
        t, y = t[order], y[order]
        if name == "compass":
            y[:, 0] = np.unwrap(y[:, 0])
        if name == "accel":
            t, y = _bins(t, y, ACCEL_BIN_S)
        series.append(Series(models[name], t, y, sigmas[name]))
    if not series:
        raise AnalysisError(
            f"{p}: no measurements for source {source!r} (looked for "
            + ", ".join(_SENSOR_TOPICS[source].values())
            + ")"
        )
    t1 = min(float(s.t[-1]) for s in series)
    x0 = _rest_state(series, t0)
    kept = tuple(
        Series(s.channel, s.t[m], s.y[m], s.sigma)
        for s in series
        if np.count_nonzero(m := (s.t >= t0) & (s.t <= t1)) >= 3
    )
    return Trial(p, source, commands, kept, t0, t1, x0)


def _truth_trial(path: str, rows: list[dict[str, Any]], commands: Commands, t0: float) -> Trial:
    def arrays() -> tuple[Array, Array, Array, Array]:
        t = np.array([d["t"] for d in rows], dtype=float)
        x = np.array([d["eta"] + d["nu"] for d in rows], dtype=float)
        nd = np.array([d["nu_dot"] for d in rows], dtype=float)
        th = np.array([d["thrust"] for d in rows], dtype=float)
        return t, x, nd, th

    t, x, nu_dot, thrust = _field(path, STATE_TOPIC, arrays)
    if len(t) < 10:
        raise AnalysisError(f"{path}: {STATE_TOPIC}: {len(t)} messages, need at least 10")
    every = max(1, round(1.0 / TRUTH_RATE_HZ / float(np.median(np.diff(t)))))
    inside = t >= t0
    ts, xs = t[inside][::every], x[inside][::every]
    nu = TruthChannel("nu", ("u", "v", "w", "p", "q", "r"), (False,) * 6, 0.0, tuple(range(6, 12)))
    pose = TruthChannel("pose", ("z", "phi", "theta", "psi"), (False, True, True, True), 0.0,
                        (2, 3, 4, 5))  # fmt: skip
    series = (
        Series(nu, ts, xs[:, 6:12], np.full(6, 1e-4)),
        Series(pose, ts, xs[:, 2:6], np.full(4, 1e-4)),
    )
    k0 = int(np.searchsorted(t, t0))
    return Trial(
        path, "truth", commands, series, t0, float(t[-1]), x[min(k0, len(t) - 1)].copy(),
        TruthSamples(t, x, nu_dot, thrust),
    )  # fmt: skip


def _onto_vehicle_clock(data: dict[str, list[dict[str, Any]]], vehicle: Vehicle) -> None:
    """Put the onboard log's times on the vehicle's clock, the ADXL202's (module docstring);
    a log without the records' arrival times (an older one) keeps the onboard clock."""
    accel = data.get(ONBOARD_ACCEL_TOPIC) or []
    adxl = vehicle.profile.sensors.adxl202
    if len(accel) < 100 or adxl is None or "arrival" not in accel[0] or "seq" not in accel[0]:
        return
    from scipy.ndimage import minimum_filter1d

    period = round(adxl.t2_s * NS_PER_S) / NS_PER_S
    seq = np.array([int(d["seq"]) for d in accel])
    arrival = np.array([float(d["arrival"]) for d in accel])
    k = np.concatenate([[0], np.cumsum(np.diff(seq) % 65536)])
    tau = k * period
    window = max(1, round(CLOCK_WINDOW_S / period))
    envelope = minimum_filter1d(arrival - tau, size=window, mode="nearest")
    order = np.argsort(arrival, kind="stable")
    a_sorted, e_sorted = arrival[order], envelope[order]
    reference = float(np.interp(0.0, a_sorted, e_sorted))

    def vehicle_time(t: float) -> float:
        # V(w) = w − envelope(w) + envelope(0): the vehicle's time, 0 where the onboard's is
        return t - float(np.interp(t, a_sorted, e_sorted)) + reference

    for d, tk in zip(accel, tau, strict=True):
        d["t"] = float(tk) + reference
    for topic, rows in data.items():
        if topic == ONBOARD_ACCEL_TOPIC or not topic.startswith(ONBOARD_PREFIX):
            continue
        for d in rows:
            d["t"] = vehicle_time(float(d["t"]))
            if "sent_s" in d:  # a command's frame times
                d["sent_s"] = [vehicle_time(float(t)) for t in d["sent_s"]]
    for topic in (ONBOARD_COMPASS_TOPIC, ONBOARD_DVL_TOPIC, ONBOARD_PRESSURE_TOPIC):
        rows = data.get(topic) or []
        if len(rows) >= 10:
            for d, t in zip(rows, regular_times(np.array([d["t"] for d in rows])), strict=True):
                d["t"] = float(t)


def regular_times(t: Array) -> Array:
    """The times of a fixed-rate sensor's samples on its rate's grid, t_k = a + b·k.

    Sample numbers k are counted from the grid itself, k = round((t − a)/b), which a scatter
    under half a period never miscounts and which skips a gap by the samples it lost; a and b
    are fitted by least squares on a growing stretch of the samples (a first period from the
    median spacing would miscount a long run by its error times the samples), the samples off
    the line by more than four median deviations left out. The line is then lowered onto the
    earliest of them (the 2nd percentile of the residuals): a sentence is only ever read late,
    so the least-squares line runs a reader's typical lateness behind the sensor — 8 ms on a
    loaded host, where the ADXL202's clock takes the lower envelope as well.
    """
    period = float(np.median(np.diff(t)))
    if not period > 0 or len(t) < 10:
        return t
    a, b = float(t[0]), period
    n = min(len(t), 20)
    while True:
        k = np.round((t - a) / b)
        keep = np.arange(len(t)) < n
        for _ in range(2):
            b, a = (float(c) for c in np.polyfit(k[keep], t[keep], 1))
            r = t - (a + b * k)
            mad = float(np.median(np.abs(r[keep] - np.median(r[keep])))) or period * 1e-6
            keep &= np.abs(r - np.median(r[keep])) <= 4.0 * 1.4826 * mad
        if n == len(t):
            k = np.round((t - a) / b)
            a += float(np.percentile((t - (a + b * k))[keep], LATE_FLOOR_PERCENTILE))
            fitted = a + b * k
            # a scatter of an eighth of a period or more: the grid is not to be trusted
            spread = float(np.median(np.abs(t - fitted)))
            return np.asarray(fitted if spread < period / 8 else t, dtype=float)
        n = min(len(t), 2 * n)


def _rest_state(series: list[Series], t0: float) -> Array:
    """At rest at t0, with the attitude of the compass and the depth of the pressure sensor
    over the rest before (or just after) it."""
    x0 = np.zeros(12)
    compass = next((s for s in series if s.channel.name == "compass"), None)
    if compass is not None:
        w = _window(compass.t, t0)
        phi = float(np.median(compass.y[w, 2]))
        theta = float(np.median(compass.y[w, 1]))
        x0[3], x0[4] = phi, theta
        # the heading the compass model gives for ψ = 0 at this tilt, and the offset to it
        model = compass.channel
        base = model.predict(x0[None, :], np.zeros((1, 12)))[0, 0]
        x0[5] = float(wrap(np.array([np.median(compass.y[w, 0]) - base]))[0])
    depth = next((s for s in series if s.channel.name == "depth"), None)
    if depth is not None:
        w = _window(depth.t, t0)
        port = depth.channel.predict(x0[None, :], np.zeros((1, 12)))[0, 0]  # CO at z = 0
        x0[2] = max(0.0, float(np.median(depth.y[w, 0])) - port)
    return x0


def _window(t: Array, t0: float) -> NDArray[np.intp]:
    """The samples of the rest before ``t0`` (the three nearest if there are none)."""
    w = np.flatnonzero((t >= t0 - REST_WINDOW_S) & (t <= t0 + 0.5))
    return w if len(w) else np.argsort(np.abs(t - t0))[:3]
