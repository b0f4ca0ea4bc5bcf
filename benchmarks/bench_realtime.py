"""Real-time benchmark: `hilbridge run` with every device active and a client on every port.

    python benchmarks/bench_realtime.py [--seconds 60] [--rt-priority N] [--out DIR]
    python benchmarks/bench_realtime.py --foxglove [--pairs 3] [--seconds 60]
    python benchmarks/bench_realtime.py --camera [--pairs 3] [--seconds 60]

A client process reads every serial port and the MAVLink stream and sends thruster setpoints
at 20 Hz over slcan (python-can, cantools), noting the wall time of each. From the run's MCAP:

* tick lateness p50 / p99 / p99.9 / max, overruns and missed ticks (/runtime/ticks, /events);
* command frame to thrust: client send → the controller applying it (the /bus/can/rx frame's
  publish_time, taken in the tick whose physics step uses it), p50 / p99;
* per device, the output period: mean against nominal and the jitter of each period.
Targets (issue 4): lateness p99 ≤ 50 µs, p99.9 ≤ 1 ms, max ≤ 3 ms, no missed tick;
command-to-thrust p99 ≤ 1 ms + one tick; every stream's mean period within 0.1 % of nominal.

``--foxglove``: the cost of the live view (issue 12). ``--pairs`` pairs of runs, alternating
without and with ``--foxglove`` (interleaved, so that a machine whose load drifts weighs on
both alike), each with the client above and, with the live view, a Foxglove WebSocket client
process subscribed to every channel and reading all of it (off the loop's processor). Per run,
from /runtime/ticks: the tick's work (wake-up to end of tick, µs; the CPU time of a tick that
is not descheduled) p50 and p99 as the median over the run's seconds, the worst second's p99,
missed ticks, overruns; the recorder process's CPU time per second of run; what the Foxglove
client received. Then, per mode, the median over its runs, and with/without as ratios.
Target (issue 12): work p50 and p99 within 10 % of the run without, no more missed ticks.

``--camera``: the cost of the stereo camera (issue 16), the same way: pairs of runs with
``--no-camera`` and with the camera (the default bridge), each with the client above and, with
the camera, an OpenCV client process reading the side-by-side stream with ``cv2.VideoCapture``
(off the loop's processor, as onboard vision would run). Besides the tick's figures: the camera
worker's CPU time per second, the client's and the recorder's, over the seconds whose ticks are
counted (``*_cpu_pct``: the steady cost), and apart what each used before them
(``*_startup_cpu_s``: imports, the camera's textures and noise bank, the first second), and
what the client received.
Target (issue 16): work p50 and p99 within 5 % of the run without, no more missed ticks.

``--camera --camera-control``: the platform's share of that cost. Each pair gets a third run,
the *control*: ``--no-camera`` as the run without, plus a dummy process on the helper processor
(where the worker and the client run, off the loop's; at nice 10, as the worker) that burns the
CPU fraction the worker and the client used together (steady, as above) in the pair's run with
the camera: a duty-cycled busy loop, ``--control-busy-ms`` of its CPU time busy (default 1 ms)
in every busy/fraction ms of the wall clock (``control_cpu_pct``: what it burned over the
counted seconds). The camera's own code never runs on the loop's processor, so what the control
costs the tick is what any work of that size on the other processor costs it (shared caches and
memory bandwidth, the hypervisor); with/control is the camera's share beyond that. The busy
loop only spins (its few bytes stay in its core's cache); ``--control-touch-mb M`` makes it
sweep an M MB buffer instead (a 256 KiB slice at a time, so that a spell keeps its length), for
a memory traffic like the renderer's (about 10 MB per frame at 320x240). The table shows
without / control / with, the ratios with/without, with/control and control/without, and the
missed ticks of with − control besides.

``--control-experiment [--experiment-pct 10]``: what the platform charges the loop for when
a process works on the other processor: its CPU time, its wake-ups, or its memory traffic.
Rounds (``--pairs``) of five runs of the bridge without the camera, interleaved: alone, and
beside the control's dummy process burning x = ``--experiment-pct`` % of a core in 1 ms spells
(A, 100 wake-ups a second at 10 %), x in 10 ms spells (B: the same CPU, a tenth of the
wake-ups), x/10 in 0.1 ms spells (C: A's wake-ups, a tenth of its CPU), and A sweeping a
64 MB buffer, twice the last-level cache (D: A's CPU and wake-ups, memory traffic). The
medians and ratios to the run alone, then the contrasts: CPU time if B ≈ A and C ≈ alone,
wake-ups if C ≈ A and B ≈ alone, memory traffic if D is well above A. ``--pairs 3 --seconds 25``
takes about 8 minutes.

``--baseline DIR``: a speed guard. The same pairs, the "without" runs being another commit's
work tree (``git worktree add DIR <commit>``) run on this interpreter (``PYTHONPATH=DIR``),
the "with" runs this checkout; ``--run-args`` / ``--baseline-run-args`` give each side's own
options (e.g. ``--no-camera`` here against a commit that had no camera). Target: work p50 and
p99 within 5 %, no more missed ticks.

``--against-platform [--minutes 10] [--window 10]``: the bridge against the machine's own
floor (issue 19), in one run. Windows of ``--window`` seconds alternate: the full bridge (every
device, the client above on every port; a run per window, its first second of start-up left
out) and bench_platform.py's gap probe (a thread that only reads the clock) on the same
processor, the last one, where the bridge pins its loop, until ``--minutes`` of windows have
run (start-ups not counted). Side by side, per minute with 95 % intervals (Poisson, exact):
stalls over 0.5, 1 and 3 ms — for the bridge a run of consecutive ticks late by more than that
(``/runtime/ticks``' ``stalls_over_*``: one stall of the platform makes a run of late ticks as
the loop catches up, counted once), for the probe a gap of that length — the max, and missed
ticks (for the probe, the ticks a 1 kHz loop would have missed in its gaps: ⌊gap / 1 ms⌋ each).
Then every overrun tick of the bridge by its class (``/events``, the rule of
:func:`hilbridge.runtime.stats.classify_overrun`: descheduled, stretched, late start, own),
each tick against the medians of the ticks with its *phase mix* (the same jobs ran: the same
devices sent output, readings handed over, input handled, the recorder pumped) over the last
two seconds: stretched = on the CPU, its work ≥ 3× its mix's medians, or the phases at ≥ 3×
their own medians hold its overrun (at their usual pace it would have fit); own = its mix's
medians themselves over the period, or its work over the period at its mix's pace.
Targets: the bridge's rate of stalls over 1 ms not significantly above the probe's (the
intervals overlap); own overruns: 0. With ``--rt-priority N`` the bridge runs SCHED_FIFO and
the probe does not: the probe is the floor of an ordinary thread (a spinning probe at FIFO would
measure the kernel's real-time throttling instead: ``bench_platform.py --rt-priority``).
For each bridge tick late by more than 1 ms that starts a stall, where its time went (from
the overrun lines of the tick and the one before it): the tick before ran long (its class, the
phase furthest over its mix's median, and which devices' jobs ran in it), the loop's roll of
the second's statistics or a gc pass between the two, or the wait itself — preempted in the
spin (its thread's CPU time under half the wall time) or woken late from the sleep.
``--diagnose`` adds two columns, windows in turn with the others: the bridge without its
clients (what the neighbours on the other processor cost), and a probe that waits as the
bridge does (``bench_platform.py --ticks-json``: hilbridge's loop, hybrid sleep + spin, empty
tick). The gap probe never sleeps, so its processor never idles: it is the issue's floor, but
not a like-for-like one for a loop that sleeps between ticks. ``--spin-us N`` adds a column,
in turn with the others: the bridge whose clock spins N µs before each deadline instead of
500 (N ≥ 1000: it never sleeps, at the price of a whole core), to test whether the sleep's
wake-up is where the stalls come from. ``--run-args '--wait spin'`` runs the bridge's windows
with the loop that never sleeps (``hilbridge run --wait spin``: a whole core, the gap probe's
own wait), the like-for-like comparison with the gap probe.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from hilbridge.log.reader import open_log  # noqa: E402

CLIENT = textwrap.dedent("""
    import json, os, selectors, socket, sys, time
    import can, cantools, serial
    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil
    ep = json.load(open(sys.argv[1]))["devices"]
    seconds = float(sys.argv[2])
    th = ep["thrusters"]
    db = cantools.database.load_file(th["dbc"])
    bus = can.Bus(interface=th["interface"], channel=th["channel"], bitrate=th["bitrate"],
                  sleep_after_open=0)
    ports = [serial.Serial(d["path"], d["baud"], timeout=0) for d in ep.values()
             if d["kind"] == "serial"]
    mav = mavutil.mavlink_connection(ep["mavlink"]["url"])
    sel = selectors.DefaultSelector()
    for p in ports:
        sel.register(p.fileno(), selectors.EVENT_READ, p)
    sel.register(mav.port.fileno(), selectors.EVENT_READ, None)
    arm = db.get_message_by_name("THRUSTER_ARM")
    bus.send(can.Message(arbitration_id=arm.frame_id, data=arm.encode({"Command": 1,
             "Magic": 0xA55A}), is_extended_id=False))
    sp = [db.get_message_by_name(f"THRUSTER_{n}_SETPOINT") for n in (1, 2)]
    sends, nbytes, k = [], 0, 0
    t0 = time.monotonic()
    next_send = t0
    try:  # until the time is up, or the bridge has ended (its ptys hang up)
        while time.monotonic() - t0 < seconds:
            now = time.monotonic()
            if now >= next_send:
                level = (5.0, 9.0, 0.0, -5.0)[(k // 40) % 4]   # change every 2 s
                for m in sp:
                    data = m.encode({"Mode": 0, "Counter": k % 16, "Thrust": level,
                                     "SpeedLevel": 0})
                    wall = time.time_ns()
                    bus.send(can.Message(arbitration_id=m.frame_id, data=data,
                                         is_extended_id=False))
                    if m is sp[0]:
                        sends.append(wall)
                k += 1
                next_send += 0.05
            for key, _ in sel.select(timeout=max(0.0, min(0.005, next_send - time.monotonic()))):
                if key.data is None:
                    while mav.recv_match(blocking=False) is not None:
                        pass
                else:
                    nbytes += len(key.data.read(65536))
            while bus.recv(timeout=0) is not None:
                pass
    except (OSError, serial.SerialException, can.CanError):
        pass  # the run ended before this client: its lines are gone, a clean end
    try:
        bus.shutdown()  # closes the channel (C): fails on a pty that hung up
    except can.CanError:
        bus.serialPortOrig.close()
    for p in ports:
        p.close()
    mav.close()
    json.dump({"sends": sends, "serial_bytes": nbytes}, sys.stdout)
""")


FLOODER = textwrap.dedent("""
    import json, os, sys, time
    ep = json.load(open(sys.argv[1]))["devices"]
    seconds = float(sys.argv[2])
    fds = {n: os.open(p, os.O_RDWR | os.O_NONBLOCK) for n, p in
           (("compass", ep["compass"]["path"]), ("pressure", ep["pressure"]["path"]))}
    junk, sent = bytes(range(256)) * 16, {n: 0 for n in fds}
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds:
        for n, fd in fds.items():
            try:
                sent[n] += os.write(fd, junk)
            except BlockingIOError:
                pass
        time.sleep(0.0002)
    print(json.dumps({n: f"{b / seconds / 1e3:.0f} kB/s offered" for n, b in sent.items()}))
""")


FOXGLOVE_CLIENT = textwrap.dedent("""
    import json, sys, time
    from websockets.sync.client import connect
    url, seconds = sys.argv[1], float(sys.argv[2])
    n = nbytes = 0
    t0 = time.monotonic()
    with connect(url, subprotocols=["foxglove.sdk.v1"], max_size=None) as ws:
        while time.monotonic() - t0 < seconds:
            try:
                frame = ws.recv(timeout=0.5)
            except TimeoutError:
                continue
            except Exception:
                break  # the run ended: the server closed the connection
            if isinstance(frame, bytes):  # <u8 1><u32 subscription><u64 log time><payload>
                n += 1
                nbytes += len(frame)
                continue
            msg = json.loads(frame)
            if msg["op"] == "advertise":  # subscribe to every channel, as it appears
                subs = [{"id": c["id"], "channelId": c["id"]} for c in msg["channels"]]
                ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
    json.dump({"messages": n, "bytes": nbytes}, sys.stdout)
""")


CAMERA_CLIENT = textwrap.dedent("""
    import json, sys, time
    import cv2
    url, seconds = sys.argv[1], float(sys.argv[2])
    cap = cv2.VideoCapture(url)
    n = 0
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds:
        ok, _ = cap.read()
        if not ok:
            break  # the run ended
        n += 1
    cap.release()
    json.dump({"frames": n}, sys.stdout)
""")


BURNER = textwrap.dedent("""
    import sys, time
    fraction, busy_s, seconds, touch_mb = (float(a) for a in sys.argv[1:5])
    period_s = busy_s / max(fraction, 1e-4)
    slices = []
    if touch_mb > 0:  # the buffer swept 256 KiB at a time, in turn: a spell stays busy_s long
        import numpy as np
        buf = np.zeros(int(touch_mb * (1 << 20)) // 8)
        slices = [buf[i : i + 32768] for i in range(0, buf.size, 32768)]
    k = 0
    t0 = next_start = time.monotonic()
    while time.monotonic() - t0 < seconds:
        # busy for busy_s of this thread's CPU time (not of the wall clock: on a loaded
        # processor a spell by the wall clock would burn less than asked)
        until, give_up = time.thread_time() + busy_s, time.monotonic() + 20 * busy_s
        while time.thread_time() < until and time.monotonic() < give_up:
            if slices:
                slices[k % len(slices)] += 1.0  # read and written: memory traffic
                k += 1
        next_start = max(next_start + period_s, time.monotonic() - period_s)  # no catching up
        time.sleep(max(0.0, next_start - time.monotonic()))
""")


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process so far (0 once it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class CpuTrace:
    """The CPU time of some processes sampled against the wall clock (``time.time_ns``, the
    clock of /runtime/ticks' publish_time), so that a run's figures take the CPU of the
    seconds whose ticks are counted, not of the helpers' start-up."""

    def __init__(self) -> None:
        self.samples: dict[str, list[tuple[int, float]]] = defaultdict(list)

    def sample(self, name: str, pid: int | None) -> None:
        if pid is None:
            return
        cpu, now = cpu_seconds(pid), time.time_ns()
        if cpu > 0.0 or not self.samples[name]:  # 0: gone (a process that used none is new)
            self.samples[name].append((now, cpu))

    def at(self, name: str, t_ns: int) -> float:
        """CPU seconds by wall time ``t_ns``, interpolated between the samples around it."""
        got = self.samples.get(name)
        if not got:
            return 0.0
        for (ta, ca), (tb, cb) in itertools.pairwise(got):
            if ta <= t_ns <= tb:
                return ca + (cb - ca) * (t_ns - ta) / max(1, tb - ta)
        return got[0][1] if t_ns < got[0][0] else got[-1][1]

    def pct(self, name: str, t0_ns: int, t1_ns: int) -> float:
        """% of a core between two wall times."""
        return (
            100 * (self.at(name, t1_ns) - self.at(name, t0_ns)) / max(1e-9, (t1_ns - t0_ns) / 1e9)
        )


def child_pid(pid: int, module: str) -> int | None:
    """The child of ``pid`` running ``python -m <module>`` (the recorder, the camera worker)."""
    try:
        kids = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    except OSError:
        return None
    for kid in kids:
        try:
            argv = Path(f"/proc/{kid}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if module.encode() in argv:
            return int(kid)
    return None


#: what each comparison turns on in its "with" runs: (options of hilbridge run, without and
#: with; the watcher's script and the endpoint it is given)
COMPARISONS = {
    "foxglove": ((), ("--foxglove", "127.0.0.1:0"), FOXGLOVE_CLIENT),
    "camera": (("--no-camera",), (), CAMERA_CLIENT),
    # --baseline: the same bridge, another commit's code against this one's (the options of
    # each side from --baseline-run-args and --run-args)
    "baseline": ((), (), ""),
}


def watcher_url(kind: str, endpoints: dict[str, object]) -> str:
    if kind == "foxglove":
        return str(endpoints["foxglove"]["url"])  # type: ignore[index]
    return str(endpoints["devices"]["camera"]["streams"]["pair"])  # type: ignore[index]


def start_bridge(
    cmd: list[str], env: dict[str, str], cwd: Path, ep_file: Path
) -> tuple[subprocess.Popen[bytes], Any]:
    """``hilbridge run`` started and its endpoints out; and a ``preexec_fn`` that places a
    client off the loop's processor (None on one processor)."""
    emu = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, cwd=cwd)
    while not ep_file.exists():
        if emu.poll() is not None:
            sys.exit("hilbridge run failed to start")
        time.sleep(0.05)
    cpus = sorted(os.sched_getaffinity(0))
    pin = (lambda: os.sched_setaffinity(0, cpus[:-1])) if len(cpus) > 1 else None
    return emu, pin


def compare_run(
    args: argparse.Namespace,
    tmp: Path,
    kind: str,
    on: bool,
    burn: tuple[float, float, float] | None = None,
) -> dict[str, float]:
    """One run of a comparison (module docstring); its figures. ``burn``: the control's dummy
    process on the helper processor, (CPU fraction, busy spell ms, MB swept) (``--camera-control``,
    ``--control-experiment``).

    The helpers' CPU (``*_cpu_pct``) is taken over the seconds whose ticks are counted (the
    /runtime/ticks list without its first and last second), by the wall clock those summaries
    were published at; what a helper used before that window (its start-up: imports, the
    camera's textures and noise bank, and the first second) is ``*_startup_cpu_s``."""
    # --baseline: the "without" runs are the other checkout's code, on this interpreter
    code = args.baseline if kind == "baseline" and not on else REPO
    env = {**os.environ, "PYTHONPATH": str(code)}
    mcap, ep_file = tmp / "bench.mcap", tmp / "endpoints.json"
    ep_file.unlink(missing_ok=True)
    cmd = [
        sys.executable,
        "-m",
        "hilbridge.cli",
        "run",
        "--out",
        str(mcap),
        "--endpoints",
        str(ep_file),
        "--run-dir",
        str(tmp / "run"),
        "--duration",
        str(args.seconds + 4),
        "--rt-priority",
        str(args.rt_priority),
    ]
    off_args, on_args, watcher_script = COMPARISONS[kind]
    cmd += list(on_args if on else off_args)
    if kind == "baseline":
        cmd += (args.run_args if on else args.baseline_run_args).split()
    emu, pin = start_bridge(cmd, env, code, ep_file)
    watcher = None
    if on and watcher_script:
        url = watcher_url(kind, json.loads(ep_file.read_text()))
        watcher = subprocess.Popen(
            [sys.executable, "-c", watcher_script, url, str(args.seconds + 10)],
            env=env,
            stdout=subprocess.PIPE,
            text=True,
            preexec_fn=pin,
        )
    burner = None
    if burn is not None:
        fraction, busy_ms, touch_mb = burn
        burn_args = (fraction, busy_ms / 1e3, args.seconds + 4, touch_mb)
        burner = subprocess.Popen(
            [sys.executable, "-c", BURNER, *map(str, burn_args)],
            env=env,
            preexec_fn=helper_preexec(pin),
        )
    helpers = {
        "recorder": child_pid(emu.pid, "hilbridge.log.sink"),
        "camera": child_pid(emu.pid, "hilbridge.vision.worker"),
        "client": watcher.pid if watcher else None,
        "control": burner.pid if burner else None,
    }
    trace = CpuTrace()
    start = time.monotonic()
    client = subprocess.Popen(
        [sys.executable, "-c", CLIENT, str(ep_file), str(args.seconds)],
        env=env,
        stdout=subprocess.DEVNULL,
        preexec_fn=pin,
    )
    while emu.poll() is None:  # the helpers' CPU time, up to just before they end
        for name, pid in helpers.items():
            trace.sample(name, pid)
        time.sleep(0.5)
    run_wall = time.monotonic() - start
    client.wait()
    if burner is not None:
        burner.kill()
        burner.wait()
    received = json.loads(watcher.communicate(timeout=60)[0] or "{}") if watcher else {}
    every = list(open_log(mcap).iter_messages(["/runtime/ticks"]))
    ticks = [m.data for m in every][1:-1]
    # the counted seconds: from the end of the first second to the end of the last kept one
    t0_ns, t1_ns = every[0].publish_time_ns, every[-2].publish_time_ns
    figures = {
        "work_p50_us": statistics.median(t["work_p50_ns"] for t in ticks) / 1e3,
        "work_p99_us": statistics.median(t["work_p99_ns"] for t in ticks) / 1e3,
        "worst_p99_us": max(t["work_p99_ns"] for t in ticks) / 1e3,
        "lateness_p99_us": statistics.median(t["lateness_p99_ns"] for t in ticks) / 1e3,
        "missed": float(ticks[-1]["missed_total"]) if ticks else 0.0,
        "overruns": float(sum(t["overruns"] for t in ticks)),
    }
    # missed ticks per second (the cumulative count's steps): the runs' spread is judged on them
    totals = [0, *(t["missed_total"] for t in ticks)]
    per_second[id(figures)] = [b - a for a, b in itertools.pairwise(totals)][1:]
    names = ["recorder", *(["camera", "client"] if kind == "camera" and on else [])]
    names += ["control"] if burner is not None else []
    for name in names:
        figures[f"{name}_cpu_pct"] = trace.pct(name, t0_ns, t1_ns)
    for name in names:
        figures[f"{name}_startup_cpu_s"] = trace.at(name, t0_ns)
    if kind == "foxglove":
        figures["live_msgs_per_s"] = received.get("messages", 0) / run_wall
    elif kind == "camera" and on:
        figures["client_frames_per_s"] = received.get("frames", 0) / run_wall
    return figures


def helper_preexec(pin: Any) -> Any:
    """``pin`` (off the loop's processor) and nice 10, as hilbridge run starts its helpers."""

    def setup() -> None:
        if pin is not None:
            pin()
        os.nice(10)

    return setup


#: each run's missed ticks per second, by id() of its figures (compare_run fills it)
per_second: dict[int, list[int]] = {}

#: seconds per block of the bootstrap below (missed ticks come in bursts: neighbouring seconds
#: are not independent, blocks of them nearly are)
BLOCK_S = 10


def missed_difference(
    without: list[list[int]], with_: list[list[int]], draws: int = 4000
) -> tuple[float, float, float]:
    """The difference of the missed-tick rates, with − without, per minute, and its 95 %
    interval: a bootstrap over blocks of :data:`BLOCK_S` seconds of each mode's runs, seeded.

    Missed ticks vary more from run to run than a count's own noise (the machine's stalls
    come in bursts), so "no more missed ticks" is judged as "not significantly more": the
    interval's lower end at or below zero."""
    import random

    rng = random.Random(12)

    def blocks(runs: list[list[int]]) -> list[int]:
        return [
            sum(r[i : i + BLOCK_S]) for r in runs for i in range(0, len(r) - BLOCK_S + 1, BLOCK_S)
        ]

    a, b = blocks(without), blocks(with_)
    if not a or not b:  # runs shorter than a block (a functional check): no interval
        nan = float("nan")
        return nan, nan, nan
    per_min = 60 / BLOCK_S
    point = (statistics.fmean(b) - statistics.fmean(a)) * per_min
    diffs = sorted(
        (statistics.fmean(rng.choices(b, k=len(b))) - statistics.fmean(rng.choices(a, k=len(a))))
        * per_min
        for _ in range(draws)
    )
    return point, diffs[int(0.025 * draws)], diffs[int(0.975 * draws)]


def compare(args: argparse.Namespace, kind: str, tolerance: float) -> None:
    """Pairs of runs without and with ``kind``, interleaved (with ``--camera-control``, a
    control run after each pair); medians and ratios."""
    tmp = Path(args.out or tempfile.mkdtemp(prefix=f"hilbridge-bench-{kind}-"))
    control = kind == "camera" and getattr(args, "camera_control", False)
    modes = ["without", "with", *(["control"] if control else [])]
    runs: dict[str, list[dict[str, float]]] = {m: [] for m in modes}
    label = {"without": f"without {kind}", "with": f"with {kind}", "control": "control"}
    if kind == "baseline":
        label.update({"without": f"baseline {args.baseline.name}"[:16], "with": "this checkout"})
    for i in range(args.pairs):
        for mode in modes:
            burn = None
            if mode == "control":  # what the worker and the client used in this pair's run
                last = runs["with"][-1]
                fraction = (last["camera_cpu_pct"] + last["client_cpu_pct"]) / 100
                burn = (fraction, args.control_busy_ms, args.control_touch_mb)
            r = compare_run(
                args, tmp / f"{i}{kind if mode == 'with' else mode}", kind, mode == "with", burn
            )
            runs[mode].append(r)
            print(
                f"pair {i + 1} {label[mode]:16s}: "
                + ", ".join(f"{k} {v:.1f}" for k, v in r.items()),
                flush=True,
            )
    keys = list(dict.fromkeys(k for m in modes for k in runs[m][0]))
    med = {m: {k: statistics.median(r.get(k, 0.0) for r in runs[m]) for k in keys} for m in modes}
    print(f"\nmedian of {args.pairs} runs of {args.seconds:.0f} s each:")
    shown = ["without", *(["control"] if control else []), "with"]
    ratios = [
        ("with", "without"),
        *([("with", "control"), ("control", "without")] if control else []),
    ]
    head = "".join(f" {label[m]:>16s}" for m in shown)
    head += "".join(f" {f'{a}/{b}'[:15]:>15s}" if control else f" {'ratio':>7s}" for a, b in ratios)
    print(f"{'':20s}{head}")
    for k in keys:
        row = "".join(f" {med[m][k]:16.1f}" for m in shown)
        for a, b in ratios:
            width = 15 if control else 7
            row += f" {med[a][k] / med[b][k]:{width}.3f}" if med[b][k] else f" {'-':>{width}s}"
        print(f"{k:20s}{row}")
    pairs_missed = [("with", "without"), *([("with", "control")] if control else [])]
    lows = {}
    for a, b in pairs_missed:
        point, lo, hi = missed_difference(
            [per_second[id(r)] for r in runs[b]], [per_second[id(r)] for r in runs[a]]
        )
        lows[(a, b)] = lo
        print(
            f"missed ticks per minute, {label[a]} − {label[b]}: {point:+.1f} "
            f"(95 % interval {lo:+.1f} to {hi:+.1f}; blocks of {BLOCK_S} s bootstrapped)"
        )

    def within(against: str) -> bool:
        return all(
            med["with"][k] <= (1 + tolerance) * med[against][k]
            for k in ("work_p50_us", "work_p99_us")
        )

    work_ok = within("without")
    print(
        f"target: work p50/p99 within {100 * tolerance:.0f} %: {'met' if work_ok else 'NOT met'}; "
        f"no more missed ticks (not significantly more): "
        f"{'met' if lows[('with', 'without')] <= 0 else 'NOT met'}"
    )
    if control:
        beyond = within("control")
        print(
            f"the camera beyond the platform's share (with/control): work p50/p99 within "
            f"{100 * tolerance:.0f} %: {'yes' if beyond else 'no'}; missed ticks not "
            f"significantly more: {'yes' if lows[('with', 'control')] <= 0 else 'no'}"
        )


#: --control-experiment: (label, CPU fraction as a multiple of --experiment-pct, busy spell ms,
#: MB swept) of each mode; None: the run without. A, B and D burn the same CPU; A and C wake
#: as often (100 times a second at 10 %); D sweeps a buffer larger than the caches.
EXPERIMENT: tuple[tuple[str, tuple[float, float, float] | None], ...] = (
    ("without", None),
    ("A: x in 1 ms spells", (1.0, 1.0, 0.0)),
    ("B: x in 10 ms spells", (1.0, 10.0, 0.0)),
    ("C: x/10 in 0.1 ms", (0.1, 0.1, 0.0)),
    ("D: A sweeping 64 MB", (1.0, 1.0, 64.0)),
)


def control_experiment(args: argparse.Namespace) -> None:
    """What the platform charges the loop for when another process works on the helper
    processor: its CPU time, its wake-ups or its memory traffic (module docstring). Rounds of
    the bridge without the camera, alone and beside the dummy process of each EXPERIMENT
    mode, interleaved; medians and ratios to the run alone, and the three contrasts."""
    tmp = Path(args.out or tempfile.mkdtemp(prefix="hilbridge-bench-control-"))
    x = args.experiment_pct / 100
    runs: dict[str, list[dict[str, float]]] = {label: [] for label, _ in EXPERIMENT}
    for i in range(args.pairs):
        for j, (label, mode) in enumerate(EXPERIMENT):
            burn = None if mode is None else (mode[0] * x, mode[1], mode[2])
            r = compare_run(args, tmp / f"{i}m{j}", "camera", False, burn)
            runs[label].append(r)
            print(
                f"round {i + 1} {label:22s}: " + ", ".join(f"{k} {v:.1f}" for k, v in r.items()),
                flush=True,
            )
    keys = ["work_p50_us", "work_p99_us", "missed", "control_cpu_pct"]
    med = {
        m: {k: statistics.median(r.get(k, 0.0) for r in rs) for k in keys} for m, rs in runs.items()
    }
    print(
        f"\nmedian of {args.pairs} rounds of {args.seconds:.0f} s each, x = "
        f"{args.experiment_pct:g} % of a core (the ratio: to the run without)"
    )
    print(
        f"{'':24s}"
        + "".join(f" {k:>16s}" for k in keys)
        + f" {'p50 ratio':>10s} {'p99 ratio':>10s}"
    )
    base = med["without"]
    for m, f in med.items():
        row = "".join(f" {f[k]:16.1f}" for k in keys)
        row += "".join(f" {f[k] / base[k]:10.3f}" for k in ("work_p50_us", "work_p99_us"))
        print(f"{m:24s}{row}")
    for a, b in [(label, "without") for label, _ in EXPERIMENT[1:]]:
        point, lo, hi = missed_difference(
            [per_second[id(r)] for r in runs[b]], [per_second[id(r)] for r in runs[a]]
        )
        print(
            f"missed ticks per minute, {a} − {b}: {point:+.1f} "
            f"(95 % interval {lo:+.1f} to {hi:+.1f})"
        )

    def excess(label: str) -> float:  # the work p50 added over the run without, µs
        return med[label]["work_p50_us"] - base["work_p50_us"]

    a, b, c, d = (label for label, _ in EXPERIMENT[1:])
    print(
        "contrasts of the work p50 added (µs): same CPU, 10x fewer wake-ups (B vs A) "
        f"{excess(b):+.1f} vs {excess(a):+.1f}; same wake-ups, a tenth of the CPU (C vs A) "
        f"{excess(c):+.1f} vs {excess(a):+.1f}; same CPU and wake-ups, memory swept (D vs A) "
        f"{excess(d):+.1f} vs {excess(a):+.1f}"
    )
    print(
        "reading: the platform charges CPU time if B ≈ A and C ≈ 0; wake-ups if C ≈ A and "
        "B ≈ 0; memory traffic if D ≫ A (each within the runs' spread: compare the rounds)"
    )


def poisson_interval(k: int) -> tuple[float, float]:
    """The exact (Garwood) 95 % interval of a Poisson count ``k``."""
    from scipy.stats import chi2

    lo = 0.0 if k == 0 else float(chi2.ppf(0.025, 2 * k)) / 2
    return lo, float(chi2.ppf(0.975, 2 * k + 2)) / 2


#: the stall thresholds, ms (the /runtime/ticks fields stalls_over_0_5ms, _1ms, _3ms)
STALL_MS = ((0.5, "0_5ms"), (1.0, "1ms"), (3.0, "3ms"))


#: ``hilbridge run`` with the real-time clock's spin set to %d ns (``--spin-us``): a spin of a
#: whole period or more never sleeps, so the loop's processor never idles (as the gap probe's)
SPIN_WRAPPER = (
    "import sys; from hilbridge.runtime.clock import RealtimeClock as C; "
    "C.__init__.__defaults__ = (%d, 'hybrid'); "
    "from hilbridge.cli import main; sys.argv[0] = 'hilbridge'; sys.exit(main())"
)

#: an overrun's /events line (hilbridge.runtime.emulator.Emulator._on_overrun), its numbers
_OVERRUN = (
    r"tick (?P<tick>\d+) woke (?P<late>\d+) µs late and worked (?P<work>\d+) µs"
    r"(?:, (?P<cpu>\d+) µs of (?P<wall>\d+) µs on the CPU)?"
    r"(?:.*?; phases input (?P<p0>\d+), plant (?P<p1>\d+), sensors (?P<p2>\d+), "
    r"devices (?P<p3>\d+), logging (?P<p4>\d+) µs"
    r"(?: \(phase mix 0x(?P<mix>[0-9a-f]+), its medians (?P<med>[\d/]+)\))?)?"
    r"(?:; after (?P<after>the second's statistics rolled|a gc pass) \((?P<after_us>\d+) µs\))?"
    r"; class (?P<cls>[\w ]+)$"
)
_PHASE_NAMES = ("input", "plant", "sensors", "devices", "logging")


def stall_sources(
    overruns: dict[int, dict[str, Any]], devices: list[str], sleeps: bool = True
) -> dict[str, int]:
    """Where the time went for each tick late by > 1 ms that starts a stall (the tick before
    it was not): the tick before ran long (which phase, beyond its mix's median, and which
    jobs ran in it), the loop's roll or gc pass between the two, or the wait itself — its
    thread preempted in the spin (CPU time under half the wall time), or woken late from the
    sleep (on the CPU from the spin on: the time went before it); for a loop that never
    sleeps (``sleeps`` false: ``--wait spin``), stalled in the spin while on the CPU as the
    guest sees it (the hypervisor's time, which the guest's CPU clock counts as its own)."""
    out: dict[str, int] = defaultdict(int)
    for k, o in overruns.items():
        if o["late"] <= 1000:
            continue
        prev = overruns.get(k - 1)
        if prev is not None and prev["late"] > 1000:
            continue  # inside a stall, not its start
        if prev is not None and prev["work"] >= 500:
            where = f"tick before ran {prev['cls']}"
            if prev.get("p0") is not None and prev.get("med"):
                med = [int(x) for x in prev["med"].split("/")]
                excess = [int(prev[f"p{i}"]) - med[i] for i in range(5)]
                where += f", most in {_PHASE_NAMES[excess.index(max(excess))]}"
            mix = int(prev.get("mix") or "0", 16)
            jobs = [d for i, d in enumerate(devices) if mix & (16 << i)]
            where += f" (jobs: {', '.join(jobs) or 'none of the devices'})"
        elif o.get("after"):
            where = "after the roll" if "roll" in o["after"] else "after a gc pass"
        elif o.get("cpu") is not None and int(o["cpu"]) < 0.5 * int(o["wall"]):
            where = "in the wait: preempted in the spin"
        elif sleeps:
            where = "in the wait: woken late from the sleep"
        else:
            where = "in the wait: stalled in the spin, on the CPU as the guest sees it"
        out[where] += 1
    return dict(out)


def _never_sleeps(args: argparse.Namespace, spin_us: float | None) -> bool:
    """Whether the bridge's loop spins its whole wait: ``--wait spin`` among the bridge's
    options, or a diagnostic spin of a whole period or more."""
    opts = args.run_args.split()
    spin = any(a == "--wait=spin" for a in opts) or any(
        a == "--wait" and b == "spin" for a, b in itertools.pairwise(opts)
    )
    return spin or (spin_us is not None and spin_us >= 1000)


def bridge_window(
    args: argparse.Namespace, tmp: Path, clients: bool = True, spin_us: float | None = None
) -> dict[str, Any]:
    """One window of the full bridge (module docstring): its stalls, max, missed, classes,
    and where each > 1 ms stall's time went (:func:`stall_sources`). ``clients``: with the
    client on every port (else the bridge alone: the neighbours' share, ``--diagnose``);
    ``spin_us``: its clock's spin before each deadline instead of the default (``--spin-us``)."""
    import re

    mcap, ep_file = tmp / "bench.mcap", tmp / "endpoints.json"
    ep_file.unlink(missing_ok=True)
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    cmd = [sys.executable, "-m", "hilbridge.cli", "run", "--out", str(mcap)]
    if spin_us is not None:  # the same run, its clock's spin changed (a diagnostic)
        cmd[1:3] = ["-c", SPIN_WRAPPER % round(spin_us * 1e3)]
    cmd += ["--endpoints", str(ep_file), "--run-dir", str(tmp / "run")]
    cmd += ["--duration", str(args.window + 2), "--rt-priority", str(args.rt_priority)]
    cmd += args.run_args.split()  # e.g. --wait spin
    emu, pin = start_bridge(cmd, env, REPO, ep_file)
    devices = list(json.loads(ep_file.read_text())["devices"])
    client = None
    if clients:
        client = subprocess.Popen(
            [sys.executable, "-c", CLIENT, str(ep_file), str(args.window + 2)],
            env=env,
            stdout=subprocess.DEVNULL,
            preexec_fn=pin,
        )
    emu.wait()
    if client is not None:
        client.wait()
    log = open_log(mcap)
    every = list(log.iter_messages(["/runtime/ticks"]))
    kept = every[1 : 1 + int(args.window)]  # the first second is start-up
    if not kept:
        sys.exit(f"{mcap}: no /runtime/ticks after the first second")
    t0 = kept[0].log_time_ns - 1_000_000_000
    t1 = kept[-1].log_time_ns
    classes: dict[str, int] = defaultdict(int)
    overruns: dict[int, dict[str, Any]] = {}
    for m in log.iter_messages(["/events"]):
        if m.data.get("name") == "scheduler" and t0 <= m.log_time_ns < t1:
            found = re.search(r"class ([\w ]+)$", m.data["message"])
            classes[found.group(1) if found else "unclassified"] += 1
            o = re.search(_OVERRUN, m.data["message"])
            if o is not None:
                d = o.groupdict()
                d["late"], d["work"] = int(d["late"]), int(d["work"])
                overruns[int(d["tick"])] = d
    ticks = [m.data for m in kept]
    out: dict[str, Any] = {
        "seconds": len(ticks),
        "max_ns": max(t["lateness_max_ns"] for t in ticks),
        "missed": ticks[-1]["missed_total"] - every[0].data["missed_total"],
        "classes": dict(classes),
        "sources": stall_sources(overruns, devices, sleeps=not _never_sleeps(args, spin_us)),
    }
    for _, key in STALL_MS:
        out[key] = sum(t.get(f"stalls_over_{key}", 0) for t in ticks)
    return out


def probe_window(args: argparse.Namespace, wait: str = "spin") -> dict[str, Any]:
    """One window of bench_platform's probe on the bridge's processor: the gap probe
    (``spin``: it never sleeps), or hilbridge's loop with an empty tick (``hybrid``: it waits
    as the bridge does, a sleep and a spin; ``--diagnose``)."""
    probe = [sys.executable, str(REPO / "benchmarks" / "bench_platform.py")]
    probe.append("--gaps-json" if wait == "spin" else "--ticks-json")
    got = subprocess.run(
        [*probe, "--seconds", str(args.window)],
        capture_output=True,
        text=True,
        check=True,
    )
    data = json.loads(got.stdout)
    if wait != "spin":  # a Scheduler's run summary: stalls counted as the bridge's are
        out = {"seconds": args.window, "max_ns": data["lateness_max_ns"]}
        out |= {"missed": data["missed"], "classes": {}, "sources": {}}
        for _, key in STALL_MS:
            out[key] = data[f"stalls_over_{key}"]
        return out
    gaps = data["gaps_ns"]
    out = {
        "seconds": args.window,
        "max_ns": max(gaps, default=0),
        "missed": sum(g // 1_000_000 for g in gaps),
        "classes": {},
        "sources": {},
    }
    for ms, key in STALL_MS:
        out[key] = sum(g > ms * 1e6 for g in gaps)
    return out


def against_platform(args: argparse.Namespace) -> None:
    """The bridge against the platform's floor, alternating windows (module docstring)."""
    tmp = Path(args.out or tempfile.mkdtemp(prefix="hilbridge-bench-floor-"))
    pairs = max(1, round(args.minutes * 60 / (2 * args.window)))
    # the bridge and the gap probe (the floor); --diagnose: also the bridge without
    # its clients and the probe that waits as the bridge does (each window in turn)
    makers: dict[str, Any] = {
        "bridge": lambda i: bridge_window(args, tmp / f"w{i}"),
        "probe": lambda i: probe_window(args),
    }
    if args.diagnose:
        makers["no clients"] = lambda i: bridge_window(args, tmp / f"n{i}", clients=False)
        makers["hybrid probe"] = lambda i: probe_window(args, "hybrid")
    if args.spin_us is not None:
        makers[f"spin {args.spin_us:g} µs"] = lambda i: bridge_window(
            args, tmp / f"s{i}", spin_us=args.spin_us
        )
    sides: dict[str, list[dict[str, Any]]] = {side: [] for side in makers}
    for i in range(pairs):
        for side, make in makers.items():
            sides[side].append(make(i))
        print(f"window {i + 1}/{pairs}: " + "; ".join(f"{s} {w[-1]}" for s, w in sides.items()))
    total = {side: _sum_windows(w) for side, w in sides.items()}
    minutes = {side: total[side]["seconds"] / 60 for side in sides}
    print(
        f"\n{pairs} rounds of {args.window:g} s windows, rt-priority {args.rt_priority}"
        + (f", the bridge with {args.run_args}" if args.run_args else "")
        + ": "
        + ", ".join(f"{side} {total[side]['seconds']:g} s" for side in sides)
    )
    names = {"probe": "platform probe"}
    heads = "".join(f" {names.get(side, side):>24s}" for side in sides)
    print(f"{'per minute (95 % interval)':30s}{heads}")
    rates: dict[str, dict[str, tuple[float, float]]] = {side: {} for side in sides}
    for ms, key in STALL_MS:
        row = f"{f'stalls over {ms:g} ms':30s}"
        for side in sides:
            k = total[side][key]
            lo, hi = poisson_interval(k)
            m = minutes[side]
            rates[side][key] = (lo / m, hi / m)
            row += f" {f'{k / m:.2f} [{lo / m:.2f}, {hi / m:.2f}]':>24s}"
        print(row)
    row = f"{'max (ms)':30s}"
    for side in sides:
        row += f" {max(w['max_ns'] for w in sides[side]) / 1e6:24.2f}"
    print(row)
    row = f"{'missed ticks':30s}"
    for side in sides:
        k = total[side]["missed"]
        lo, hi = poisson_interval(k)
        m = minutes[side]
        row += f" {f'{k / m:.1f} [{lo / m:.1f}, {hi / m:.1f}]':>24s}"
    print(row)
    for side in sides:
        classes = total[side]["classes"]
        if side not in ("probe", "hybrid probe"):
            print(
                f"{side}: overrun ticks by class: "
                + (", ".join(f"{c} {n}" for c, n in sorted(classes.items())) or "none")
            )
            sources = total[side]["sources"]
            m = minutes[side]
            print(f"{side}: where each > 1 ms stall's time went (per minute):")
            for where, n in sorted(sources.items(), key=lambda kv: -kv[1]):
                print(f"    {n / m:8.2f}  {where}")
    classes = total["bridge"]["classes"]
    b_lo = rates["bridge"]["1ms"][0]
    p_hi = rates["probe"]["1ms"][1]
    own = classes.get("own", 0)
    print(
        f"target: bridge's stalls over 1 ms not significantly above the probe's (intervals "
        f"overlap): {'met' if b_lo <= p_hi else 'NOT met'}; own overruns 0: "
        f"{'met' if own == 0 else f'NOT met ({own})'}"
    )
    if "hybrid probe" in rates:  # the fair floor for a loop that sleeps (--diagnose)
        h_hi = rates["hybrid probe"]["1ms"][1]
        print(
            "diagnostic: bridge's stalls over 1 ms against the probe that waits as it does: "
            f"{'overlap' if b_lo <= h_hi else 'above'}"
        )


def _sum_windows(windows: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {"seconds": sum(w["seconds"] for w in windows)}
    out["missed"] = sum(w["missed"] for w in windows)
    for _, key in STALL_MS:
        out[key] = sum(w[key] for w in windows)
    for field in ("classes", "sources"):
        counts: dict[str, int] = defaultdict(int)
        for w in windows:
            for c, n in w[field].items():
                counts[c] += n
        out[field] = dict(counts)
    return out


def steal_jiffies(cpu: int) -> int:
    """Time the hypervisor ran something else on ``cpu`` (/proc/stat "steal", clock ticks)."""
    for line in Path("/proc/stat").read_text().splitlines():
        fields = line.split()
        if fields[0] == f"cpu{cpu}":
            return int(fields[8]) if len(fields) > 8 else 0
    return 0


def pct(values: list[float], q: float) -> float:

    s = sorted(values)
    return s[min(len(s) - 1, int(q * (len(s) - 1) + 0.5))] if s else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--rt-priority", type=int, default=0)
    ap.add_argument("--out", default=None, help="keep the run's files here")
    ap.add_argument(
        "--no-pin-client",
        dest="pin_client",
        action="store_false",
        help="let the client run on any processor, the emulator's included",
    )
    ap.add_argument(
        "--flood",
        action="store_true",
        help="also run a second client writing garbage as fast as it can to the "
        "compass and pressure ports (issue 7's load test; the slcan flood is in "
        "tests/devices/test_flood.py: garbage there would corrupt the client's CAN)",
    )

    ap.add_argument(
        "--foxglove",
        action="store_true",
        help="compare runs with and without the live view, interleaved (module docstring)",
    )
    ap.add_argument(
        "--camera",
        action="store_true",
        help="compare runs with and without the stereo camera, interleaved (module docstring)",
    )
    ap.add_argument(
        "--baseline",
        type=Path,
        help="another commit's work tree: compare its `hilbridge run` with this checkout's, "
        "interleaved (a speed guard); target: work p50/p99 within 5 %%",
    )
    ap.add_argument(
        "--run-args",
        default="",
        help="--baseline: options of this side's run; --against-platform: of the bridge's "
        "windows (e.g. '--wait spin')",
    )
    ap.add_argument("--baseline-run-args", default="", help="--baseline: the baseline's")
    ap.add_argument("--pairs", type=int, default=3, help="--foxglove, --camera, --baseline: pairs")
    ap.add_argument(
        "--camera-control",
        action="store_true",
        help="--camera: a third run per pair, without the camera and with a dummy process "
        "burning the worker's and the client's CPU on their processor (module docstring)",
    )
    ap.add_argument(
        "--control-busy-ms", type=float, default=1.0, help="--camera-control: each busy spell"
    )
    ap.add_argument(
        "--control-touch-mb",
        type=float,
        default=0.0,
        help="--camera-control: sweep a buffer of this size while busy (0: spin)",
    )
    ap.add_argument(
        "--control-experiment",
        action="store_true",
        help="what the platform charges for: rounds of the bridge without the camera, alone and "
        "beside a dummy process of each kind on the helper processor (module docstring)",
    )
    ap.add_argument(
        "--experiment-pct",
        type=float,
        default=10.0,
        help="--control-experiment: the CPU of modes A, B and D (%% of a core)",
    )
    ap.add_argument(
        "--against-platform",
        action="store_true",
        help="alternate windows of the bridge and of bench_platform's probe (module docstring)",
    )
    ap.add_argument("--minutes", type=float, default=10.0, help="--against-platform: in all")
    ap.add_argument("--window", type=float, default=10.0, help="--against-platform: seconds")
    ap.add_argument(
        "--spin-us",
        type=float,
        help="--against-platform: also windows of the bridge whose wait spins this long "
        "before each deadline (the clock's default: 500 µs; 1000 or more: it never sleeps)",
    )
    ap.add_argument(
        "--diagnose",
        action="store_true",
        help="--against-platform: also windows of the bridge without clients and of a probe "
        "that waits as the bridge does (module docstring)",
    )

    args = ap.parse_args()
    if args.against_platform:
        against_platform(args)
        return
    if args.control_experiment:
        control_experiment(args)
        return
    if args.foxglove:
        compare(args, "foxglove", 0.10)
        return
    if args.camera:
        compare(args, "camera", 0.05)
        return
    if args.baseline:
        args.baseline = args.baseline.resolve()
        compare(args, "baseline", 0.05)
        return
    tmp = Path(args.out or tempfile.mkdtemp(prefix="hilbridge-bench-"))
    tmp.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    mcap, ep_file = tmp / "bench.mcap", tmp / "endpoints.json"
    ep_file.unlink(missing_ok=True)
    emu = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "hilbridge.cli",
            "run",
            "--out",
            str(mcap),
            "--endpoints",
            str(ep_file),
            "--run-dir",
            str(tmp / "run"),
            "--duration",
            str(args.seconds + 4),
            "--rt-priority",
            str(args.rt_priority),
        ],
        env=env,
        stdout=subprocess.PIPE,
        text=True,
    )
    while not ep_file.exists():
        if emu.poll() is not None:
            sys.exit("hilbridge run failed to start")
        time.sleep(0.05)
    # the client as README advises for onboard software: off the emulator's processor
    cpus = sorted(os.sched_getaffinity(0))
    pin = (
        (lambda: os.sched_setaffinity(0, cpus[:-1])) if len(cpus) > 1 and args.pin_client else None
    )
    flooder = None
    if args.flood:
        flooder = subprocess.Popen(
            [sys.executable, "-c", FLOODER, str(ep_file), str(args.seconds)],
            env=env,
            stdout=subprocess.PIPE,
            text=True,
            preexec_fn=pin,
        )
    steal_before = steal_jiffies(cpus[-1])
    client = subprocess.run(
        [sys.executable, "-c", CLIENT, str(ep_file), str(args.seconds)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        preexec_fn=pin,
    )
    if flooder is not None:
        flooded = flooder.communicate(timeout=60)[0].strip()
        print(f"flood: {flooded}")
    emu.wait()
    steal_after = steal_jiffies(cpus[-1])
    sent = json.loads(client.stdout)
    log = open_log(mcap)

    ticks = [m.data for m in log.iter_messages(["/runtime/ticks"])]
    events = [m.data["message"] for m in log.iter_messages(["/events"])]
    missed = sum("missed tick" in e for e in events)
    summary_line = [line for line in emu.stdout.read().splitlines() if line.startswith("stopped")]
    print(
        f"run: {args.seconds:.0f} s real time, rt-priority {args.rt_priority}, client "
        f"{'pinned off the loop' if args.pin_client else 'anywhere'}, "
        f"{sent['serial_bytes']:,} serial bytes read by the client"
    )
    print(" ", summary_line[0] if summary_line else "(no summary)")
    lateness_p999_run = pct([t["lateness_p999_ns"] for t in ticks], 0.5) / 1e3
    print(
        f"tick lateness, median second: p99.9 {lateness_p999_run:.1f} µs; "
        f"worst second: p99 {max(t['lateness_p99_ns'] for t in ticks) / 1e3:.1f}"
        f" µs, p99.9 {max(t['lateness_p999_ns'] for t in ticks) / 1e3:.1f} µs, max "
        f"{max(t['lateness_max_ns'] for t in ticks) / 1e3:.1f} µs; overruns "
        f"{sum(t['overruns'] for t in ticks)}, missed ticks {missed}"
    )

    # overrun ticks whose thread was off the CPU for most of the tick: not the tick's work
    over = [e for e in events if e.startswith(("overrun", "missed tick"))]
    off = [e for e in over if "descheduled" in e]
    print(
        f"overrun ticks: {len(over)}, of them descheduled for most of the tick: {len(off)}; "
        f"hypervisor steal on the loop's processor during the run: "
        f"{(steal_after - steal_before) * 1e3 / os.sysconf('SC_CLK_TCK'):.0f} ms"
    )

    rx = [m for m in log.iter_messages(["/bus/can/rx"]) if m.data["name"] == "THRUSTER_1_SETPOINT"]
    lat = [(m.publish_time_ns - s) / 1e3 for m, s in zip(rx, sent["sends"], strict=False)]
    print(
        f"command frame → thrust: p50 {pct(lat, 0.5):.0f} µs, p99 {pct(lat, 0.99):.0f} µs, "
        f"max {max(lat):.0f} µs ({len(lat)} of {len(sent['sends'])} frames matched)"
    )

    streams: dict[str, list[int]] = defaultdict(list)
    nominal = {
        "adxl202": 1e-3,
        "compass": 0.1,
        "pressure": 0.1,
        "dvl": 0.2,
        "altimeter": 0.2,
        "gps": 1.0,
    }
    for name in nominal:
        streams[name] = [m.publish_time_ns for m in log.iter_messages([f"/bus/serial/{name}/tx"])]
    mav_nominal = {"HEARTBEAT": 1.0, "ATTITUDE": 0.1, "SCALED_PRESSURE": 0.2, "VFR_HUD": 0.25}
    for m in log.iter_messages(["/mavlink/tx"]):
        if m.data["name"] in mav_nominal:
            streams["mavlink " + m.data["name"]].append(m.publish_time_ns)
    nominal.update({"mavlink " + k: v for k, v in mav_nominal.items()})
    nominal["can THRUSTER_1_STATUS"] = 0.1
    streams["can THRUSTER_1_STATUS"] = [
        m.publish_time_ns
        for m in log.iter_messages(["/bus/can/tx"])
        if m.data["name"] == "THRUSTER_1_STATUS"
    ]
    print(
        f"{'stream':28s} {'n':>6s} {'mean period':>12s} {'error':>8s} {'jitter p99':>11s} "
        f"{'max':>9s}"
    )
    for name, times in streams.items():
        times = times[2:-2]  # start-up and shut-down
        periods = [(b - a) / 1e9 for a, b in itertools.pairwise(times)]
        if len(periods) < 2:
            continue
        mean = statistics.fmean(periods)
        nom = nominal[name]
        jit = [abs(p - nom) * 1e6 for p in periods]
        print(
            f"{name:28s} {len(times):6d} {mean * 1e3:10.4f}ms {100 * (mean - nom) / nom:+7.3f}%"
            f" {pct(jit, 0.99):9.0f}µs {max(jit):7.0f}µs"
        )


if __name__ == "__main__":
    main()
