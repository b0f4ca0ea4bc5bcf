"""What bench_autopilot.py and bench_px4.py share: a shipped autopilot bridge built in this
process with its link on a free port (the recorder in its own process, as in ``hilbridge
run``), its tick and its frame work timed, a stand-in autopilot in another process; the phases
of a frame, timed by wrapping the link's own methods; the platform's floor for the two
processes' round trip (a no-op UDP echo); and ``--code DIR`` / ``--baseline DIR`` (another
checkout's hilbridge measured by the same code, the runs interleaved).

Nothing here imports hilbridge at module level: ``use_code`` must put the checkout to measure
first on the path before anything does.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]


def use_code(argv: list[str]) -> None:
    """``--code DIR`` in ``argv``: import hilbridge (and the tests' stand-ins) from DIR."""
    code = REPO
    if "--code" in argv:
        code = Path(argv[argv.index("--code") + 1]).resolve()
    sys.path.insert(0, str(code))
    os.environ["PYTHONPATH"] = str(code)  # the stand-in's process, and the recorder's


def add_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--vehicle", default="bluerov2_heavy")
    p.add_argument("--phases", action="store_true", help="time the phases of a frame too")
    p.add_argument(
        "--phase-clock",
        choices=["cpu", "wall"],
        default="cpu",
        help="--phases: this thread's CPU time (what the link itself costs, whatever else the "
        "machine runs; a wait costs nothing) or wall time",
    )
    p.add_argument("--echo", type=int, default=5000, help="round trips of the UDP echo floor")
    p.add_argument("--code", type=Path, default=None, help="measure this checkout's hilbridge")
    p.add_argument("--json", action="store_true", help="print the figures as one JSON line")
    p.add_argument(
        "--pin",
        action="store_true",
        help="the loop on a CPU of its own, the stand-in, the echo's other end and the "
        "recorder on the others (as hilbridge run places its helpers; on a busy machine the "
        "helpers' CPU is shared with everything else, and the stand-in then waits for it)",
    )
    p.add_argument(
        "--baseline",
        type=Path,
        default=None,
        metavar="DIR",
        help="also measure DIR's hilbridge (another commit's work tree), runs interleaved",
    )
    p.add_argument("--pairs", type=int, default=3, help="--baseline: runs of each side")


def pct(values: list[int], q: float) -> float:
    """The q-quantile of ``values`` (ns) in µs."""
    s = sorted(values)
    return s[min(len(s) - 1, int(q * len(s)))] / 1e3


# --- the bridge, timed ---------------------------------------------------------------------


@dataclass
class Timed:
    """A built bridge whose tick and frame work are recorded per frame (ns)."""

    parts: Any
    port: int
    tick_ns: list[int] = field(default_factory=list)
    frame_ns: list[int] = field(default_factory=list)
    #: the loop thread's CPU time (ns) at the end of each frame: the differences are what a
    #: whole cycle (wait, read, take, tick, answer) costs the loop's process
    cycle_cpu_ns: list[int] = field(default_factory=list)
    phases: Phases | None = None
    #: the recorder link (its process: the log's encoding, on another CPU)
    recorder: Any = None

    @property
    def link(self) -> Any:
        return next(d for d in self.parts.devices if d.name == "autopilot")


#: the ``preexec_fn`` of the helper processes (stand-in, echo, recorder) once :func:`pin` ran
_helper_preexec: Any = None


def pin(on: bool) -> None:
    """With ``on`` (and two CPUs or more): this process (the loop) on the last CPU, the helpers
    started from now on on the others (hilbridge.runtime.affinity, as ``hilbridge run``)."""
    global _helper_preexec
    from hilbridge.runtime.affinity import helper_preexec, pin_self, plan_placement

    placement = plan_placement() if on else None
    if placement is not None:
        pin_self(placement.loop_cpus)
        _helper_preexec = helper_preexec(placement.helper_cpus, nice=0)


@contextmanager
def timed_bridge(name: str, vehicle: str, *, phases: str = "", **autopilot: Any) -> Iterator[Timed]:
    """The shipped bridge ``name`` (its link on a free port, ``autopilot`` overriding its
    ``[autopilot]`` keys) built with a recorder process; closed at the end. ``phases``: the
    clock to time each phase of a frame by ("cpu" or "wall"; "": not timed)."""
    from hilbridge.log.sink import RecorderLink
    from hilbridge.model.vehicle import load_vehicle
    from hilbridge.profiles.bridge import load_bridge_profile
    from hilbridge.runtime.bridge import build
    from hilbridge.runtime.clock import FastClock
    from hilbridge.runtime.lockstep import LockstepScheduler

    bridge = load_bridge_profile(name)
    kind = socket.SOCK_STREAM if bridge.autopilot.kind == "px4-hil" else socket.SOCK_DGRAM
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        port = int(s.getsockname()[1])
    bridge = replace(bridge, autopilot=replace(bridge.autopilot, port=port, **autopilot))
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp) / "run"
        run_dir.mkdir(mode=0o700)
        with RecorderLink(Path(tmp) / "bench.mcap", preexec_fn=_helper_preexec) as rec:
            parts = build(load_vehicle(vehicle), bridge, rec, FastClock(), seed=1, run_dir=run_dir)
            sched = parts.emulator.scheduler
            assert isinstance(sched, LockstepScheduler)
            timed = Timed(parts, port, recorder=rec)
            tick, record, perf = sched.tick, sched.stats.record, time.perf_counter_ns
            tick_ns, frame_ns, cycle_cpu, cpu = (
                timed.tick_ns,
                timed.frame_ns,
                timed.cycle_cpu_ns,
                time.thread_time_ns,
            )

            def timed_tick(t_ns: int, dt_ns: int) -> None:
                t0 = perf()
                tick(t_ns, dt_ns)
                tick_ns.append(perf() - t0)

            def recorded(lateness_ns: int, work_ns: int, overrun: bool) -> None:
                frame_ns.append(work_ns)
                cycle_cpu.append(cpu())
                record(lateness_ns, work_ns, overrun)
                if timed.phases is not None:
                    timed.phases.frame()

            sched.tick = timed_tick
            sched.stats.record = recorded  # type: ignore[method-assign]
            if phases:
                timed.phases = Phases(phases)
                PHASES[bridge.autopilot.kind](timed.phases, timed.link, rec, sched)
            try:
                yield timed
            finally:
                parts.emulator.close()


def process_cpu_s(pid: int) -> float | None:
    """The CPU time (user + system, s) process ``pid`` has used so far (Linux: /proc), or
    None where there is no /proc."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def stand_in(argv: list[str]) -> subprocess.Popen[str]:
    """A stand-in autopilot: ``python argv…`` in another process, this checkout's (or
    ``--code``'s) tests on its path, its stdout piped."""
    return subprocess.Popen(
        [sys.executable, *argv],
        stdout=subprocess.PIPE,
        text=True,
        cwd=os.environ.get("PYTHONPATH", str(REPO)),
        env=dict(os.environ),
        preexec_fn=_helper_preexec,
    )


# --- the phases of a frame -----------------------------------------------------------------


class Phases:
    """Wall time per frame spent in wrapped methods (inclusive: a phase inside another counts
    in both), summed per frame; :meth:`frame` closes a frame."""

    def __init__(self, clock: str = "cpu") -> None:
        #: the clock of the phases: this thread's CPU time, or wall time
        self.clock = clock
        self._perf = time.thread_time_ns if clock == "cpu" else time.perf_counter_ns
        self.order: list[str] = []
        self._now: dict[str, int] = {}
        self.per_frame: dict[str, list[int]] = {}

    def wrap(
        self, obj: Any, attr: str, phase: str, when: Callable[..., bool] | None = None
    ) -> None:
        """Time ``obj.attr`` (an instance attribute from now on) as ``phase`` (only the calls
        whose arguments pass ``when``, if given); nothing if ``obj`` has no such attribute."""
        if obj is None or not hasattr(obj, attr):
            return
        inner, perf = getattr(obj, attr), self._perf
        if phase not in self._now:
            self.order.append(phase)
            self._now[phase] = 0
            self.per_frame[phase] = []
        now = self._now

        def timed(*args: Any, **kwargs: Any) -> Any:
            if when is not None and not when(*args):
                return inner(*args, **kwargs)
            t0 = perf()
            try:
                return inner(*args, **kwargs)
            finally:
                now[phase] += perf() - t0

        setattr(obj, attr, timed)

    def frame(self) -> None:
        for phase, ns in self._now.items():
            self.per_frame[phase].append(ns)
            self._now[phase] = 0

    def table(self, skip: int) -> list[tuple[str, float, float, float]]:
        """(phase, median, mean, p99) in µs over the frames after the first ``skip``."""
        out = []
        for phase in self.order:
            v = self.per_frame[phase][skip:]
            out.append((phase, statistics.median(v) / 1e3, statistics.fmean(v) / 1e3, pct(v, 0.99)))
        return out


def _ardupilot_phases(p: Phases, link: Any, rec: Any, sched: Any) -> None:
    """Wait for the packet (next_frame: the select, the read, the servo packet taken), the
    tick, the answer (frame_done: the truth, the IMU, the line encoded, sent, logged)."""
    p.wrap(link, "next_frame", "next_frame (wait + read + take)")
    p.wrap(link, "_wait", "  wait (blocking recvfrom; before: select)")
    p.wrap(link.udp, "read", "  read (recvfrom x2)")
    p.wrap(link.udp, "receive", "  read (recvfrom)")
    p.wrap(link, "_take", "  take (decode, ESC map, log servo)")
    p.wrap(link.esc, "thrusts", "    ESC map")
    p.wrap(sched, "tick", "tick (plant, sensors, devices)")
    p.wrap(link, "frame_done", "frame_done (the answer)")
    p.wrap(link, "truth_now", "  truth_now")
    p.wrap(link.imu, "measure", "  IMU sample")  # (the link's own IMU; older trees: sample)
    p.wrap(link.imu, "sample", "  IMU sample")
    p.wrap(link.udp, "send", "  send (sendto)")
    link_channels = {link._servo_ch, link._state_ch}
    p.wrap(rec, "write", "log /autopilot/* (both)", lambda ch, *a: ch in link_channels)


def _px4_phases(p: Phases, link: Any, rec: Any, sched: Any) -> None:
    """Wait for the answer (next_frame: the select, PX4's messages parsed and logged), the
    tick, the answer (frame_done: the truth, HIL_SENSOR and the rest built, packed, logged,
    written)."""
    p.wrap(link, "next_frame", "next_frame (wait + read + parse)")
    p.wrap(link, "_feed", "  parse + log rx + handle")
    p.wrap(sched, "tick", "tick (plant, sensors, devices)")
    p.wrap(link, "frame_done", "frame_done (the answer)")
    p.wrap(link, "truth_now", "  truth_now")
    p.wrap(link, "_sensor", "  HIL_SENSOR built (+ IMU)")
    p.wrap(link.imu, "measure", "    IMU sample")
    p.wrap(link.imu, "sample", "    IMU sample")
    p.wrap(link, "_state", "  HIL_STATE_QUATERNION built")
    p.wrap(link, "_gps", "  HIL_GPS built")
    p.wrap(link, "_send", "  _send (pack + log tx + write)")
    p.wrap(link.server, "send", "    write (TCP send)")
    p.wrap(link, "_log", "log /autopilot/* (rx, tx)")


PHASES: dict[str, Callable[[Phases, Any, Any, Any], None]] = {
    "ardupilot-json": _ardupilot_phases,
    "px4-hil": _px4_phases,
}


# --- the platform's floor --------------------------------------------------------------------

ECHO = textwrap.dedent(
    """
    import socket, sys
    spin, n = sys.argv[1] == "spin", int(sys.argv[2])
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    print(s.getsockname()[1], flush=True)
    s.setblocking(not spin)
    for _ in range(n):
        while True:
            try:
                data, addr = s.recvfrom(2048)
                break
            except BlockingIOError:
                pass
        s.sendto(data, addr)
    """
)


def echo_floor(n: int, spin: bool) -> list[int]:
    """Round trips (ns) of a 40-byte datagram to a no-op echo in another process and back:
    both processes block in recvfrom, or both poll without blocking (``spin``)."""
    proc = subprocess.Popen(
        [sys.executable, "-c", ECHO, "spin" if spin else "block", str(n + 100)],
        stdout=subprocess.PIPE,
        text=True,
        preexec_fn=_helper_preexec,
    )
    try:
        assert proc.stdout is not None
        port = int(proc.stdout.readline())
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        s.setblocking(not spin)
        data, to, perf, out = b"\0" * 40, ("127.0.0.1", port), time.perf_counter_ns, []
        for k in range(n + 100):
            t0 = perf()
            s.sendto(data, to)
            while True:
                try:
                    s.recvfrom(2048)
                    break
                except BlockingIOError:
                    pass
            if k >= 100:
                out.append(perf() - t0)
        s.close()
        proc.wait(30)
        return out
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


# --- the report --------------------------------------------------------------------------------


def summary(
    timed: Timed,
    skip: int,
    count: int,
    wall_s: float,
    frame_s: float,
    echo: int,
    stand_in_cpu_s: float | None = None,
    recorder_cpu_s: float | None = None,
    all_frames: int | None = None,
) -> dict[str, Any]:
    """The run's figures (µs, frames/s), the echo floors measured right after it.
    ``stand_in_cpu_s``: the stand-in's own CPU time over the ``count`` frames, if it said;
    ``recorder_cpu_s``: the recorder process's CPU time over the whole run of ``all_frames``
    frames (warm-up included; its start-up too, a few frames' worth)."""
    tick_ns, frame_ns = timed.tick_ns[skip : skip + count], timed.frame_ns[skip : skip + count]
    link_ns = [f - t for f, t in zip(frame_ns, tick_ns, strict=True)]
    med = statistics.median(tick_ns)
    cycle = timed.cycle_cpu_ns[skip : skip + count + 1]
    out: dict[str, Any] = {
        "rate": count / wall_s,
        "speedup": count * frame_s / wall_s,
        "wall_per_frame_us": wall_s / count * 1e6,
        # a mean, as the rate is: the wall time per frame is the sum of both sides' means
        "loop_cpu_per_frame_us": (cycle[-1] - cycle[0]) / (len(cycle) - 1) / 1e3,
        "tick_p50_us": med / 1e3,
        "tick_p99_us": pct(tick_ns, 0.99),
        "answer_p50_us": statistics.median(link_ns) / 1e3,
        "answer_p99_us": pct(link_ns, 0.99),
        "frame_p50_us": pct(frame_ns, 0.5),
        "frame_p99_us": pct(frame_ns, 0.99),
    }
    if stand_in_cpu_s is not None:
        out["stand_in_cpu_per_frame_us"] = stand_in_cpu_s / count * 1e6
        out["idle_per_frame_us"] = (
            out["wall_per_frame_us"]
            - out["loop_cpu_per_frame_us"]
            - out["stand_in_cpu_per_frame_us"]
        )
    if recorder_cpu_s is not None and all_frames:
        out["recorder_cpu_per_frame_us"] = recorder_cpu_s / all_frames * 1e6
    if echo > 0:
        for mode in ("block", "spin"):
            out[f"echo_{mode}_p50_us"] = pct(echo_floor(echo, mode == "spin"), 0.5)
    if timed.phases is not None:
        out["phases"] = timed.phases.table(skip)
        out["phase_clock"] = timed.phases.clock
    return out


WAYS = {"block": "both blocking in recvfrom", "spin": "both busy-polling"}


def report(f: dict[str, Any], what: str) -> None:
    """The figures in words, beside the targets (issue 15, item 8)."""
    rate, med = f["rate"], f["tick_p50_us"]
    ceiling = 1e6 / med
    print(f"lockstep rate       {rate:8.0f} frames/s  ({f['speedup']:.2f}x real time)")
    print(f"tick work           median {med:7.1f} us   p99 {f['tick_p99_us']:7.1f} us")
    print(f"1/(median tick)     {ceiling:8.0f} frames/s  -> rate is {rate / ceiling:.1%} of it")
    for mode in ("block", "spin"):
        echo = f.get(f"echo_{mode}_p50_us")
        if echo is not None:
            floor = 1e6 / (med + echo)
            print(
                f"1/(tick + echo, {mode:5}) {floor:6.0f} frames/s  -> rate is {rate / floor:.1%}"
                f" of it   (no-op UDP echo between two processes, {WAYS[mode]}: p50 {echo:.1f} us)"
            )
    print(
        f"answer work / frame median {f['answer_p50_us']:7.1f} us   p99 "
        f"{f['answer_p99_us']:7.1f} us   (frame work - tick: {what})"
    )
    print(
        f"frame work          p50 {f['frame_p50_us']:7.1f} us   p99 {f['frame_p99_us']:7.1f} us"
        f"   (target p99 <= tick p99 + 100 = {f['tick_p99_us'] + 100:.1f} us)"
    )
    print(
        f"wall time / frame   {f['wall_per_frame_us']:7.1f} us = the loop's CPU "
        f"{f['loop_cpu_per_frame_us']:.1f} us (whole cycle, mean)",
        end="",
    )
    if "stand_in_cpu_per_frame_us" in f:
        print(
            f" + the stand-in's CPU {f['stand_in_cpu_per_frame_us']:.1f} us + neither on a CPU "
            f"{f['idle_per_frame_us']:.1f} us (wake-ups, waiting for a CPU)"
        )
    else:
        print()
    if "recorder_cpu_per_frame_us" in f:
        print(
            f"the recorder's CPU  {f['recorder_cpu_per_frame_us']:7.1f} us / frame (its own "
            "process; on two CPUs it shares the stand-in's, and the stand-in waits for it)"
        )
    if "phases" in f:
        print(f"phases, {f['phase_clock']} time:", end=" ")
        print("phases of a frame (us per frame; an indented phase is inside the one above it)")
        print(f"  {'phase':40} {'median':>8} {'mean':>8} {'p99':>8}")
        for phase, p50, mean, p99 in f["phases"]:
            print(f"  {phase:40} {p50:8.1f} {mean:8.1f} {p99:8.1f}")


def compare(
    args: argparse.Namespace, script: Path, passthrough: list[str], key: str = "rate"
) -> None:
    """``--pairs`` runs of the baseline's code and of this checkout's, alternating, each a
    process of its own (``--code``, ``--json``): their figures side by side."""
    sides = {"baseline": args.baseline.resolve(), "this checkout": REPO}
    runs: dict[str, list[dict[str, Any]]] = {k: [] for k in sides}
    for k in range(args.pairs):
        for side, code in sides.items() if k % 2 == 0 else reversed(sides.items()):
            cmd = [sys.executable, str(script), *passthrough, "--code", str(code), "--json"]
            cmd += ["--pin"] if args.pin else []
            out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
            runs[side].append(json.loads(out.strip().splitlines()[-1]))
            print(f"  run {k + 1} {side}: {key} {runs[side][-1][key]:.1f}", flush=True)
    keys = [k for k in runs["this checkout"][0] if k not in ("phases", "phase_clock")]
    print(f"{'median of ' + str(args.pairs) + ' runs':28} {'baseline':>12} {'this checkout':>14}")
    for name in keys:
        a = statistics.median(r[name] for r in runs["baseline"])
        b = statistics.median(r[name] for r in runs["this checkout"])
        print(f"{name:28} {a:12.1f} {b:14.1f}")
    if "phases" in runs["this checkout"][0]:
        clock = runs["this checkout"][0]["phase_clock"]
        print(f"phases ({clock} time, us per frame: median over frames, median of the runs)")
        for side, rs in runs.items():
            print(f" {side}:")
            names = [row[0] for row in rs[0]["phases"]]
            for i, name in enumerate(names):
                v = statistics.median(r["phases"][i][1] for r in rs)
                print(f"  {name:40} {v:8.1f}")
