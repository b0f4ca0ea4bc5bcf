"""Soak: `hilbridge run` for a long time with every device and a client; memory must stay flat.

    python benchmarks/bench_soak.py [--minutes 60] [--rt-priority N] [--wait spin] [--foxglove]

The client of bench_realtime.py (reads every port, 20 Hz setpoints over slcan) runs against
the default bridge. Every 10 s the emulator's and the recorder's resident memory (VmRSS) is
sampled; at the end: memory at start, at the end and its growth per hour (a linear fit over the
second half, after start-up settles), tick lateness from /runtime/ticks, and the log's size.
The recorder's peak (VmHWM) is read every 0.1 s from the end of the run until it exits, so it
includes writing the summary.

``--foxglove``: the run serves its live view (``--foxglove 127.0.0.1:0``) to a Foxglove
WebSocket client subscribed to every channel for the whole run (bench_realtime.py's), and the
live view's counters (served, dropped) are read from the log's ``foxglove_live`` metadata.
Target (issue 12): the recorder's RSS grows ≤ 0.5 MiB/h over the second half of 60 minutes.

Beside the platform (issue 19, item 4): the bridge's stalls over 0.5, 1 and 3 ms and its missed
ticks per 10 minutes of the run (``/runtime/ticks``), beside bench_platform.py's gap probe on the
same processor counted the same way (bench_realtime.py ``--against-platform``'s rule), run for
``--probe-minutes`` in all, half before the soak and half after it (the soak itself cannot be
interrupted without breaking the memory series), as a rate per 10 minutes with 95 % intervals.
``--probe-minutes 0`` leaves it out.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

from bench_realtime import (  # noqa: E402
    CLIENT,
    FOXGLOVE_CLIENT,
    STALL_MS,
    poisson_interval,
    probe_window,
)
from mcap.reader import make_reader  # noqa: E402

from hilbridge.log.reader import open_log  # noqa: E402


def rss_kb(pid: int, field: str = "VmRSS") -> int:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith(field + ":"):
                return int(line.split()[1])
    except OSError:
        pass
    return 0


def children(pid: int) -> list[int]:
    try:
        return [int(p) for p in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def slope_per_hour(samples: list[tuple[float, int]]) -> float:
    half = samples[len(samples) // 2 :]
    if len(half) < 2:
        return 0.0
    ts = [t for t, _ in half]
    vs = [v for _, v in half]
    mt, mv = statistics.fmean(ts), statistics.fmean(vs)
    var = sum((t - mt) ** 2 for t in ts)
    return sum((t - mt) * (v - mv) for t, v in half) / var * 3600 if var else 0.0


BLOCK_S = 600  # the soak's late ticks are counted per 10 minutes


def probe(minutes: float) -> list[dict]:
    """The gap probe for ``minutes``, in 60 s windows (progress on stderr)."""
    windows = []
    for i in range(max(0, round(minutes))):
        windows.append(probe_window(argparse.Namespace(window=60.0)))
        print(f"  probe minute {i + 1}/{round(minutes)}", file=sys.stderr, flush=True)
    return windows


def blocks_of(ticks: list[tuple[int, dict]]) -> list[dict[str, float]]:
    """The bridge's stalls and missed ticks per BLOCK_S of log time (the first second left out)."""
    if len(ticks) < 2:
        return []
    t0 = ticks[1][0]
    out: list[dict[str, float]] = []
    missed_before = ticks[0][1].get("missed_total", 0)
    for t, d in ticks[1:]:
        i = int((t - t0) / 1e9 // BLOCK_S)
        while len(out) <= i:
            out.append({"seconds": 0, "missed": 0, **{key: 0 for _, key in STALL_MS}})
        b = out[i]
        b["seconds"] += 1
        for _, key in STALL_MS:
            b[key] += d.get(f"stalls_over_{key}", 0)
        b["missed"] += d.get("missed_total", 0) - missed_before
        missed_before = d.get("missed_total", 0)
    return out


def print_beside_probe(blocks: list[dict[str, float]], windows: list[dict]) -> None:
    head = "".join(f" {f'> {ms:g} ms':>22s}" for ms, _ in STALL_MS)
    print(f"  {'per 10 minutes':<19s}{head} {'missed':>8s}")
    for i, b in enumerate(blocks):
        scale = BLOCK_S / b["seconds"] if b["seconds"] else 0.0
        cells = "".join(f" {b[key] * scale:22.1f}" for _, key in STALL_MS)
        label = f"bridge {i * 10:>3d}-{(i + 1) * 10:<3d} min"
        print(f"  {label:<19s}{cells} {b['missed'] * scale:8.0f}")
    if not windows:
        return
    seconds = sum(w["seconds"] for w in windows)
    cells = ""
    for _, key in STALL_MS:
        k = sum(w[key] for w in windows)
        lo, hi = poisson_interval(k)
        r = BLOCK_S / seconds
        cells += f" {f'{k * r:.1f} [{lo * r:.1f}, {hi * r:.1f}]':>22s}"
    missed = sum(w["missed"] for w in windows) * BLOCK_S / seconds
    print(f"  {'probe (' + f'{seconds / 60:.0f} min)':<19s}{cells} {missed:8.0f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--rt-priority", type=int, default=0)
    ap.add_argument(
        "--wait",
        choices=("hybrid", "sleep", "spin"),
        help="the run's --wait (default: the run's own, $HILBRIDGE_WAIT or hybrid)",
    )
    ap.add_argument("--foxglove", action="store_true", help="with the live view and a client")
    ap.add_argument(
        "--probe-minutes",
        type=float,
        default=10.0,
        help="the platform's gap probe, half before and half after the soak (0: none)",
    )
    args = ap.parse_args()
    seconds = args.minutes * 60
    probe_windows = probe(args.probe_minutes / 2)
    tmp = Path(tempfile.mkdtemp(prefix="hilbridge-soak-"))
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    mcap, ep = tmp / "soak.mcap", tmp / "endpoints.json"
    emu = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "hilbridge.cli",
            "run",
            "--out",
            str(mcap),
            "--endpoints",
            str(ep),
            "--run-dir",
            str(tmp / "run"),
            "--duration",
            str(seconds + 5),
            "--rt-priority",
            str(args.rt_priority),
            *(["--wait", args.wait] if args.wait else []),
            *(["--foxglove", "127.0.0.1:0"] if args.foxglove else []),
        ],
        env=env,
        stdout=subprocess.DEVNULL,
    )
    while not ep.exists():
        time.sleep(0.05)
    cpus = sorted(os.sched_getaffinity(0))
    viewer = None
    if args.foxglove:
        url = json.loads(ep.read_text())["foxglove"]["url"]
        viewer = subprocess.Popen(
            [sys.executable, "-c", FOXGLOVE_CLIENT, url, str(seconds + 60)],
            env=env,
            stdout=subprocess.PIPE,
            text=True,
            preexec_fn=(lambda: os.sched_setaffinity(0, cpus[:-1])) if len(cpus) > 1 else None,
        )
    client = subprocess.Popen(
        [sys.executable, "-c", CLIENT, str(ep), str(seconds)],
        env=env,
        stdout=subprocess.DEVNULL,
        preexec_fn=(lambda: os.sched_setaffinity(0, cpus[:-1])) if len(cpus) > 1 else None,
    )
    t0 = time.monotonic()
    emu_mem: list[tuple[float, int]] = []
    rec_mem: list[tuple[float, int]] = []
    recorder = None
    peak = 0
    while emu.poll() is None:
        t = time.monotonic() - t0
        emu_mem.append((t, rss_kb(emu.pid)))
        kids = children(emu.pid)
        if kids:
            recorder = kids[0]
            rec_mem.append((t, rss_kb(recorder)))
            peak = max(peak, rss_kb(recorder, "VmHWM"))
        # every 10 s, and every 0.1 s once the run's time is up: the summary's peak
        time.sleep(10 if t < seconds + 3 else 0.1)
    client.wait()
    served = json.loads(viewer.communicate(timeout=120)[0] or "{}") if viewer else {}
    probe_windows += probe(args.probe_minutes - round(args.probe_minutes / 2))
    timed = [(m.log_time_ns, m.data) for m in open_log(mcap).iter_messages(["/runtime/ticks"])]
    ticks = [d for _, d in timed]
    print(
        f"soak: {args.minutes:.0f} min, rt-priority {args.rt_priority}, "
        f"wait {args.wait or os.environ.get('HILBRIDGE_WAIT') or 'hybrid'}"
    )
    for name, mem in (("emulator", emu_mem), ("recorder", rec_mem)):
        if mem:
            print(
                f"  {name} RSS: start {mem[1][1] / 1024:.1f} MiB, end {mem[-2][1] / 1024:.1f} "
                f"MiB, growth {slope_per_hour(mem[:-1]) / 1024:+.2f} MiB/hour"
            )
    print(
        f"  tick lateness: median second p99 "
        f"{statistics.median(t['lateness_p99_ns'] for t in ticks) / 1e3:.1f} µs, worst second "
        f"p99 {max(t['lateness_p99_ns'] for t in ticks) / 1e3:.0f} µs, max "
        f"{max(t['lateness_max_ns'] for t in ticks) / 1e3:.0f} µs, overruns "
        f"{sum(t['overruns'] for t in ticks)}, missed {ticks[-1].get('missed_total', 0)}"
    )
    print_beside_probe(blocks_of(timed), probe_windows)
    print(
        f"  recorder peak RSS (VmHWM, last read {'before it exited' if recorder else '-'}): "
        f"{peak / 1024:.1f} MiB"
    )
    print(
        f"  log: {mcap.stat().st_size / 1e6:.0f} MB "
        f"({mcap.stat().st_size / 1e6 / args.minutes * 60:.0f} MB per hour)"
    )
    if args.foxglove:
        with open(mcap, "rb") as f:
            meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
        live = meta.get("foxglove_live", {})
        print(
            f"  live view: {live.get('served', '?')} messages served, "
            f"{live.get('dropped_queue', '?')} dropped by its queue, "
            f"{live.get('client_backlog_full', '?')} client-backlog-full reports, "
            f"{live.get('errors', '?')} errors; the client received "
            f"{served.get('messages', 0)} messages ({served.get('bytes', 0) / 1e6:.0f} MB)"
        )


if __name__ == "__main__":
    main()
