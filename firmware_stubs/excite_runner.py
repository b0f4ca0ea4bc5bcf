"""The onboard side of an identification trial: fly an excitation mission over the buses and
log what the vehicle's own sensors saw (as :mod:`firmware_stubs.step_experiment` does for the
paper's surge experiment).

The mission is a ``timeline`` mission profile (``hilbridge excite --out FILE``, or any
``[[timeline]]`` of ``thrust_n`` per thruster name: docs/profiles.md), read with the standard
library's ``tomllib``: no hilbridge code. Thruster names map to the controller's CAN thruster
numbers 1, 2, … in the order ``--thrusters`` gives (default: the order the mission's first
segment names them, which is the vehicle profile's for a mission ``hilbridge excite`` wrote;
docs/protocols.md §2: thruster n is the n-th ``[[thrusters]]`` of the vehicle profile).

Each segment's setpoints go out at once when it starts (``THRUSTER_<n>_SETPOINT``, mode 0,
0.01 N steps; fed at 20 Hz for the 0.5 s watchdog); meanwhile every sensor is read, each
sample timed on the onboard monotonic clock — the ADXL202 by its counter periods, the serial
sentences by their first byte — and written to an MCAP (``t`` in seconds since the mission
started; JSON messages, jsonschema schemas):

* ``/onboard/command`` {t, segment, label, thruster_names, thrust_n, sent_s} at every segment
  start and at the end (the values as sent, in N; ``t`` when its first frame went to the bus,
  ``sent_s`` each thruster's own frame time);
* ``/onboard/accel`` {t, seq, accel_x, accel_x_filtered, accel_y, accel_y_filtered} (m/s²;
  the paper's median filter in the ``_filtered`` fields);
* ``/onboard/compass`` {t, heading_deg, pitch_deg, roll_deg, valid};
* ``/onboard/dvl`` {t, velocity_m_s: [x, y, z] instrument axes or null, range_m};
* ``/onboard/pressure`` {t, pressure_pa, depth_m, temperature_c};
* metadata ``onboard`` {mission, thrusters, segments, duration_s} and at the end
  ``onboard_stats`` (line counts of every reader, CAN frames).

``python -m firmware_stubs.excite_runner --endpoints endpoints.json --mission excite.toml
--out onboard_excite.mcap``
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can

from firmware_stubs.adxl202_reader import (
    AdxlReader,
    add_calibration_args,
    load_serial_endpoint,
    reader_from_args,
)
from firmware_stubs.compass_reader import CompassReader
from firmware_stubs.dvl_reader import DvlReader
from firmware_stubs.pressure_reader import PressureReader
from firmware_stubs.step_experiment import _NUM, _NUM_OR_NULL, SCHEMAS, OnboardLog, _schema
from firmware_stubs.thruster_driver import ThrusterDriver, load_can_endpoint

__all__ = ["Segment", "load_mission", "main"]

#: the DBC's Thrust signal: 0.01 N steps
THRUST_STEP_N = 0.01

_ARRAY = {"type": "array", "items": {"type": "number"}}
RUNNER_SCHEMAS: dict[str, tuple[str, bytes]] = {
    "/onboard/accel": SCHEMAS["/onboard/accel"],
    "/onboard/compass": SCHEMAS["/onboard/compass"],
    "/onboard/command": (
        "onboard.ThrustCommand",
        _schema(
            {
                "t": _NUM,
                "segment": {"type": "integer"},
                "label": {"type": "string"},
                "thruster_names": {"type": "array", "items": {"type": "string"}},
                "thrust_n": _ARRAY,
                "sent_s": _ARRAY,
            }
        ),
    ),
    "/onboard/dvl": (
        "onboard.Dvl",
        _schema({"t": _NUM, "velocity_m_s": {"type": ["array", "null"]}, "range_m": _NUM_OR_NULL}),
    ),
    "/onboard/pressure": (
        "onboard.Pressure",
        _schema({"t": _NUM, "pressure_pa": _NUM, "depth_m": _NUM, "temperature_c": _NUM_OR_NULL}),
    ),
}


@dataclass(frozen=True)
class Segment:
    duration_s: float
    label: str
    thrust_n: dict[str, float]


def load_mission(path: Path) -> tuple[str, list[Segment]]:
    """A ``timeline`` mission profile's name and segments (``thrust_n`` per thruster name)."""
    try:
        data = tomllib.loads(path.read_text())
    except OSError as exc:
        raise ValueError(f"cannot read the mission {path}: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from None
    mission = data.get("mission", {})
    if mission.get("kind") != "timeline":
        raise ValueError(f'{path}: mission.kind must be "timeline", got {mission.get("kind")!r}')
    segments = []
    for i, seg in enumerate(data.get("timeline", [])):
        if "speed_level" in seg:
            raise ValueError(f"{path}: timeline[{i}]: speed_level is not supported, give thrust_n")
        try:
            duration = float(seg["duration_s"])
            thrust = {str(k): float(v) for k, v in seg.get("thrust_n", {}).items()}
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{path}: timeline[{i}]: {exc}") from None
        if not duration > 0:
            raise ValueError(f"{path}: timeline[{i}].duration_s must be > 0, got {duration}")
        segments.append(Segment(duration, str(seg.get("label", f"segment {i}")), thrust))
    if not segments:
        raise ValueError(f"{path}: no [[timeline]] segments")
    return str(mission.get("name", path.stem)), segments


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m firmware_stubs.excite_runner",
        description="Fly a timeline (excitation) mission over CAN and log the vehicle's "
        "sensors (ADXL202, compass, DVL, pressure) to MCAP.",
    )
    p.add_argument("--endpoints", type=Path, required=True, help="from `hilbridge run`")
    p.add_argument("--mission", type=Path, required=True, help="a timeline mission profile")
    p.add_argument("--out", type=Path, default=Path("onboard_excite.mcap"), help="onboard MCAP")
    p.add_argument(
        "--thrusters",
        default=None,
        help="comma-separated thruster names in CAN order 1, 2, … (default: the order of the "
        "mission's first segment)",
    )
    p.add_argument("--arm-timeout", type=float, default=3.0, help="s to wait for Armed = 1")
    add_calibration_args(p)
    return p


def _optional(endpoints: Path, device: str) -> dict[str, Any] | None:
    try:
        return load_serial_endpoint(endpoints, device)
    except ValueError as exc:
        print(f"excite_runner: no {device} ({exc}); going on without", file=sys.stderr)
        return None


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    opened: list[Any] = []
    try:
        name, segments = load_mission(args.mission)
        order = (
            [t.strip() for t in args.thrusters.split(",") if t.strip()]
            if args.thrusters
            else list(segments[0].thrust_n)
        )
        for i, seg in enumerate(segments):
            unknown = set(seg.thrust_n) - set(order)
            if unknown:
                raise ValueError(f"timeline[{i}] names thrusters not in the order: {unknown}")
        can_ep = load_can_endpoint(args.endpoints, "thrusters")
        adxl_ep = _optional(args.endpoints, "adxl202")
        compass_ep = _optional(args.endpoints, "compass")
        dvl_ep = _optional(args.endpoints, "dvl")
        pressure_ep = _optional(args.endpoints, "pressure")
        adxl = (
            reader_from_args(args, adxl_ep["path"], int(adxl_ep["baud"]),
                             int(adxl_ep.get("decimation", 1)))
            if adxl_ep else None
        )  # fmt: skip
        opened.append(adxl)
        compass = (
            CompassReader.open(compass_ep["path"], int(compass_ep["baud"])) if compass_ep else None
        )
        opened.append(compass)
        dvl = DvlReader.open(dvl_ep["path"], int(dvl_ep["baud"])) if dvl_ep else None
        opened.append(dvl)
        pressure = (
            PressureReader.open(pressure_ep["path"], int(pressure_ep["baud"]))
            if pressure_ep else None
        )  # fmt: skip
        opened.append(pressure)
        driver = ThrusterDriver.from_endpoint(can_ep)
        opened.append(driver)
        out = args.out.open("wb")
    except (ValueError, OSError, can.CanError) as exc:
        print(f"excite_runner: {exc}", file=sys.stderr)
        for r in opened:
            if r is not None:
                r.close()
        return 2
    numbers = {n: i + 1 for i, n in enumerate(order)}
    total = sum(s.duration_s for s in segments)
    mapping = ", ".join(f"{n}={k}" for n, k in numbers.items())
    print(
        f"excite_runner: {name}, {len(segments)} segments, {total:.1f} s, thrusters {mapping}, "
        f"log {args.out}",
        flush=True,
    )
    log = OnboardLog(out, time.monotonic(), RUNNER_SCHEMAS)
    log.metadata(
        "onboard",
        {"mission": str(args.mission), "mission_name": name, "thrusters": json.dumps(order),
         "segments": len(segments), "duration_s": total},
    )  # fmt: skip
    rc = 0
    readers = (adxl, compass, dvl, pressure)
    try:
        driver.set_thrust(dict.fromkeys(numbers.values(), 0.0))
        driver.start()
        driver.arm()
        if not driver.wait_armed(args.arm_timeout):
            raise RuntimeError(f"the controller did not report Armed within {args.arm_timeout} s")
        if adxl is not None:
            adxl.flush()  # what queued up while arming is stale
        t0 = log.t0 = time.monotonic()
        start = 0.0
        for k, seg in enumerate(segments):
            sent = {
                n: round(seg.thrust_n.get(n, 0.0) / THRUST_STEP_N) * THRUST_STEP_N for n in order
            }
            at = driver.set_thrust({numbers[n]: v for n, v in sent.items()})
            record = {"segment": k, "label": seg.label, "thrust_n": [sent[n] for n in order]}
            _log_command(log, at, numbers, order, record)
            print(f"[{time.monotonic() - t0:6.2f} s] segment {k + 1}/{len(segments)} "
                  f"{seg.label}", flush=True)  # fmt: skip
            start += seg.duration_s
            _run_until(t0 + start, readers, log)
        at = driver.set_thrust(dict.fromkeys(numbers.values(), 0.0))
        record = {"segment": len(segments), "label": "end", "thrust_n": [0.0] * len(order)}
        _log_command(log, at, numbers, order, record)
    except (RuntimeError, can.CanError, OSError) as exc:
        print(f"excite_runner: {exc}", file=sys.stderr)
        rc = 1
    except KeyboardInterrupt:
        print("excite_runner: interrupted", file=sys.stderr)
        rc = 130
    finally:
        try:
            driver.set_thrust(dict.fromkeys(numbers.values(), 0.0))
            driver.disarm()
        except can.CanError as exc:
            print(f"excite_runner: could not disarm: {exc}", file=sys.stderr)
        driver.close()
        stats: dict[str, Any] = {
            "can_sent": driver.sent,
            "can_send_errors": driver.send_errors,
            "can_received": driver.received,
        }
        for label, r in zip(("adxl", "compass", "dvl", "pressure"), readers, strict=True):
            if r is not None:
                stats.update({f"{label}_{k}": v for k, v in r.counts.as_dict().items()})
                r.close()
        stats.update({f"records_{t.rsplit('/', 1)[-1]}": n for t, n in log.counts.items()})
        log.metadata("onboard_stats", stats)
        log.finish()
        out.close()
    print("excite_runner: done " + json.dumps(stats), flush=True)
    return rc


def _log_command(
    log: OnboardLog, at: dict[int, float], numbers: dict[str, int], order: list[str],
    record: dict[str, Any],
) -> None:  # fmt: skip
    """One ``/onboard/command``, timed by its first frame, with each thruster's own frame time
    (``sent_s``, on the log's clock): the frames of one command go out one after another, a
    loaded machine spreads them over milliseconds, and a clock read after the last one put a
    step of thrust up to milliseconds late (enough to bend the pitch's quadratic damping by
    a tenth: the trial's pitch steps are short)."""
    first = min(at.values())
    log.write("/onboard/command", first,
              {**record, "thruster_names": order,
               "sent_s": [at[numbers[n]] - log.t0 for n in order]})  # fmt: skip


def _run_until(deadline: float, readers: tuple[Any, ...], log: OnboardLog) -> None:
    """Read every sensor into the log until the monotonic ``deadline``."""
    adxl, compass, dvl, pressure = readers
    while (now := time.monotonic()) < deadline:
        if adxl is not None:
            assert isinstance(adxl, AdxlReader)
            for s in adxl.read(min(0.01, max(0.0, deadline - now))):
                log.accel(s)
        else:
            time.sleep(0.001)
        if compass is not None:
            for t, r in compass.read():
                reading = {
                    "heading_deg": r.heading_deg,
                    "pitch_deg": r.pitch_deg,
                    "roll_deg": r.roll_deg,
                    "valid": r.valid,
                }
                log.write("/onboard/compass", t, reading)
        if dvl is not None:
            for d in dvl.read():
                v = None if d.velocity_m_s is None else list(d.velocity_m_s)
                log.write("/onboard/dvl", d.t, {"velocity_m_s": v, "range_m": d.range_m})
        if pressure is not None:
            for p in pressure.read():
                sample = {
                    "pressure_pa": p.pressure_pa,
                    "depth_m": p.depth_m,
                    "temperature_c": p.temperature_c,
                }
                log.write("/onboard/pressure", p.t, sample)


if __name__ == "__main__":
    sys.exit(main())
