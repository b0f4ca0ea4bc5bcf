"""The paper's stepped thrust experiment from the onboard side (Tan, Anvar & Lu 2012, §V,
Table VI, Fig. 10; Table V's thrust sets; ``profiles/missions/step_thrust.toml``).

Profile: rest ``--lead-in`` (1 s), then the set's surge forces forward, each held ``--hold``
(3.333 s: the three levels of one direction over Table V's "period of 10 s"), stop ``--stop``
(10 s), the same levels in reverse (−F, same order), stop. The surge force is the total of the
two horizontal thrusters HT1 and HT2 (thrusters 1 and 2), each gets half; set 1 = 5.61 / 12.24
/ 18.86 N, set 2 = 5.61 / 18.86 / 31.43 N.

Through :mod:`firmware_stubs.thruster_driver` (arm, setpoints fed at 20 Hz, disarm at the end)
on the ``thrusters`` CAN endpoint; the ADXL202 (:mod:`firmware_stubs.adxl202_reader`) and the
compass (:mod:`firmware_stubs.compass_reader`) read the whole time. What the onboard side saw
goes to an MCAP (``mcap`` Writer, JSON messages, jsonschema schemas); ``t`` is seconds since
the experiment start on the onboard monotonic clock, log_time the same in ns, publish_time the
wall clock:

* ``/onboard/accel`` {t, seq, accel_x, accel_x_filtered, accel_y, accel_y_filtered} (m/s²) and
  ``arrival`` (s, when its bytes were read)
* ``/onboard/command`` {t, surge_force_n, thrust_n: [HT1, HT2], step} at every change
* ``/onboard/compass`` {t, heading_deg, pitch_deg, roll_deg, valid}
* metadata ``onboard`` {set, hold_s, stop_s, lead_in_s, levels_n, …} and, at the end,
  ``onboard_stats`` (line counts: records, lost, bad checksums, …), all values strings (MCAP);
* the endpoints JSON it ran against, as an attachment ``endpoints:<path>`` (application/json).

``python -m firmware_stubs.step_experiment --endpoints endpoints.json --set set1``
``--out onboard.mcap``
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import can
from mcap.writer import CompressionType, IndexType, Writer

from firmware_stubs.adxl202_reader import (
    AdxlReader,
    AdxlSample,
    add_calibration_args,
    load_serial_endpoint,
    reader_from_args,
)
from firmware_stubs.compass_reader import CompassReader
from firmware_stubs.thruster_driver import ThrusterDriver, load_can_endpoint

__all__ = ["SETS", "OnboardLog", "Step", "build_profile", "main"]

#: [paper] Table V: total surge force levels (N) of each set
SETS: dict[int, tuple[float, ...]] = {1: (5.61, 12.24, 18.86), 2: (5.61, 18.86, 31.43)}
HOLD_S = 3.333
STOP_S = 10.0
LEAD_IN_S = 1.0


@dataclass(frozen=True)
class Step:
    start_s: float
    duration_s: float
    surge_force_n: float
    label: str


def build_profile(
    levels: Sequence[float],
    hold_s: float = HOLD_S,
    stop_s: float = STOP_S,
    lead_in_s: float = LEAD_IN_S,
) -> list[Step]:
    """Fig. 10's steps: rest, +levels, stop, −levels, stop."""
    if hold_s <= 0 or stop_s <= 0 or lead_in_s < 0:
        raise ValueError(
            f"need hold > 0, stop > 0, lead-in >= 0 (got {hold_s}, {stop_s}, {lead_in_s})"
        )
    raw: list[tuple[float, float, str]] = []
    if lead_in_s > 0:
        raw.append((lead_in_s, 0.0, "rest"))
    for sign, direction in ((1.0, "forward"), (-1.0, "reverse")):
        for k, f in enumerate(levels):
            raw.append((hold_s, sign * f, f"{direction} {k + 1}: {sign * f:+.2f} N"))
        raw.append((stop_s, 0.0, "stop"))
    steps, t = [], 0.0
    for duration, force, label in raw:
        steps.append(Step(t, duration, force, label))
        t += duration
    return steps


def _schema(props: dict[str, Any]) -> bytes:
    return json.dumps({"type": "object", "properties": props, "required": list(props)}).encode()


_NUM = {"type": "number"}
_NUM_OR_NULL = {"type": ["number", "null"]}
SCHEMAS: dict[str, tuple[str, bytes]] = {
    "/onboard/accel": (
        "onboard.Accel",
        _schema(
            {
                "t": _NUM,
                "seq": {"type": "integer"},
                "accel_x": _NUM,
                "accel_x_filtered": _NUM,
                "accel_y": _NUM,
                "accel_y_filtered": _NUM,
                "arrival": _NUM,
            }
        ),
    ),
    "/onboard/command": (
        "onboard.Command",
        _schema(
            {
                "t": _NUM,
                "surge_force_n": _NUM,
                "thrust_n": {"type": "array", "items": _NUM},
                "step": {"type": "string"},
            }
        ),
    ),
    "/onboard/compass": (
        "onboard.Compass",
        _schema(
            {
                "t": _NUM,
                "heading_deg": _NUM_OR_NULL,
                "pitch_deg": _NUM_OR_NULL,
                "roll_deg": _NUM_OR_NULL,
                "valid": {"type": "boolean"},
            }
        ),
    ),
}


class OnboardLog:
    """The onboard MCAP: one channel per topic of ``schemas`` (default :data:`SCHEMAS`), JSON
    messages."""

    def __init__(
        self, stream: BinaryIO, t0: float, schemas: dict[str, tuple[str, bytes]] | None = None
    ) -> None:
        self.t0 = t0
        # every index and the full summary (the defaults, said here so that they stay):
        # Foxglove's indexed reader refuses chunks without message indexes
        self.writer = Writer(stream, compression=CompressionType.ZSTD, index_types=IndexType.ALL)
        self.writer.start(profile="", library="hilbridge firmware_stubs")
        self.channels: dict[str, int] = {}
        schemas = SCHEMAS if schemas is None else schemas
        self.counts = dict.fromkeys(schemas, 0)
        for topic, (name, schema) in schemas.items():
            sid = self.writer.register_schema(name, "jsonschema", schema)
            self.channels[topic] = self.writer.register_channel(topic, "json", sid)

    def write(self, topic: str, t_mono: float, record: dict[str, Any]) -> None:
        t = t_mono - self.t0
        log_ns = max(0, round(t * 1e9))
        self.writer.add_message(
            self.channels[topic],
            log_time=log_ns,
            publish_time=time.time_ns(),
            data=json.dumps({"t": t, **record}).encode(),
            sequence=self.counts[topic],
        )
        self.counts[topic] += 1

    def accel(self, s: AdxlSample) -> None:
        self.write(
            "/onboard/accel",
            s.t,
            {
                "seq": s.seq,
                "accel_x": s.accel_x,
                "accel_x_filtered": s.accel_x_filtered,
                "accel_y": s.accel_y,
                "accel_y_filtered": s.accel_y_filtered,
                "arrival": s.arrival - self.t0,
            },
        )

    def metadata(self, name: str, data: dict[str, Any]) -> None:
        self.writer.add_metadata(name, {k: str(v) for k, v in data.items()})

    def finish(self) -> None:
        self.writer.finish()


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m firmware_stubs.step_experiment",
        description="Run the Table VI / Fig. 10 stepped surge thrust profile over the buses and "
        "log what the onboard side saw to MCAP.",
    )
    p.add_argument(
        "--endpoints",
        type=Path,
        required=True,
        help="endpoints JSON written by `hilbridge run --endpoints FILE`",
    )
    p.add_argument(
        "--set",
        type=_set_number,
        choices=sorted(SETS),
        default=1,
        dest="set_",
        metavar="set1|set2",
        help="Table V thrust set, spelled as `hilbridge sim --set` does: set1 = "
        "5.61/12.24/18.86 N, set2 = 5.61/18.86/31.43 N (a bare 1 or 2 is taken too)",
    )
    p.add_argument("--hold", type=float, default=HOLD_S, help="seconds per level (3.333)")
    p.add_argument("--stop", type=float, default=STOP_S, help="seconds of each stop (10)")
    p.add_argument("--lead-in", type=float, default=LEAD_IN_S, help="seconds of rest first (1)")
    p.add_argument("--out", type=Path, default=Path("onboard.mcap"), help="onboard MCAP")
    p.add_argument(
        "--thrusters",
        type=int,
        nargs="+",
        default=[1, 2],
        help="thrusters sharing the surge force (HT1 HT2 = 1 2)",
    )
    p.add_argument(
        "--arm-timeout",
        type=float,
        default=3.0,
        help="seconds to wait for CONTROLLER_STATUS Armed = 1",
    )
    add_calibration_args(p)
    return p


def _set_number(text: str) -> int:
    """``set1`` or ``1`` → 1 (one spelling documented, both taken)."""
    digits = text.removeprefix("set")
    if not digits.isdigit():
        raise argparse.ArgumentTypeError(f"not a thrust set: {text!r} (set1 or set2)")
    return int(digits)


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        steps = build_profile(SETS[args.set_], args.hold, args.stop, args.lead_in)
        can_ep = load_can_endpoint(args.endpoints, "thrusters")
        adxl_ep = load_serial_endpoint(args.endpoints, "adxl202")
        try:
            compass_ep: dict[str, Any] | None = load_serial_endpoint(args.endpoints, "compass")
        except ValueError as exc:
            print(f"step_experiment: no compass ({exc}); going on without", file=sys.stderr)
            compass_ep = None
        adxl = reader_from_args(
            args, adxl_ep["path"], int(adxl_ep["baud"]), int(adxl_ep.get("decimation", 1))
        )
        compass = (
            CompassReader.open(compass_ep["path"], int(compass_ep["baud"])) if compass_ep else None
        )
        driver = ThrusterDriver.from_endpoint(can_ep)
        endpoints_bytes = args.endpoints.read_bytes()  # stored in the log: what it ran against
        out = args.out.open("wb")
    except (ValueError, OSError, can.CanError) as exc:
        print(f"step_experiment: {exc}", file=sys.stderr)
        return 2
    name = f"set{args.set_}"
    total = steps[-1].start_s + steps[-1].duration_s
    print(f"step_experiment: {name}, {len(steps)} steps, {total:.1f} s, log {args.out}", flush=True)
    rc = 0
    t0 = time.monotonic()
    log = OnboardLog(out, t0)
    log.writer.add_attachment(
        0, 0, f"endpoints:{args.endpoints.resolve()}", "application/json", endpoints_bytes
    )
    log.metadata(
        "onboard",
        {
            "set": name,
            "hold_s": args.hold,
            "stop_s": args.stop,
            "lead_in_s": args.lead_in,
            "levels_n": json.dumps(SETS[args.set_]),
            "thrusters": json.dumps(args.thrusters),
            "zero_g_duty": args.zero_g,
            "sensitivity_per_g": args.sensitivity,
            "filter_length": args.filter_length,
            "filter_width_m_s2": args.filter_width,
        },
    )
    try:
        driver.set_surge(0.0, args.thrusters)
        driver.start()
        driver.arm()
        if not driver.wait_armed(args.arm_timeout):
            raise RuntimeError(f"the controller did not report Armed within {args.arm_timeout} s")
        adxl.flush()  # what queued up while arming is stale
        t0 = log.t0 = time.monotonic()
        for k, step in enumerate(steps):
            sent = driver.set_surge(step.surge_force_n, args.thrusters)
            share = step.surge_force_n / len(args.thrusters)
            log.write(
                "/onboard/command",
                min(sent.values()),  # when the first frame went, not after the last
                {
                    "surge_force_n": step.surge_force_n,
                    "thrust_n": [share] * len(args.thrusters),
                    "step": step.label,
                },
            )
            st = driver.status().get(f"THRUSTER_{args.thrusters[0]}_STATUS", {})
            print(
                f"[{time.monotonic() - t0:6.2f} s] step {k + 1}/{len(steps)} {step.label:<24}"
                f" HT1 rpm {st.get('Rpm', '?')}  accel records {log.counts['/onboard/accel']}",
                flush=True,
            )
            _run_until(t0 + step.start_s + step.duration_s, adxl, compass, log)
        log.write(
            "/onboard/command",
            time.monotonic(),
            {"surge_force_n": 0.0, "thrust_n": [0.0] * len(args.thrusters), "step": "end"},
        )
    except (RuntimeError, can.CanError, OSError) as exc:
        print(f"step_experiment: {exc}", file=sys.stderr)
        rc = 1
    except KeyboardInterrupt:
        print("step_experiment: interrupted", file=sys.stderr)
        rc = 130
    finally:
        try:
            driver.set_surge(0.0, args.thrusters)
            driver.disarm()
        except can.CanError as exc:
            print(f"step_experiment: could not disarm: {exc}", file=sys.stderr)
        driver.close()
        stats = {f"adxl_{k}": v for k, v in adxl.counts.as_dict().items()}
        stats["adxl_filter_replaced"] = adxl.filters[0].replaced
        if compass is not None:
            stats.update({f"compass_{k}": v for k, v in compass.counts.as_dict().items()})
            compass.close()
        adxl.close()
        stats.update(
            {
                "can_sent": driver.sent,
                "can_send_errors": driver.send_errors,
                "can_received": driver.received,
            }
        )
        log.metadata("onboard_stats", stats)
        log.finish()
        out.close()
    print("step_experiment: done " + json.dumps(stats), flush=True)
    return rc


def _run_until(
    deadline: float, adxl: AdxlReader, compass: CompassReader | None, log: OnboardLog
) -> None:
    """Read the sensors into the log until the monotonic ``deadline``."""
    while (now := time.monotonic()) < deadline:
        for s in adxl.read(min(0.01, max(0.0, deadline - now))):
            log.accel(s)
        if compass is not None:
            for t, r in compass.read():
                log.write(
                    "/onboard/compass",
                    t,
                    {
                        "heading_deg": r.heading_deg,
                        "pitch_deg": r.pitch_deg,
                        "roll_deg": r.roll_deg,
                        "valid": r.valid,
                    },
                )


if __name__ == "__main__":
    sys.exit(main())
